"""The listening pose: the paper's IK step that brings the end-effector group close to the talker's face.

The target puts the end effector on the line from the shoulder to the face, with its tool axis
(the direction sub-array D faces) pointing at the face, as close as the arm allows: at
``max(standoff, |face - shoulder| - reach)`` from the face. IK starts from the pose the face was
seen from (so the nearest solution wins), then from named and random poses; the result passes
`check_pose` with the face as the talker (stand-off on every link and mic) or it is not returned.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from armear_jax.arm.gen3 import SHOULDER
from armear_jax.arm.ik import IkTarget, solve_ik
from armear_jax.arm.kinematics import ArmModel, joint_limits
from armear_jax.arm.poses import named_pose
from armear_jax.arm.safety import Environment, Margins, SafetyReport, check_pose

__all__ = ["ListeningStatus", "ListeningSpec", "ListeningPlan", "listening_target", "listening_pose"]


@dataclasses.dataclass(frozen=True)
class ListeningSpec:
    """How close to go and when to give up (metres unless stated).

    Attributes:
      standoff: the end effector stays at least this far from the face.
      reach: the farthest from the shoulder the end effector is sent (the Gen3 reaches about 0.9 m).
      max_distance: a face farther than this from where the end effector can get is out of reach.
      min_face_distance: a face closer than this to the shoulder is too close to approach safely.
      random_starts: extra random IK starts when the nearest solution fails.
      position_tolerance, rotation_tolerance_deg: how exactly the target must be met.
      seed: seeds the random starts.
    """

    standoff: float = 0.35
    reach: float = 0.85
    max_distance: float = 2.0
    min_face_distance: float = 0.5
    random_starts: int = 7
    position_tolerance: float = 0.01
    rotation_tolerance_deg: float = 5.0
    seed: int = 0


class ListeningStatus(enum.StrEnum):
    """Outcome of `listening_pose` (a string: ``ListeningStatus.OK == "ok"``, and it is written as "ok")."""

    OK = "ok"
    TOO_CLOSE = "too_close"  # the face is closer to the shoulder than the approach allows
    UNREACHABLE = "unreachable"  # no IK start reached the listening position
    UNSAFE = "unsafe"  # every pose that reached it failed the safety checks


class ListeningPlan(NamedTuple):
    """`status`: a `ListeningStatus`; `q` ``[7]`` only when it is OK."""

    status: ListeningStatus
    q: np.ndarray | None
    target: np.ndarray  # [3] end-effector target, base frame
    distance: float  # target to face (m)
    position_error: float  # reached vs target (m), nan if IK did not run
    reason: str
    report: SafetyReport | None


def listening_target(face, spec: ListeningSpec = ListeningSpec()) -> tuple[np.ndarray, np.ndarray, float]:
    """End-effector position ``[3]``, rotation ``[3, 3]`` (z column toward the face) and its distance to the face."""
    face = np.asarray(face, float)
    if face.shape != (3,) or not np.all(np.isfinite(face)):
        raise ValueError(f"`face` must be a finite [3] position in metres; got {face!r}.")
    shoulder = np.asarray(SHOULDER, float)
    span = float(np.linalg.norm(face - shoulder))
    toward = (face - shoulder) / max(span, 1e-9)
    distance = max(spec.standoff, span - spec.reach)
    x = np.cross([0.0, 0.0, 1.0], toward)
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-6 else np.array([1.0, 0.0, 0.0])
    rotation = np.stack([x, np.cross(toward, x), toward], axis=1)
    return face - distance * toward, rotation, distance


def _random_starts(count: int, seed: int, azimuth: float) -> np.ndarray:
    lower, upper = joint_limits()
    lower, upper = np.where(np.isfinite(lower), lower, -np.pi), np.where(np.isfinite(upper), upper, np.pi)
    named = [named_pose(n).copy() for n in ("home", "face_detection", "retract")]
    for q in named:
        q[0] = -azimuth  # joint 1 turns the arm toward the face (its axis points down)
    random = np.random.default_rng(seed).uniform(lower, upper, size=(count, 7))
    return np.concatenate([np.asarray(named), random])


def listening_pose(arm: ArmModel, face, q_current, environment: Environment = Environment(),
                   margins: Margins = Margins(), spec: ListeningSpec = ListeningSpec()) -> ListeningPlan:
    """The listening pose for a face at `face` ``[3]`` (base frame) reached from `q_current` ``[7]``.

    Never raises for a bad situation: a face too close, out of reach, or no safe IK solution gives
    a plan whose `status` and `reason` say what happened.
    """
    position, rotation, distance = listening_target(face, spec)
    face = np.asarray(face, float)
    span = float(np.linalg.norm(face - np.asarray(SHOULDER)))
    if span < spec.min_face_distance:
        return ListeningPlan(ListeningStatus.TOO_CLOSE, None, position, distance, float("nan"),
                             f"the face is {span:.2f} m from the shoulder; approaching needs at least "
                             f"{spec.min_face_distance:.2f} m", None)
    if distance > spec.max_distance:
        return ListeningPlan(ListeningStatus.UNREACHABLE, None, position, distance, float("nan"),
                             f"the face is {span:.2f} m from the shoulder: the end effector could get no closer than "
                             f"{distance:.2f} m (limit {spec.max_distance:.2f} m)", None)
    environment = dataclasses.replace(environment, talker=tuple(float(v) for v in face))
    dtype = arm.chain.body_pos.dtype
    target = IkTarget(jnp.asarray(position, dtype), jnp.asarray(rotation, dtype))
    azimuth = float(np.arctan2(face[1], face[0]))
    reasons = []
    best_error = float("nan")
    for starts in (np.asarray(q_current, float)[None], _random_starts(spec.random_starts, spec.seed, azimuth)):
        result = solve_ik(arm, target, jnp.asarray(starts, dtype), orientation="axis", margin=margins.joint * 2)
        q = np.asarray(result.q, float)
        error, angle = float(result.position_error), float(np.rad2deg(result.rotation_error))
        best_error = error if np.isnan(best_error) else min(best_error, error)
        if error > spec.position_tolerance or angle > spec.rotation_tolerance_deg:
            reasons.append(f"IK from {len(starts)} start(s) missed the target by {error * 100:.1f} cm, {angle:.1f} deg")
            continue
        report = check_pose(arm, q, environment, margins)
        if report.ok:
            return ListeningPlan(ListeningStatus.OK, q, position, distance, error, "", report)
        reasons.append(f"IK from {len(starts)} start(s) gave an unsafe pose: " + "; ".join(report.violations))
    status = ListeningStatus.UNSAFE if any("unsafe" in r for r in reasons) else ListeningStatus.UNREACHABLE
    return ListeningPlan(status, None, position, distance, best_error, " | ".join(reasons), None)
