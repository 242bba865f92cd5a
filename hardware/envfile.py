"""The ``--environment`` file of `armear run --backend real`: the cell every move is checked against, as JSON
``{"table_z", "floor_z", "room_min", "room_max", "workspace_radius" (optional)}`` in metres, base frame."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["ENVIRONMENT_KEYS", "load_environment"]

ENVIRONMENT_KEYS = ("table_z", "floor_z", "room_min", "room_max", "workspace_radius")


def load_environment(path):
    """The `Environment` of an environment file, checked; None: the library's defaults. ValueError names what is
    wrong (the file, the key, what it must be)."""
    from armear_jax.arm.safety import Environment

    if path is None:
        return Environment()
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"cannot read the environment file {str(path)!r}: {error}") from None
    if not isinstance(data, dict):  # a user-input error like the others: the CLI turns ValueError into exit 2
        raise ValueError(  # noqa: TRY004
            f"environment file {str(path)!r} must hold a JSON object with {', '.join(ENVIRONMENT_KEYS)}.")
    unknown = sorted(set(data) - set(ENVIRONMENT_KEYS))
    if unknown:
        raise ValueError(f"environment file {str(path)!r}: unknown key{'s' if len(unknown) > 1 else ''} "
                         f"{', '.join(map(repr, unknown))}; expected {', '.join(ENVIRONMENT_KEYS)} (metres, base frame; "
                         "the talker is found by the camera).")
    environment = Environment(**{key: _value(path, key, value) for key, value in data.items()})
    problems = _problems(environment)
    if problems:
        raise ValueError(f"environment file {str(path)!r}: " + "; ".join(problems) + ".")
    return environment


def _value(path: Path, key: str, value):
    size = 3 if key in ("room_min", "room_max") else None
    try:
        number = np.asarray(value, float)
    except (TypeError, ValueError):
        number = np.zeros(0)
    if number.shape != ((size,) if size else ()) or not np.all(np.isfinite(number)) or isinstance(value, bool):
        what = "3 finite numbers [x, y, z]" if size else "a finite number"
        raise ValueError(f"environment file {str(path)!r}: {key!r} must be {what} (m); got {value!r}.")
    return tuple(map(float, number)) if size else float(number)


def _problems(environment) -> list[str]:
    lo, hi = np.asarray(environment.room_min), np.asarray(environment.room_max)
    problems = []
    if not np.all(lo < hi):
        problems.append(f"room_min {list(lo)} must be below room_max {list(hi)} on every axis")
    if not (lo[0] < 0 < hi[0] and lo[1] < 0 < hi[1]):
        problems.append("the arm's base (x = y = 0) must be inside the room")
    if not lo[2] <= environment.floor_z <= environment.table_z < hi[2]:
        problems.append(f"need room_min z <= floor_z <= table_z < room_max z; got {lo[2]:g}, {environment.floor_z:g}, "
                        f"{environment.table_z:g}, {hi[2]:g}")
    if not environment.workspace_radius > 0:
        problems.append(f"workspace_radius must be > 0; got {environment.workspace_radius:g}")
    return problems
