"""A user's multichannel recording as the CLI reads it (`load_recording`, `describe_input`) and the BLSTM
masks `armear enhance` and `armear localize` compute from it (`masks_for`).

Every function raises `ValueError` with a message that names what came and what was expected.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armear_jax.cli.arguments import format_q

__all__ = ["describe_input", "load_recording", "masks_for"]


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
