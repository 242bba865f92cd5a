"""Named joint configurations (``armear_jax/arm/data/poses.json``), in radians."""

from __future__ import annotations

import json
from importlib import resources

import numpy as np

__all__ = ["named_poses", "named_pose", "pose_reason"]


def _load() -> dict:
    return json.loads(resources.files("armear_jax.arm").joinpath("data/poses.json").read_text())["poses"]


def named_poses() -> dict[str, np.ndarray]:
    """All named poses ``{name: q [7] radians}``: home, retract, vertical, stat_1..3, face_detection."""
    return {name: np.deg2rad(np.asarray(entry["q"], float)) for name, entry in _load().items()}


def named_pose(name: str) -> np.ndarray:
    """One named pose ``[7]`` in radians; `ValueError` listing the names for an unknown one."""
    poses = named_poses()
    if name not in poses:
        raise ValueError(f"unknown pose {name!r}; expected one of {', '.join(sorted(poses))}.")
    return poses[name]


def pose_reason(name: str) -> str:
    """The line saying how the pose was chosen."""
    named_pose(name)
    return _load()[name]["why"]
