"""What `armear listen` reads and writes: a 16-channel 16 kHz WAV (`read_input`), a timed joint trajectory
(`load_trajectory`, `JointStream`), the causal masker's weights (`load_causal_masker`), live 16 kHz chunks from
the 16SoundsUSB (`LiveCapture`, resampled across chunk edges), Ctrl-C as a stop request (`StopRequest`), and the
outputs written so a kill leaves whole files (`FramesWriter`, `write_wav`).

Every reader raises `ValueError` naming what came and what was expected.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np

__all__ = ["CHANNELS", "RATE", "read_input", "load_trajectory", "JointStream", "load_causal_masker", "LiveCapture",
           "StopRequest", "FramesWriter", "write_wav"]

CHANNELS = 16
RATE = 16_000  # Hz: the library's rate


def read_input(path) -> np.ndarray:
    """``[16, N]`` float32 from a 16-channel WAV at 16 kHz (finite, no silent channel, at least one window)."""
    import soundfile as sf

    from armear_jax.cli.recordings import load_recording

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"input {path} does not exist; expected a 16-channel WAV at {RATE} Hz.")
    try:
        info = sf.info(str(path))
    except (RuntimeError, sf.LibsndfileError) as error:
        raise ValueError(f"input {path} could not be read as audio ({error}); expected a 16-channel WAV at "
                         f"{RATE} Hz.") from None
    if info.channels != CHANNELS:
        raise ValueError(f"input {path} has {info.channels} channel{'s' if info.channels != 1 else ''}; expected "
                         f"{CHANNELS} (one per mic, mic 1 first, as `armear record` writes).")
    if info.samplerate != RATE:
        raise ValueError(f"input {path} is sampled at {info.samplerate} Hz; expected {RATE} Hz (a stream does not "
                         "resample files: convert it first, e.g. `sox IN.wav -r 16000 OUT.wav`).")
    return load_recording(path, CHANNELS)


def load_trajectory(path) -> dict:
    """``{"times_s" [K], "q_rad" [K, 7], "start_s", "file"}`` from a JSON ``{"times_s": [K], "q_deg": [[7] x K],
    "start_s": optional}``: times from 0 s, non-decreasing; every waypoint within the joint limits."""
    from armear_jax.arm.kinematics import joint_limits
    from armear_jax.arm.safety import validate_trajectory

    path = Path(path)
    expected = ('expected JSON {"times_s": [K seconds from 0], "q_deg": [K lists of 7 joint angles in degrees], '
                '"start_s": seconds into the recording (optional, default 0)}')
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"trajectory {path} could not be read ({error}); {expected}.") from None
    if not isinstance(data, dict) or "times_s" not in data or "q_deg" not in data:
        raise ValueError(f"trajectory {path} lacks \"times_s\" or \"q_deg\"; {expected}.")
    try:
        times = np.asarray(data["times_s"], float)
        q_deg = np.asarray(data["q_deg"], float)
        start_s = float(data.get("start_s", 0.0))
    except (TypeError, ValueError):
        raise ValueError(f"trajectory {path} holds values that are not numbers (or ragged lists); "
                         f"{expected}.") from None
    if q_deg.ndim != 2 or q_deg.shape[1] != 7 or len(q_deg) < 1 or times.shape != (len(q_deg),):
        raise ValueError(f"trajectory {path}: \"times_s\" has shape {list(times.shape)} and \"q_deg\" "
                         f"{list(q_deg.shape)}; expected [K] and [K, 7] with K >= 1 ({expected}).")
    if not np.isfinite(start_s):
        raise ValueError(f"trajectory {path}: \"start_s\" is {start_s}; expected a finite number of seconds.")
    try:
        times, q = validate_trajectory(times, np.deg2rad(q_deg))
    except ValueError as error:
        raise ValueError(f"trajectory {path}: {error}") from None
    if times[0] != 0.0:
        raise ValueError(f"trajectory {path}: \"times_s\" starts at {times[0]:g} s; expected 0 (\"start_s\" places "
                         "the move in the recording).")
    lower, upper = joint_limits()
    outside = np.argwhere((q < np.asarray(lower) - 1e-6) | (q > np.asarray(upper) + 1e-6))
    if outside.size:
        k, j = (int(v) for v in outside[0])
        raise ValueError(f"trajectory {path}: waypoint {k} puts joint {j + 1} at {q_deg[k, j]:.1f} deg, outside its "
                         f"limits [{np.rad2deg(lower[j]):.1f}, {np.rad2deg(upper[j]):.1f}] deg.")
    return {"times_s": times, "q_rad": q, "start_s": start_s, "file": str(path)}


class JointStream:
    """The joint angles ``[count, 7]`` (rad, float32) of hops ``first .. first + count - 1``: a still pose, or a
    trajectory at the end of each hop (`room.moving.hop_joints`' convention, held after the last waypoint)."""

    def __init__(self, q=None, trajectory: dict | None = None, hop: int = 128):
        if (q is None) == (trajectory is None):
            raise ValueError("give a pose or a trajectory, not both.")
        self.q, self.trajectory, self.hop = None if q is None else np.asarray(q, np.float32), trajectory, hop

    def __call__(self, first: int, count: int) -> np.ndarray:
        if self.q is not None:
            return np.broadcast_to(self.q, (count, 7)).copy()
        from armear_jax.room.moving import joints_at

        t = np.arange(first + 1, first + count + 1) * self.hop / RATE
        tr = self.trajectory
        return joints_at(tr["times_s"], tr["q_rad"], t, tr["start_s"]).astype(np.float32)


def load_causal_masker(path, default: bool = False):
    """(config, variables) of a causal mask network; ValueError naming the path when it is missing or not causal."""
    from armear_jax.mask_net import load_mask_net

    path = Path(path)
    meta = path.with_suffix(".json")
    if not path.is_file() or not meta.is_file():
        what = "the shipped causal masker's weights" if default else "the causal masker's weights"
        raise ValueError(f"{what} {path} (with its config {meta.name}) are missing; train a causal mask network "
                         "(`armear train --config causal --workdir DIR`) and pass --weights DIR/mask_net.msgpack.")
    try:
        config, variables = load_mask_net(path)
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ValueError(f"--weights {path} could not be loaded as a mask network ({error}).") from None
    if config.bidirectional:
        raise ValueError(f"--weights {path} holds a bidirectional mask network (hidden {config.hidden}); a stream "
                         "needs a causal one (`armear train --config causal`).")
    return config, variables


class LiveCapture:
    """16 kHz chunks ``[16, count]`` from a running `hardware.recorder.Recorder`. At 48 kHz each chunk is
    resampled with `PAD` device samples of context on either side (``resample_poly``'s filter reaches 30), so
    chunk after chunk equals resampling the whole capture (less its last few samples), at a look-ahead of
    PAD / 48 kHz = 0.7 ms."""

    PAD = 33  # device samples, a multiple of 3 covering the 61-tap filter's half-length

    def __init__(self, recorder, timeout_s: float = 5.0):
        rate = recorder.config.samplerate
        if rate % RATE:
            raise ValueError(f"the device rate must be a multiple of {RATE} Hz; got {rate}.")
        self.recorder, self.ratio, self.timeout_s = recorder, rate // RATE, timeout_s
        self.pad = self.PAD if self.ratio > 1 else 0

    def available(self, first: int) -> int:
        """16 kHz samples from `first` that can be read now."""
        return max(0, (self.recorder.frames_written - self.pad) // self.ratio - first)

    def read(self, first: int, count: int, stop=None) -> np.ndarray:
        """Samples ``first .. first + count - 1`` (16 kHz), waiting for them; fewer once `stop` is set (what has
        come). TimeoutError when the device delivers nothing for `timeout_s`."""
        written, changed = self.recorder.frames_written, time.monotonic()
        while self.available(first) < count and not (stop is not None and stop.requested):
            time.sleep(0.005)
            if self.recorder.frames_written != written:
                written, changed = self.recorder.frames_written, time.monotonic()
            elif time.monotonic() - changed > self.timeout_s:
                raise TimeoutError(f"the device delivered nothing for {self.timeout_s:g} s; is it still streaming?")
        count = min(count, self.available(first))
        if self.ratio == 1:
            return self.recorder.device_frames(first, count)
        from scipy.signal import resample_poly

        lo, hi = first * self.ratio - self.pad, (first + count) * self.ratio + self.pad
        frames = self.recorder.device_frames(max(lo, 0), hi - max(lo, 0))
        if lo < 0:
            frames = np.concatenate([np.zeros((CHANNELS, -lo), np.float32), frames], axis=1)
        out = resample_poly(frames, 1, self.ratio, axis=-1)
        return np.asarray(out[:, self.pad // self.ratio:self.pad // self.ratio + count], np.float32)


class StopRequest:
    """Inside ``with StopRequest() as stop:`` Ctrl-C (SIGINT) and SIGTERM set ``stop.signum`` instead of raising, so
    the stream finishes its chunk and writes its outputs; a second Ctrl-C raises KeyboardInterrupt. Outside the
    main thread (no handlers can be set) it is inert."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.signum: int | None = None
        self._previous = {}

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def _handle(self, signum, frame):
        if self.signum is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.signum = signum

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        return self

    def __exit__(self, *exc) -> bool:
        for s, handler in self._previous.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        return False


class FramesWriter:
    """``frames.jsonl``, one JSON object a line, flushed after every chunk: written in place while `live` (a kill
    loses at most the chunk in flight), else to ``frames.jsonl.tmp`` renamed on `close` (a whole file or none)."""

    def __init__(self, path, live: bool):
        self.path = Path(path)
        self.target = self.path if live else self.path.with_name(self.path.name + ".tmp")
        self.file = open(self.target, "w")

    def write(self, records: list[dict]) -> None:
        self.file.write("".join(json.dumps(r, allow_nan=False) + "\n" for r in records))
        self.file.flush()

    def close(self) -> None:
        self.file.close()
        if self.target != self.path:
            os.replace(self.target, self.path)


def write_wav(path, signal_: np.ndarray, rate: int = RATE) -> None:
    """A mono float WAV through a temporary file and a rename."""
    import soundfile as sf

    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    sf.write(tmp, np.asarray(signal_, np.float32), rate, subtype="FLOAT", format="WAV")
    os.replace(tmp, path)
