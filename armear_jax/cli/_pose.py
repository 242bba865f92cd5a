"""Shared input parsing of `armear enhance` and `armear localize`: the pose a recording was made at
(`parse_pose`, also behind `armear show-pose --pose` and `hardware.cli.resolve_pose`; pose files are read
by `armear_jax.arm.poses`, the one reader), the mic layout and the multichannel recording itself; and the
BLSTM masks both compute from it.

Every function raises `ValueError` with a message that names what came and what was expected;
the subcommands print it and exit with status 2 (as `armear show-pose` does).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["POSE_HELP", "describe_input", "format_q", "load_layout_arg", "load_recording", "masks_for",
           "parse_pose"]

POSE_HELP = ("the joint angles the recording was made at: a named pose (home, retract, vertical, stat_1..3, "
             "face_detection), seven comma-separated angles in degrees (e.g. --pose=0,15,180,-130,0,55,90; use '=' "
             "when the first angle is negative), or a pose file: JSON {\"q_deg\": [7 angles in degrees]}, "
             "optionally with \"q_rad\" (which must agree), as `armear optimise-pose` writes")

_EXPECTED = ("expected a named pose ({names}), seven comma-separated joint angles in degrees "
             "(e.g. 0,15,180,-130,0,55,90), or a JSON pose file with \"q_deg\" (7 numbers)")


def _names() -> str:
    from armear_jax.arm.poses import named_poses

    return ", ".join(sorted(named_poses()))


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _check_limits(q: np.ndarray, source: str) -> np.ndarray:
    from armear_jax.arm.kinematics import joint_limits

    lower, upper = joint_limits()
    for j in range(7):
        if not lower[j] - 1e-6 <= q[j] <= upper[j] + 1e-6:
            raise ValueError(f"pose {source}: joint {j + 1} at {math.degrees(q[j]):.1f} deg is outside its limits "
                             f"[{math.degrees(lower[j]):.1f}, {math.degrees(upper[j]):.1f}] deg; expected angles the "
                             "arm can take (degrees, joints 1-7 in order).")
    return q


def parse_pose(text: str) -> np.ndarray:
    """Joint angles ``[7]`` (radians) from a named pose, ``"a1,...,a7"`` in degrees, or a pose file
    (`armear_jax.arm.poses.load_pose_file`, the one format), checked against the joint limits."""
    from armear_jax.arm.poses import load_pose_file, named_pose

    text = str(text).strip()
    path = Path(text)
    if text.lower().endswith(".json") or (path.suffix and path.is_file()):
        return _check_limits(load_pose_file(path), f"file {str(path)!r}")
    if "," in text or _looks_numeric(text):
        parts = [p.strip() for p in text.split(",")]
        bad = [p for p in parts if not _looks_numeric(p)]
        if bad:
            raise ValueError(f"pose {text!r}: {bad[0]!r} is not a number; expected seven comma-separated joint "
                             "angles in degrees (e.g. 0,15,180,-130,0,55,90).")
        q = np.asarray([float(p) for p in parts], float)
        if q.size != 7:
            raise ValueError(f"pose {text!r} has {q.size} number{'s' if q.size != 1 else ''}; expected 7 "
                             "comma-separated joint angles in degrees, joints 1-7 (e.g. 0,15,180,-130,0,55,90).")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"pose {text!r} holds non-finite angles; expected 7 finite angles in degrees.")
        return _check_limits(np.deg2rad(q), repr(text))
    try:
        return named_pose(text)
    except ValueError:
        raise ValueError(f"unknown pose {text!r}; {_EXPECTED.format(names=_names())}.") from None


def format_q(q: np.ndarray) -> str:
    return ", ".join(f"{v:.1f}" for v in np.rad2deg(np.asarray(q, float)))


def load_layout_arg(path):
    """The `MicLayout` of ``--layout`` (None: the shipped 16-mic layout)."""
    from armear_jax.arm.layout import default_layout, load_layout

    return default_layout() if path is None else load_layout(path)


def load_recording(path, channels: int, layout_name: str = "the shipped layout") -> np.ndarray:
    """A ``[C, N]`` float32 recording at 16 kHz (resampled if needed), checked: C == `channels`, finite, not silent."""
    import soundfile as sf

    from armear_jax.datasets import load_audio
    from armear_jax.stft import N_FFT, SAMPLE_RATE

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"input {path} does not exist; expected a {channels}-channel audio file (WAV, FLAC).")
    try:
        info = sf.info(str(path))
        audio = load_audio(path, mono=False)
    except (RuntimeError, sf.LibsndfileError) as error:
        raise ValueError(f"input {path} could not be read as audio ({error}); expected a {channels}-channel audio "
                         "file (WAV, FLAC).") from None
    if audio.shape[0] != channels:
        raise ValueError(f"input {path} has {audio.shape[0]} channel{'s' if audio.shape[0] != 1 else ''}; expected "
                         f"{channels} (one per mic of {layout_name}, mic 1 first).")
    if audio.shape[1] < N_FFT:
        raise ValueError(f"input {path} has {audio.shape[1]} samples at {SAMPLE_RATE} Hz "
                         f"({info.frames} at {info.samplerate} Hz); expected at least {N_FFT} (a few seconds of speech "
                         "work best).")
    bad = ~np.isfinite(audio)
    if bad.any():
        channel = int(np.nonzero(bad.any(axis=1))[0][0]) + 1
        raise ValueError(f"input {path} has {int(bad.sum())} non-finite samples (NaN or inf; first in channel "
                         f"{channel}); expected finite audio.")
    silent = np.nonzero(np.max(np.abs(audio), axis=1) == 0)[0]
    if silent.size:
        raise ValueError(f"input {path}: channel{'s' if silent.size > 1 else ''} "
                         f"{', '.join(str(int(c) + 1) for c in silent)} {'are' if silent.size > 1 else 'is'} all "
                         "zeros; expected every mic to have recorded sound.")
    return np.asarray(audio, np.float32)


def describe_input(path) -> str:
    """``"16 ch, 2.18 s at 48000 Hz (resampled to 16000 Hz)"``."""
    import soundfile as sf

    from armear_jax.stft import SAMPLE_RATE

    info = sf.info(str(path))
    note = "" if info.samplerate == SAMPLE_RATE else f" (resampled to {SAMPLE_RATE} Hz)"
    return f"{info.channels} ch, {info.frames / info.samplerate:.2f} s at {info.samplerate} Hz{note}"


def masks_for(args, audio: np.ndarray, q: np.ndarray, prog: str):
    """The STFT ``[C, F, T]`` of `audio` ``[C, N]`` and its BLSTM masks ``[C, F, T]`` (weights ``args.weights``,
    default the shipped model), after printing the input line (``args.input``, the pose `q`); or exit
    status 2, with the error printed after `prog`, when the weights cannot be loaded."""
    import jax.numpy as jnp

    from armear_jax import pipeline as P
    from armear_jax.stft import stft

    try:
        masker = P.dnn_masker(args.weights)
    except (FileNotFoundError, ValueError) as error:
        print(f"{prog}: {error}")
        return 2
    print(f"{args.input}: {describe_input(args.input)}; pose {format_q(q)} deg", flush=True)
    spectrum = stft(jnp.asarray(audio, jnp.float32))
    return spectrum, masker(P.Recording(audio, q), spectrum)


def parse_reference(text: str | None, num_mics: int = 16) -> int | str:
    """0-based MVDR reference channel, "auto" or "auto-sdr" from the 1-based ``--reference`` (None: the last mic, mic 16
    of the shipped layout)."""
    from armear_jax.pipeline import AUTO_REFERENCES

    if text is None:
        return num_mics - 1
    if text.strip().lower() in AUTO_REFERENCES:
        return text.strip().lower()
    try:
        mic = int(text)
    except ValueError:
        mic = None
    if mic is None or not 1 <= mic <= num_mics:
        raise ValueError(f"--reference must be 1..{num_mics}, 'auto' or 'auto-sdr'; got {text!r}.")
    return mic - 1
