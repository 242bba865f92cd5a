"""Takes on disk: `write_recording` writes ``[C, N]`` audio as a WAV (FLAC up to its 8 channels) with a JSON
sidecar of its metadata; `pose_metadata` is the sidecar's pose entry. `hardware.recorder` re-exports both.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
from pathlib import Path

import numpy as np

__all__ = ["TARGET_RATE", "write_recording", "pose_metadata"]

TARGET_RATE = 16_000  # Hz: the library's rate


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="milliseconds")


def write_recording(path, audio: np.ndarray, metadata: dict | None = None, samplerate: int = TARGET_RATE) -> Path:
    """Write ``[C, N]`` float audio as a C-channel WAV (32-bit float) or FLAC (24-bit; the format holds
    at most 8 channels, so 16-mic takes go to WAV) at `path`, and
    `metadata` (pose, time, device, ...) plus the format as JSON next to it (``path`` with ``.json``).
    Returns the sidecar's path."""
    import soundfile

    path, audio = Path(path), np.asarray(audio)
    if audio.ndim != 2 or not 1 <= audio.shape[0] <= 64:
        raise ValueError(f"`audio` must be [C, N] with C <= 64 channels in rows; got shape {audio.shape}.")
    subtypes = {".wav": "FLOAT", ".flac": "PCM_24"}
    if path.suffix.lower() not in subtypes:
        raise ValueError(f"`path` must end in .wav or .flac; got {path.name!r}.")
    subtype = subtypes[path.suffix.lower()]
    if subtype == "PCM_24" and audio.shape[0] > 8:
        raise ValueError(f"FLAC holds at most 8 channels (a limit of the format); got {audio.shape[0]}. "
                         "Write the 16-channel take as .wav.")
    data = audio.T if subtype == "FLOAT" else np.clip(audio.T, -1.0, 1.0 - 2**-23)
    path.parent.mkdir(parents=True, exist_ok=True)
    soundfile.write(path, data, samplerate, subtype=subtype)
    sidecar = path.with_suffix(".json")
    record = {"audio": path.name, "samplerate": samplerate, "channels": int(audio.shape[0]),
              "frames": int(audio.shape[1]), "subtype": subtype, "written": _now(), **(metadata or {})}
    sidecar.write_text(json.dumps(record, indent=2, default=_jsonable) + "\n")
    return sidecar


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if dataclasses.is_dataclass(value):
        return dataclasses.asdict(value)
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def pose_metadata(q) -> dict:
    """The sidecar's pose entry for joint angles `q` ``[7]`` rad: the pose-file object ``{"q_deg", "q_rad"}``
    (`armear_jax.arm.pose_json`; `armear_jax.arm.pose_from_json` reads it back)."""
    from armear_jax.arm.poses import pose_json

    return pose_json(q)
