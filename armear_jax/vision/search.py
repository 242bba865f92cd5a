"""The paper's look-for-the-talker behaviour: turn to the SSL azimuth, take the face-detection
configuration (joint 6 at 80°), and if no face is seen scan in bounded steps, every move checked.

The arm and camera are backends: anything with ``capture(q) -> Capture`` (the simulated camera
here, the vision module in `hardware/`), and a mover callback that executes a checked
trajectory (simulation: nothing to do).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from armear_jax.arm.poses import named_pose
from armear_jax.grids import wrap_radians
from armear_jax.arm.safety import Environment, Margins, check_pose, check_trajectory, plan_trajectory
from armear_jax.vision.camera import face_position
from armear_jax.vision.detect import Face, FaceDetector

__all__ = ["SearchResult", "look_pose", "scan_azimuths", "find_talker"]


@dataclasses.dataclass(frozen=True)
class SearchResult:
    """`found`: a face with a valid depth; `q` the pose it was seen from; `position` ``[3]`` base frame;
    `tried` the azimuths (deg) looked at, in order; `skipped` the unsafe ones with the reason."""

    found: bool
    q: np.ndarray
    face: Face | None
    position: np.ndarray | None
    image: np.ndarray | None
    tried: tuple[float, ...]
    skipped: tuple[tuple[float, str], ...]


def look_pose(azimuth_rad: float) -> np.ndarray:
    """The face-detection configuration turned so the camera faces `azimuth_rad` (base frame).

    Joint 1's axis points down the base's z axis (the URDF's joint 1 is flipped by rpy π), so
    q1 = -azimuth.
    """
    q = np.asarray(named_pose("face_detection"), float).copy()
    q[0] = wrap_radians(-azimuth_rad)
    return q


def scan_azimuths(azimuth_deg: float, step_deg: float = 20.0, steps: int = 2) -> list[float]:
    """The SSL azimuth first, then alternately right and left in `step_deg` steps, `steps` each way."""
    order = [azimuth_deg]
    for k in range(1, steps + 1):
        order += [azimuth_deg + k * step_deg, azimuth_deg - k * step_deg]
    return [a % 360.0 for a in order]


def find_talker(arm, camera, detector: FaceDetector, azimuth_deg: float, q_start,
                environment: Environment = Environment(), margins: Margins = Margins(), step_deg: float = 20.0,
                steps: int = 2, move: Callable[[np.ndarray, np.ndarray], None] | None = None) -> SearchResult:
    """Look toward `azimuth_deg` from `q_start` ``[7]``, scanning ±`step_deg` up to `steps` times each way.

    Each candidate pose and the joint-space move to it pass `check_pose` / `check_trajectory`
    first; unsafe ones are skipped with their reason. `move(times, waypoints)` executes a move.
    """
    tried, skipped = [], []
    q_now = np.asarray(q_start, float)
    for azimuth in scan_azimuths(azimuth_deg, step_deg, steps):
        q = look_pose(np.deg2rad(azimuth))
        report = check_pose(arm, q, environment, margins)
        if report.ok:
            times, waypoints = plan_trajectory(q_now, q)
            report = check_trajectory(arm, waypoints, environment, margins)
        if not report.ok:
            skipped.append((azimuth, "; ".join(report.violations)))
            continue
        if move is not None:
            move(times, waypoints)
        q_now = q
        tried.append(azimuth)
        capture = camera.capture(q)
        result = detector.detect(capture.rgb)
        if result.found:
            position = face_position(capture, result.best.box)
            if position is not None:
                return SearchResult(True, q, result.best, position, capture.rgb, tuple(tried), tuple(skipped))
    return SearchResult(False, q_now, None, None, None, tuple(tried), tuple(skipped))
