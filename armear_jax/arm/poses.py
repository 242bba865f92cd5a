"""Named joint configurations (``armear_jax/arm/data/poses.json``), in radians, and pose files.

A pose file is JSON ``{"q_deg": [7 numbers], "q_rad": [7 numbers] (optional), ...}`` with any other
keys as metadata (what chose it, its score): `armear optimise-pose` writes one, `armear deploy` reads it.
"""

from __future__ import annotations

import json
import os
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np

__all__ = ["named_poses", "named_pose", "pose_reason", "load_pose_file", "save_pose_file"]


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


def load_pose_file(path) -> np.ndarray:
    """Joint angles ``[7]`` rad from a pose file; when both "q_deg" and "q_rad" are given they must
    agree (to 0.01 deg, modulo 360)."""
    path = Path(path)
    try:
        entry = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"cannot read pose file {str(path)!r}: {error}") from error
    if not isinstance(entry, dict) or ("q_deg" not in entry and "q_rad" not in entry):
        raise ValueError(f"pose file {str(path)!r} must be a JSON object with \"q_deg\": [7 numbers] "
                         "(and optionally \"q_rad\").")
    values = {key: _seven(entry[key], key, path) for key in ("q_deg", "q_rad") if key in entry}
    if "q_deg" not in values:
        return values["q_rad"]
    q = np.deg2rad(values["q_deg"])
    if "q_rad" in values:
        off = np.abs(np.mod(np.rad2deg(values["q_rad"]) - values["q_deg"] + 180.0, 360.0) - 180.0)
        if np.max(off) > 0.01:
            raise ValueError(f"pose file {str(path)!r}: q_deg and q_rad disagree by {np.max(off):.3f} deg at joint "
                             f"{int(np.argmax(off)) + 1}.")
    return q


def save_pose_file(path, q, **metadata) -> Path:
    """Write `q` ``[7]`` rad as a pose file (degrees and radians, plus JSON-able `metadata`), atomically."""
    q = np.asarray(q, float)
    if q.shape != (7,) or not np.all(np.isfinite(q)):
        raise ValueError(f"`q` must be 7 finite joint angles in radians; got {q!r}.")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps({"q_deg": np.rad2deg(q).round(6).tolist(), "q_rad": q.tolist(), **metadata}, indent=2)
    handle, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(handle, "w") as f:
        f.write(text + "\n")
    os.replace(tmp, path)
    return path


def _seven(value, key: str, path: Path) -> np.ndarray:
    try:
        q = np.asarray(value, float)
    except (TypeError, ValueError):
        q = np.zeros(0)
    if q.shape != (7,) or not np.all(np.isfinite(q)):
        raise ValueError(f"pose file {str(path)!r}: {key!r} must be 7 finite numbers; got {value!r}.")
    return q
