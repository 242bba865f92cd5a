"""Named joint configurations (``armear_jax/arm/data/poses.json``), in radians, and pose files.

The one pose-file format, written and read by every command that takes or makes a pose (`armear
optimise-pose` writes one; `armear deploy`, `score-pose`, `enhance --pose`, `localize --pose`, `show-pose
--pose`, `record --pose` and `run --start-pose` read it) is a JSON object::

    {"q_deg": [7 numbers], "q_rad": [7 numbers] (optional), ...any other keys: metadata}

``"q_deg"`` is canonical: joints 1-7 in degrees, as Kortex speaks them, used as written (no wrapping:
for a continuous joint 350 and -10 point the same way but plan different moves). ``"q_rad"`` (radians)
may be given beside it and must then agree with it, modulo 360 deg, to `POSE_TOLERANCE_DEG` per joint;
the angles used are ``"q_deg"``'s. A file with ``"q_rad"`` alone is read too. Other keys (what chose the
pose, its score, the talker's face as ``"talker_face_m"``, which `armear deploy` keeps its stand-off
from) are metadata. The same object is embedded as ``"pose"`` in `armear localize`'s ``localize.json`` and in
`armear record`'s sidecar (`pose_json` makes it, `pose_from_json` reads it).
"""

from __future__ import annotations

import json
import os
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np

__all__ = ["POSE_TOLERANCE_DEG", "named_poses", "named_pose", "pose_reason", "pose_json", "pose_from_json",
           "load_pose_file", "save_pose_file"]

POSE_TOLERANCE_DEG = 0.01
"""How far (degrees, per joint, modulo 360) a pose file's "q_rad" may be from its "q_deg"."""

_EXAMPLE = '{"q_deg": [0, 15, 180, -130, 0, 55, 90]}'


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


def pose_json(q) -> dict:
    """The JSON pose object of joint angles `q` ``[7]`` rad: ``{"q_deg": [7] (to 1e-6 deg), "q_rad": [7]}``,
    what pose files hold and what `localize.json` and recording sidecars embed as ``"pose"``."""
    q = np.asarray(q, float)
    if q.shape != (7,) or not np.all(np.isfinite(q)):
        raise ValueError(f"`q` must be 7 finite joint angles in radians; got {q!r}.")
    return {"q_deg": np.rad2deg(q).round(6).tolist(), "q_rad": q.tolist()}


def pose_from_json(entry, source: str = "pose") -> np.ndarray:
    """Joint angles ``[7]`` rad of a parsed JSON pose object (see the module docstring): ``"q_deg"``'s,
    checked against ``"q_rad"`` when both are given, else ``"q_rad"``'s. `ValueError` naming `source`,
    what came and what was expected otherwise."""
    if not isinstance(entry, dict):  # a user-input error like the others: the CLI turns ValueError into exit 2
        raise ValueError(  # noqa: TRY004
            f"{source} holds a JSON {_json_type(entry)}; expected an object like {_EXAMPLE} (\"q_deg\": 7 joint "
            "angles in degrees, optionally \"q_rad\": the same in radians).")
    if "q_deg" not in entry and "q_rad" not in entry:
        got = "has keys " + ", ".join(map(json.dumps, entry)) + " but no \"q_deg\"" if entry else "is an empty object"
        raise ValueError(f"{source} {got}; it must be a JSON object with \"q_deg\": 7 joint "
                         f"angles in degrees (optionally \"q_rad\": the same in radians), e.g. {_EXAMPLE}.")
    values = {key: _seven(entry[key], key, source) for key in ("q_deg", "q_rad") if key in entry}
    if "q_deg" not in values:
        return values["q_rad"]
    q = np.deg2rad(values["q_deg"])
    if "q_rad" in values:
        rad_deg = np.rad2deg(values["q_rad"])
        off = np.abs(np.mod(rad_deg - values["q_deg"] + 180.0, 360.0) - 180.0)
        if np.max(off) > POSE_TOLERANCE_DEG:
            j = int(np.argmax(off))
            raise ValueError(f"{source}: q_deg and q_rad disagree by {off[j]:.3f} deg at joint {j + 1} (\"q_deg\" "
                             f"{values['q_deg'][j]:g} deg, \"q_rad\" {values['q_rad'][j]:g} rad = {rad_deg[j]:.3f} "
                             f"deg); expected the same angles (within {POSE_TOLERANCE_DEG:g} deg, modulo 360), or "
                             "\"q_deg\" alone.")
    return q


def load_pose_file(path) -> np.ndarray:
    """Joint angles ``[7]`` rad from a pose file (see the module docstring; `pose_from_json` checks it)."""
    path = Path(path)
    source = f"pose file {str(path)!r}"
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ValueError(f"{source} does not exist; expected a JSON pose file like {_EXAMPLE}.") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"cannot read {source} ({error}); expected a JSON pose file like {_EXAMPLE}.") from None
    try:
        entry = json.loads(text)
    except ValueError as error:
        raise ValueError(f"{source} is not valid JSON ({error}); expected an object like {_EXAMPLE}.") from None
    return pose_from_json(entry, source)


def save_pose_file(path, q, **metadata) -> Path:
    """Write `q` ``[7]`` rad as a pose file (`pose_json`: degrees and radians, plus JSON-able `metadata`),
    atomically."""
    entry = pose_json(q)
    clash = sorted(set(entry) & set(metadata))
    if clash:
        raise ValueError(f"metadata keys {clash} would overwrite the pose; pass the pose as `q` only.")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps({**entry, **metadata}, indent=2)
    handle, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(handle, "w") as f:
        f.write(text + "\n")
    os.replace(tmp, path)
    return path


def _json_type(value) -> str:
    return {list: "array", str: "string", bool: "boolean", type(None): "null", int: "number",
            float: "number", dict: "object"}.get(type(value), type(value).__name__)


def _seven(value, key: str, source: str) -> np.ndarray:
    if not isinstance(value, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise ValueError(f"{source}: \"{key}\" must be a list of 7 numbers; got {json.dumps(value)}.")
    q = np.asarray(value, float)
    unit = "degrees" if key == "q_deg" else "radians"
    if q.shape != (7,):
        raise ValueError(f"{source}: \"{key}\" has {q.size} number{'s' if q.size != 1 else ''}; expected 7 finite "
                         f"numbers (joints 1-7, in {unit}).")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{source}: \"{key}\" holds non-finite values {q.tolist()}; expected 7 finite numbers "
                         f"(joints 1-7, in {unit}).")
    return q
