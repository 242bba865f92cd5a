"""Training data: mixtures made on the fly, on the device, from speech x noise x RIR banks.

Banks are built once per run (`build_banks`): speech (the embedded set or a LibriSpeech, DNS or
plain folder), noise (the six industrial types at several seeds, or a DNS/plain noise folder),
RIR pairs (talker and noise to one mic, simulated in random shoebox rooms, or SLR28 files).
`make_batch(banks, key, ...)` is a pure jitted function of a PRNG key: the batch of step s is
``fold_in(data_seed, s)``, so a resumed run sees exactly the data it would have seen.
Target: the IRM of eq. 1 with the reverberant speech image as X (the paper's choice).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import datasets as D
from armear_jax import room as R
from armear_jax.masks import ideal_ratio_mask
from armear_jax.mask_net import log_magnitude
from armear_jax.numerics import safe_abs, safe_divide
from armear_jax.stft import SAMPLE_RATE, stft

TRAIN_NOISE_SEEDS = tuple(range(8))
VAL_NOISE_SEEDS = (100, 101)
RIR_SECONDS = 0.75


class Banks(NamedTuple):
    """Device arrays the batches are cut from (rows zero-padded; lengths in samples)."""

    speech: jax.Array  # [U, Ls]
    speech_lengths: jax.Array  # [U]
    noise: jax.Array  # [K, Ln]
    noise_lengths: jax.Array  # [K]
    rirs: jax.Array  # [R, 2, Lr] (talker -> mic, noise source -> mic)


class Batch(NamedTuple):
    """One batch ``[B, T, F]``: network input log|Y|, target IRM, and |Y|, |X| for the MSA loss."""

    features: jax.Array
    irm: jax.Array
    mag_mixture: jax.Array
    mag_speech: jax.Array


def _pad_rows(signals: list[np.ndarray], min_length: int) -> tuple[np.ndarray, np.ndarray]:
    length = max(min_length, max(len(s) for s in signals))
    rows = np.zeros((len(signals), length), np.float32)
    for i, s in enumerate(signals):
        rows[i, : len(s)] = s
    return rows, np.array([len(s) for s in signals], np.int32)


def _checked(audio: np.ndarray, path) -> np.ndarray:
    if audio.size == 0 or not np.all(np.isfinite(audio)) or np.max(np.abs(audio)) < 1e-6:
        raise ValueError(f"{path}: the audio is empty, silent (peak below 1e-6) or not finite; remove it from the "
                         "data folder.")
    return audio


def _folder_speech(root: str) -> list[D.Utterance]:
    root_path = Path(root)
    if any(root_path.glob("*/*/*.trans.txt")):
        return D.librispeech(root_path)
    if any(p.is_dir() and p.name.startswith("clean") for p in root_path.rglob("*")):
        return D.dns_challenge(root_path)[0]
    return D.wav_folder(root_path)


def load_speech(speech_dir: str | None, split: str) -> list[np.ndarray]:
    """Mono 16 kHz speech signals (other rates are resampled, multichannel files averaged to mono)."""
    items = D.embedded_speech(split) if speech_dir is None else _folder_speech(speech_dir)
    if speech_dir is not None:  # a user's folder: the last 10 % validate
        cut = max(1, len(items) // 10)
        items = items[:-cut] if split == "train" else items[-cut:]
    return [_checked(u.load(), u.path) for u in items]


def load_noise(noise_dir: str | None, split: str, seconds: float = 6.0) -> list[np.ndarray]:
    """Noise signals: the industrial types at the split's seeds, or the files of a DNS/plain folder."""
    if noise_dir is None:
        seeds = TRAIN_NOISE_SEEDS if split == "train" else VAL_NOISE_SEEDS
        n = int(seconds * SAMPLE_RATE)
        return [R.industrial_noise(kind, n, seed) for kind in R.NOISE_TYPES for seed in seeds]
    root = Path(noise_dir)
    noise_dirs = [d for d in root.rglob("*") if d.is_dir() and d.name.startswith("noise")] or [root]
    files = sorted(p for d in noise_dirs for p in d.rglob("*") if p.suffix.lower() in (".wav", ".flac", ".ogg"))
    if not files:
        raise ValueError(f"no noise audio files (.wav, .flac, .ogg) under {root}.")
    cut = max(1, len(files) // 10)
    files = files[:-cut] if split == "train" else files[-cut:]
    return [_checked(D.load_audio(p), p) for p in files]


def simulate_rirs(seed: int, count: int, rt60_range=(0.2, 0.9), length: int = int(RIR_SECONDS * SAMPLE_RATE)):
    """`count` RIR pairs ``[R, 2, L]`` (talker -> mic, noise -> mic) in random shoebox rooms (3-8 x 3-8 x
    2.4-3.5 m, uniform absorption for an RT60 drawn from `rt60_range`), sources 0.5-3 m from the mic;
    image sources to order 6 plus the stochastic tail."""
    rng = np.random.default_rng([seed, 28])
    sizes = rng.uniform([3.0, 3.0, 2.4], [8.0, 8.0, 3.5], (count, 3))
    rt60 = rng.uniform(*rt60_range, count)
    alpha = np.array([float(R.absorption_from_rt60(size, t)) for size, t in zip(sizes, rt60)])
    mics = rng.uniform(0.5, sizes - 0.5)
    sources = []
    for _ in range(2):
        direction = rng.standard_normal((count, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        sources.append(np.clip(mics + rng.uniform(0.5, 3.0, (count, 1)) * direction, 0.3, sizes - 0.3))
    sources = np.stack(sources, 1)  # [R, 2, 3]

    @jax.jit
    def one(size, absorption, mic, pair, key):
        room = R.Room(jnp.zeros(3, jnp.float32), size, jnp.full((6,), absorption))
        return jnp.stack([R.room_impulse_response(room, pair[i], mic[None], length, 6, tail=True,
                                                  key=jax.random.fold_in(key, i))[0] for i in range(2)])

    keys = jax.random.split(jax.random.PRNGKey(seed), count)
    args = [jnp.asarray(x, jnp.float32) for x in (sizes, alpha, mics, sources)]
    return jax.lax.map(lambda a: one(*a), (*args, keys))


def build_banks(speech_dir, noise_dir, rir_dir, split: str, num_rooms: int, rt60_range, seed: int,
                segment: int) -> Banks:
    """Host-side loading, then one transfer to the device (replicated over a data-parallel mesh)."""
    speech, speech_lengths = _pad_rows(load_speech(speech_dir, split), segment)
    noise, noise_lengths = _pad_rows(load_noise(noise_dir, split), segment)
    if rir_dir is None:
        rirs = np.asarray(simulate_rirs(seed + (0 if split == "train" else 1), num_rooms, rt60_range))
    else:
        entries = D.slr28_rirs(rir_dir)
        loaded = [_checked(e.load()[0], e.path)[: int(RIR_SECONDS * SAMPLE_RATE)] for e in entries]
        rows, _ = _pad_rows(loaded, int(RIR_SECONDS * SAMPLE_RATE))
        order = np.random.default_rng(seed).permutation(len(rows))  # talker and noise from different RIRs
        rirs = np.stack([rows, rows[order]], 1)
    return Banks(*(jnp.asarray(x) for x in (speech, speech_lengths, noise, noise_lengths, rirs)))


def _crop(rows, lengths, index, key, segment: int):
    start = jax.random.randint(key, (), 0, jnp.maximum(lengths[index] - segment, 0) + 1)
    return jax.lax.dynamic_slice(rows[index], (start,), (segment,))


def mixture(banks: Banks, key: jax.Array, segment: int, snr_db, gain_db, reverb_probability: float):
    """One training mixture: (reverberant speech image ``[N]``, noise image ``[N]``) at a random SNR and level."""
    k = jax.random.split(key, 8)
    speech = _crop(banks.speech, banks.speech_lengths, jax.random.randint(k[0], (), 0, banks.speech.shape[0]),
                   k[1], segment)
    noise = _crop(banks.noise, banks.noise_lengths, jax.random.randint(k[2], (), 0, banks.noise.shape[0]),
                  k[3], segment)
    pair = banks.rirs[jax.random.randint(k[4], (), 0, banks.rirs.shape[0])]  # [2, Lr]
    reverb = jax.random.uniform(k[5], dtype=jnp.float32) < reverb_probability
    x = jnp.where(reverb, R.convolve(speech, pair[:1])[0], speech)
    b = jnp.where(reverb, R.convolve(noise, pair[1:])[0], noise)
    snr = jax.random.uniform(k[6], dtype=jnp.float32, minval=snr_db[0], maxval=snr_db[1])
    b = b * jnp.sqrt(safe_divide(jnp.sum(x**2), jnp.sum(b**2) * 10 ** (snr / 10)))
    level = 0.05 * 10 ** (jax.random.uniform(k[7], dtype=jnp.float32, minval=gain_db[0], maxval=gain_db[1]) / 20)
    scale = safe_divide(level, jnp.sqrt(jnp.mean((x + b) ** 2)))
    return x * scale, b * scale


@functools.partial(jax.jit, static_argnames=("batch_size", "segment", "snr_db", "gain_db", "reverb_probability"))
def make_batch(banks: Banks, key: jax.Array, batch_size: int, segment: int, snr_db=(-5.0, 15.0),
               gain_db=(-10.0, 10.0), reverb_probability: float = 0.9) -> Batch:
    """A batch of `batch_size` mixtures of `segment` samples as `Batch` ``[B, T, F]``."""
    keys = jax.random.split(key, batch_size)
    x, b = jax.vmap(lambda k: mixture(banks, k, segment, snr_db, gain_db, reverb_probability))(keys)  # [B, N]
    spec_x, spec_b = stft(x), stft(b)  # [B, F, T]
    spec_y = spec_x + spec_b
    swap = lambda a: jnp.swapaxes(a, 1, 2)  # noqa: E731 -> [B, T, F]
    return Batch(swap(log_magnitude(spec_y)), swap(ideal_ratio_mask(spec_x, spec_b)), swap(safe_abs(spec_y)),
                 swap(safe_abs(spec_x)))
