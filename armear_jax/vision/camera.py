"""The simulated wrist RGB-D camera and the face's 3-D position in the base frame.

`SimulatedCamera` renders the Gen3 vision module from MuJoCo (headless: ``MUJOCO_GL=egl``): colour
640 x 480 from ``wrist_color`` and depth 480 x 270 from ``wrist_depth``, each at the docs/gen3.md
§4 intrinsics, depth as metric distance along the optical axis with a noise model (σ growing with
z², dropouts reported as 0). `face_position` turns a detection and several depth frames into
the face centre in the base frame: depth pixels are back-projected in the depth camera's
optical frame, moved into the colour frame (the depth→colour transform), those that land in
the central patch of the face box give a median depth, and the box centre is back-projected
at that depth, then mapped to the base frame by the colour camera's pose from FK at capture.
Optical frames: x right, y down, z forward.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from armear_jax.arm.gen3 import COLOR_INTRINSICS_640, DEPTH_INTRINSICS_480

__all__ = ["Intrinsics", "Capture", "DepthNoise", "SimulatedCamera", "face_position", "COLOR", "DEPTH"]


@dataclasses.dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (fx, fy, cx, cy) of a W x H image."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def back_project(self, u, v, z):
        """Optical-frame points ``[..., 3]`` of pixels (u, v) at depth z (m)."""
        u, v, z = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float), np.asarray(z, float))
        return np.stack([(u - self.cx) / self.fx * z, (v - self.cy) / self.fy * z, z], -1)

    def project(self, points):
        """Pixels ``[..., 2]`` of optical-frame points ``[..., 3]`` (z > 0)."""
        points = np.asarray(points, float)
        z = points[..., 2]
        return np.stack([self.fx * points[..., 0] / z + self.cx, self.fy * points[..., 1] / z + self.cy], -1)


COLOR = Intrinsics(*COLOR_INTRINSICS_640)
DEPTH = Intrinsics(*DEPTH_INTRINSICS_480)


@dataclasses.dataclass(frozen=True)
class DepthNoise:
    """Depth error of a stereo/structured-light sensor: ``σ(z) = sigma0 + k z²`` (m), dropouts with
    probability ``dropout0 + dropout_slope z`` and beyond `max_range` (reported as 0), as the vision
    module's depth does."""

    sigma0: float = 0.001
    k: float = 0.003
    dropout0: float = 0.01
    dropout_slope: float = 0.02
    max_range: float = 6.0

    def apply(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        noisy = depth + rng.standard_normal(depth.shape) * (self.sigma0 + self.k * depth**2)
        drop = rng.random(depth.shape) < self.dropout0 + self.dropout_slope * depth
        return np.where(drop | (depth <= 0) | (depth > self.max_range), 0.0, noisy).astype(np.float32)


@dataclasses.dataclass(frozen=True)
class Capture:
    """One capture: RGB ``[H, W, 3]`` uint8, depth frames ``[K, H', W']`` (m, 0 = no data), the
    colour and depth optical frames' poses in the base frame (position ``[3]``, rotation ``[3, 3]``),
    and the intrinsics the images were taken with (default: the vision module's at 640 x 480 / 480 x 270)."""

    rgb: np.ndarray
    depth: np.ndarray
    color_position: np.ndarray
    color_rotation: np.ndarray
    depth_position: np.ndarray
    depth_rotation: np.ndarray
    color_intrinsics: Intrinsics = COLOR
    depth_intrinsics: Intrinsics = DEPTH


class SimulatedCamera:
    """Render the wrist camera of `arm` (an `ArmModel`, e.g. from `arm.build_scene`) at joint angles q."""

    def __init__(self, arm, noise: DepthNoise | None = DepthNoise(), seed: int = 0):
        os.environ.setdefault("MUJOCO_GL", "egl")
        import mujoco

        self._mujoco, self.arm, self.noise = mujoco, arm, noise
        self._data = mujoco.MjData(arm.mj_model)
        self._color = mujoco.Renderer(arm.mj_model, COLOR.height, COLOR.width)
        self._depth = mujoco.Renderer(arm.mj_model, DEPTH.height, DEPTH.width)
        self._depth.enable_depth_rendering()
        self._rng = np.random.default_rng(seed)
        import jax

        from armear_jax.arm.kinematics import forward_kinematics

        self._frames = jax.jit(lambda q: forward_kinematics(arm, q))  # closes over the model (see kinematics)

    def capture(self, q, frames: int = 5) -> Capture:
        """RGB and `frames` depth frames at joint angles `q` ``[7]`` (rad); the scene is static."""
        self._data.qpos[:] = np.asarray(q, float)
        self._mujoco.mj_forward(self.arm.mj_model, self._data)
        self._color.update_scene(self._data, camera="wrist_color")
        rgb = self._color.render().copy()
        self._depth.update_scene(self._data, camera="wrist_depth")
        clean = self._depth.render().astype(np.float64)
        depth = np.stack([self.noise.apply(clean, self._rng) if self.noise else clean.astype(np.float32)
                          for _ in range(frames)])
        f = self._frames(np.asarray(q, np.float32))
        return Capture(rgb, depth, *(np.asarray(x, float) for x in (f.color_position, f.color_rotation,
                                                                     f.depth_position, f.depth_rotation)))

    def close(self) -> None:
        self._color.close()
        self._depth.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def face_position(capture: Capture, box, patch: float = 0.4, color: Intrinsics | None = None,
                  depth: Intrinsics | None = None) -> np.ndarray | None:
    """The face centre ``[3]`` in the base frame from a colour-image `box` (x, y, w, h), or None
    when no valid depth lands in the central `patch` (share of the box's width and height).
    `color` and `depth` default to the capture's own intrinsics."""
    color = capture.color_intrinsics if color is None else color
    depth = capture.depth_intrinsics if depth is None else depth
    x, y, w, h = box
    u0, v0 = x + w / 2, y + h / 2
    # depth pixels -> depth optical frame -> colour optical frame -> colour pixels
    vv, uu = np.mgrid[0:depth.height, 0:depth.width]
    depth_to_color = capture.color_rotation.T @ capture.depth_rotation
    offset = capture.color_rotation.T @ (capture.depth_position - capture.color_position)
    values = []
    for frame in capture.depth:
        valid = frame > 0
        points = depth.back_project(uu[valid], vv[valid], frame[valid]) @ depth_to_color.T + offset
        pixels = color.project(points)
        inside = (np.abs(pixels[:, 0] - u0) <= patch * w / 2) & (np.abs(pixels[:, 1] - v0) <= patch * h / 2)
        values.append(points[inside, 2])
    z = np.concatenate(values)
    if z.size == 0:
        return None
    centre = color.back_project(u0, v0, np.median(z))
    return capture.color_rotation @ centre + capture.color_position
