"""Unit conversions for the Kortex API edge (docs/gen3.md §5).

Kortex speaks degrees: measured joint angles in [0, 360), joint commands in degrees, and poses as
x, y, z in metres with theta_x/y/z in degrees, x-y-z *extrinsic* Tait-Bryan angles, i.e.
``R = Rz(θz) Ry(θy) Rx(θx)``. The library speaks radians and rotation matrices.
"""

from __future__ import annotations

import numpy as np

from armear_jax.grids import wrap_radians

__all__ = ["radians_to_kortex_degrees", "kortex_degrees_to_radians", "rotation_to_kortex_euler",
           "kortex_euler_to_rotation", "pose_to_kortex", "kortex_to_pose"]


def radians_to_kortex_degrees(q) -> np.ndarray:
    """Joint angles in radians ``[7]`` -> Kortex degrees in [0, 360), for messages that name a pose (FK input,
    IK guess). Not for a move's target: a continuous joint sent modulo 360 may turn the other way round."""
    return np.mod(np.rad2deg(np.asarray(q, dtype=float)), 360.0)


def kortex_degrees_to_radians(degrees) -> np.ndarray:
    """Kortex degrees ``[7]`` (any range, e.g. measured [0, 360)) -> radians in [-π, π).

    Every Gen3 joint's symmetric limits lie inside [-π, π), so wrapping recovers the
    library's angle for the limited joints 2, 4, 6 and a canonical one for the continuous joints.
    """
    return wrap_radians(np.deg2rad(np.asarray(degrees, dtype=float)))


def kortex_euler_to_rotation(theta_deg) -> np.ndarray:
    """Kortex ``(θx, θy, θz)`` degrees -> rotation matrix ``Rz(θz) Ry(θy) Rx(θx)`` ``[3, 3]``."""
    x, y, z = np.deg2rad(np.asarray(theta_deg, dtype=float))
    rx = np.array([[1, 0, 0], [0, np.cos(x), -np.sin(x)], [0, np.sin(x), np.cos(x)]])
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rz = np.array([[np.cos(z), -np.sin(z), 0], [np.sin(z), np.cos(z), 0], [0, 0, 1]])
    return rz @ ry @ rx


def rotation_to_kortex_euler(rotation) -> np.ndarray:
    """Rotation matrix ``[3, 3]`` -> Kortex ``(θx, θy, θz)`` degrees, θy in [-90, 90].

    At gimbal lock (θy = ±90°) θx is set to 0 and θz carries the remaining rotation.
    """
    r = np.asarray(rotation, dtype=float)
    if r.shape != (3, 3):
        raise ValueError(f"`rotation` must be [3, 3]; got shape {r.shape}.")
    sy = -r[2, 0]
    y = np.arcsin(np.clip(sy, -1.0, 1.0))
    if abs(sy) < 1 - 1e-9:
        x = np.arctan2(r[2, 1], r[2, 2])
        z = np.arctan2(r[1, 0], r[0, 0])
    else:
        x = 0.0
        z = np.arctan2(-r[0, 1], r[1, 1])
    return np.rad2deg(np.array([x, y, z]))


def pose_to_kortex(position, rotation) -> dict[str, float]:
    """Position (m) and rotation matrix -> a Kortex Pose dict ``x, y, z, theta_x, theta_y, theta_z``."""
    theta = rotation_to_kortex_euler(rotation)
    p = np.asarray(position, dtype=float)
    return {"x": p[0], "y": p[1], "z": p[2], "theta_x": theta[0], "theta_y": theta[1], "theta_z": theta[2]}


def kortex_to_pose(pose: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """Kortex Pose dict -> (position ``[3]`` m, rotation ``[3, 3]``)."""
    missing = {"x", "y", "z", "theta_x", "theta_y", "theta_z"} - set(pose)
    if missing:
        raise ValueError(f"Kortex pose lacks {sorted(missing)}; expected x, y, z (m) and theta_x/y/z (deg).")
    position = np.array([pose["x"], pose["y"], pose["z"]], float)
    return position, kortex_euler_to_rotation([pose["theta_x"], pose["theta_y"], pose["theta_z"]])
