"""Training data: mixtures made on the fly, on the device, from speech x noise x RIR banks.

Banks are built once per run (`build_banks`): speech (the embedded set's split, whole speakers held out,
or a LibriSpeech, DNS or plain folder), noise (`splits.TRAINING_NOISES` at the split's seeds, or a
DNS/plain noise folder), RIR pairs (talker and noise to one mic, simulated in random shoebox rooms that
keep away from the evaluation rooms, or SLR28 files). Each mixture is randomised as a real recording
varies (`mixture`): room, SNR, the talker's and the mic's responses, the room tone and self-noise of
`room.realism` at a random absolute level, and the input level; the network sees the level-normalised
features of `mask_net.predict_masks`, so the level itself cannot matter.
`make_batch(banks, key, ...)` is a pure jitted function of a PRNG key: the batch of step s is
``fold_in(data_seed, s)``, so a resumed run sees exactly the data it would have seen.
Target: the IRM of eq. 1 with the reverberant speech image as X (the paper's choice).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import datasets as D
from armear_jax import room as R
from armear_jax import splits
from armear_jax.masks import ideal_ratio_mask
from armear_jax.mask_net import log_magnitude, normalise_level
from armear_jax.numerics import safe_abs, safe_divide
from armear_jax.room.realism import LAB, P_REF, room_tone_psd
from armear_jax.stft import SAMPLE_RATE, stft

NOISE_SEEDS_PER_KIND = {"train": 12, "validation": 2}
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


def _split_name(split: str) -> str:
    return "validation" if split in ("validation", "test") else "train"  # "test": the old name of validation


def load_speech(speech_dir: str | None, split: str) -> list[np.ndarray]:
    """Mono 16 kHz speech signals of `split` ("train" or "validation"; other rates are resampled,
    multichannel files averaged to mono). The embedded set's test speakers are never loaded here."""
    split = _split_name(split)
    items = D.embedded_speech(split) if speech_dir is None else _folder_speech(speech_dir)
    if speech_dir is not None:  # a user's folder: the last 10 % validate
        cut = max(1, len(items) // 10)
        items = items[:-cut] if split == "train" else items[-cut:]
    return [_checked(u.load(), u.path) for u in items]


def noise_items(split: str) -> list[tuple[str, int]]:
    """The (kind, seed) pairs of the built-in noise bank of `split`: every `splits.TRAINING_NOISES` kind at
    `NOISE_SEEDS_PER_KIND` seeds of the split's range."""
    split = _split_name(split)
    return [(kind, splits.noise_seed(split, i)) for kind in splits.TRAINING_NOISES
            for i in range(NOISE_SEEDS_PER_KIND[split])]


def load_noise(noise_dir: str | None, split: str, seconds: float = 6.0) -> list[np.ndarray]:
    """Noise signals: `noise_items` of the split, or the files of a DNS/plain folder."""
    if noise_dir is None:
        n = int(seconds * SAMPLE_RATE)
        return [R.industrial_noise(kind, n, seed) for kind, seed in noise_items(split)]
    root = Path(noise_dir)
    noise_dirs = [d for d in root.rglob("*") if d.is_dir() and d.name.startswith("noise")] or [root]
    files = sorted(p for d in noise_dirs for p in d.rglob("*") if p.suffix.lower() in (".wav", ".flac", ".ogg"))
    if not files:
        raise ValueError(f"no noise audio files (.wav, .flac, .ogg) under {root}.")
    cut = max(1, len(files) // 10)
    files = files[:-cut] if _split_name(split) == "train" else files[-cut:]
    return [_checked(D.load_audio(p), p) for p in files]


class Rooms(NamedTuple):
    """Random shoeboxes ``sizes [R, 3]`` (m), ``rt60 [R]`` (s), ``mics [R, 3]``, ``sources [R, 2, 3]``."""

    sizes: np.ndarray
    rt60: np.ndarray
    mics: np.ndarray
    sources: np.ndarray


def draw_rooms(seed: int, count: int, rt60_range=(0.2, 1.0)) -> Rooms:
    """`count` random rooms (3-8 x 3-8 x 2.4-3.5 m, RT60 uniform in `rt60_range`), a mic 0.5 m or more from
    the walls and two sources (talker, noise) 0.5-3 m from it; rooms near an evaluation room
    (`splits.room_allowed_for_training`) are redrawn."""
    rng = np.random.default_rng([seed, 28])
    sizes, rt60 = [], []
    while len(sizes) < count:
        size, t = rng.uniform([3.0, 3.0, 2.4], [8.0, 8.0, 3.5]), rng.uniform(*rt60_range)
        if splits.room_allowed_for_training(size, t):
            sizes.append(size)
            rt60.append(t)
    return _placed(rng, np.array(sizes), np.array(rt60))


def _placed(rng, sizes: np.ndarray, rt60: np.ndarray) -> Rooms:
    """`Rooms` of `sizes` ``[R, 3]``: a mic 0.5 m or more from the walls, two sources 0.5-3 m from it."""
    mics = rng.uniform(0.5, sizes - 0.5)
    sources = []
    for _ in range(2):
        direction = rng.standard_normal((len(sizes), 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        sources.append(np.clip(mics + rng.uniform(0.5, 3.0, (len(sizes), 1)) * direction, 0.3, sizes - 0.3))
    return Rooms(sizes, rt60, mics, np.stack(sources, 1))


def simulate_rirs(seed: int, count: int, rt60_range=(0.2, 1.0), length: int = int(RIR_SECONDS * SAMPLE_RATE),
                  rooms: Rooms | None = None):
    """`count` RIR pairs ``[R, 2, L]`` (talker -> mic, noise -> mic) in the rooms of `draw_rooms` (or the
    given `rooms`); image sources to order 6 plus the stochastic tail."""
    rooms = draw_rooms(seed, count, rt60_range) if rooms is None else rooms
    alpha = np.array([float(R.absorption_from_rt60(size, t)) for size, t in zip(rooms.sizes, rooms.rt60)])

    @jax.jit
    def one(size, absorption, mic, pair, key):
        room = R.Room(jnp.zeros(3, jnp.float32), size, jnp.full((6,), absorption))
        return jnp.stack([R.room_impulse_response(room, pair[i], mic[None], length, 6, tail=True,
                                                  key=jax.random.fold_in(key, i))[0] for i in range(2)])

    keys = jax.random.split(jax.random.PRNGKey(seed), len(rooms.rt60))
    args = [jnp.asarray(x, jnp.float32) for x in (rooms.sizes, alpha, rooms.mics, rooms.sources)]
    return jax.lax.map(lambda a: one(*a), (*args, keys))


def rooms_in(size, rt60: float, count: int, seed: int) -> Rooms:
    """`count` placements (mic and two sources, as `draw_rooms`) in one shoebox of `size` and `rt60`."""
    rng = np.random.default_rng([seed, 29])
    return _placed(rng, np.tile(np.asarray(size, float), (count, 1)), np.full(count, float(rt60)))


def rir_seed(seed: int, split: str) -> int:
    """The room seed of `split` for a run's `data_seed`: training and validation rooms differ."""
    return seed + (0 if _split_name(split) == "train" else 1)


def build_banks(speech_dir, noise_dir, rir_dir, split: str, num_rooms: int, rt60_range, seed: int,
                segment: int) -> Banks:
    """Host-side loading, then one transfer to the device (replicated over a data-parallel mesh)."""
    speech, speech_lengths = _pad_rows(load_speech(speech_dir, split), segment)
    noise, noise_lengths = _pad_rows(load_noise(noise_dir, split), segment)
    if rir_dir is None:
        rirs = np.asarray(simulate_rirs(rir_seed(seed, split), num_rooms, rt60_range))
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


class Augment(NamedTuple):
    """What varies from mixture to mixture besides the sources and the room (all uniform ranges)."""

    snr_db: tuple[float, float] = (-10.0, 20.0)
    gain_db: tuple[float, float] = (-30.0, 30.0)  # overall input level
    speech_spl_db: tuple[float, float] = (45.0, 75.0)  # the speech image's level at the mic (dB SPL)
    room_tone_rc: tuple[float, float] = (25.0, 45.0)  # RC rating of the diffuse room tone (dB)
    self_noise_db: tuple[float, float] = (-10.0, 10.0)  # capsule self-noise relative to the lab preset's
    tilt_db: float = 6.0  # talker/loudspeaker response: ± this much spectral tilt over 100 Hz-8 kHz
    mic_highpass_hz: tuple[float, float] = (50.0, 200.0)  # first-order mic high-pass corner


def _uniform(key, bounds):
    return jax.random.uniform(key, dtype=jnp.float32, minval=bounds[0], maxval=bounds[1])


def _floor(key, n: int, rc, self_noise_db) -> jax.Array:
    """Room tone (RC curve at rating `rc`) plus white self-noise, in Pa ``[n]``, shaped in the rfft domain."""
    freqs = np.fft.rfftfreq(n, 1.0 / SAMPLE_RATE)
    shape = room_tone_psd(0.0, freqs, LAB.room_tone_f_min_hz)  # RC 0 dB: scaled by 10^(rc/10) below
    psd = jnp.asarray(shape, jnp.float32) * 10 ** (rc / 10) + LAB.mic_self_noise_psd * 10 ** (self_noise_db / 10)
    white = jnp.fft.rfft(jax.random.normal(key, (n,), jnp.float32))
    return jnp.fft.irfft(white * jnp.sqrt(psd * SAMPLE_RATE / 2).astype(white.dtype), n).astype(jnp.float32)


def _responses(key, n: int, tilt_db, corner_hz):
    """The talker's tilt and the mic's first-order high-pass as rfft responses ``[n // 2 + 1]``."""
    freqs = jnp.asarray(np.fft.rfftfreq(n, 1.0 / SAMPLE_RATE), jnp.float32)
    octaves = jnp.log2(jnp.maximum(freqs, 100.0) / 1000.0) / math.log2(8000.0 / 100.0)  # ±0.5, 100 Hz-8 kHz
    tilt = 10 ** (_uniform(key, (-tilt_db, tilt_db)) * octaves / 20)
    ratio = freqs / corner_hz
    highpass = ratio / jnp.sqrt(1.0 + ratio**2)
    return tilt, highpass


def _filtered(signal, response):
    spectrum = jnp.fft.rfft(signal)
    return jnp.fft.irfft(spectrum * response.astype(spectrum.dtype), signal.shape[-1]).astype(signal.dtype)


def mixture(banks: Banks, key: jax.Array, segment: int, augment: Augment, reverb_probability: float,
            realistic: bool = True):
    """One training mixture: (speech image ``[N]``, noise image ``[N]``), the noise holding the floors.

    Speech and noise are cropped at random, reverberated (with `reverb_probability`) by one room's RIR pair
    and mixed at a random SNR. With `realistic`: the talker's response is tilted at random, the speech
    image is set to a random SPL, room tone and self-noise join the noise at their absolute levels, and a
    random first-order mic high-pass filters both. Then one random gain sets the input level.
    """
    k = jax.random.split(key, 14)
    speech = _crop(banks.speech, banks.speech_lengths, jax.random.randint(k[0], (), 0, banks.speech.shape[0]),
                   k[1], segment)
    noise = _crop(banks.noise, banks.noise_lengths, jax.random.randint(k[2], (), 0, banks.noise.shape[0]),
                  k[3], segment)
    pair = banks.rirs[jax.random.randint(k[4], (), 0, banks.rirs.shape[0])]  # [2, Lr]
    reverb = jax.random.uniform(k[5], dtype=jnp.float32) < reverb_probability
    x = jnp.where(reverb, R.convolve(speech, pair[:1])[0], speech)
    b = jnp.where(reverb, R.convolve(noise, pair[1:])[0], noise)
    snr = _uniform(k[6], augment.snr_db)
    b = b * jnp.sqrt(safe_divide(jnp.sum(x**2), jnp.sum(b**2) * 10 ** (snr / 10)))
    if realistic:
        tilt, highpass = _responses(k[7], segment, augment.tilt_db, _uniform(k[8], augment.mic_highpass_hz))
        x = _filtered(x, tilt)
        pascal = safe_divide(P_REF * 10 ** (_uniform(k[9], augment.speech_spl_db) / 20), jnp.sqrt(jnp.mean(x**2)))
        x, b = x * pascal, b * pascal
        b = b + _floor(k[10], segment, _uniform(k[12], augment.room_tone_rc),
                       _uniform(k[13], augment.self_noise_db))
        x, b = _filtered(x, highpass), _filtered(b, highpass)
    level = 0.05 * 10 ** (_uniform(k[11], augment.gain_db) / 20)
    scale = safe_divide(level, jnp.sqrt(jnp.mean((x + b) ** 2)))
    return x * scale, b * scale


@functools.partial(jax.jit, static_argnames=("batch_size", "segment", "augment", "reverb_probability", "realistic"))
def make_batch(banks: Banks, key: jax.Array, batch_size: int, segment: int, augment: Augment = Augment(),
               reverb_probability: float = 0.9, realistic: bool = True) -> Batch:
    """A batch of `batch_size` mixtures of `segment` samples as `Batch` ``[B, T, F]``; the features are
    those of `mask_net.predict_masks` (each mixture scaled to the reference level, then log|Y|)."""
    keys = jax.random.split(key, batch_size)
    x, b = jax.vmap(lambda k: mixture(banks, k, segment, augment, reverb_probability, realistic))(keys)  # [B, N]
    spec_x, spec_b = stft(x), stft(b)  # [B, F, T]
    spec_y = spec_x + spec_b
    swap = lambda a: jnp.swapaxes(a, 1, 2)  # noqa: E731 -> [B, T, F]
    features = jax.vmap(lambda y: log_magnitude(normalise_level(y)))(spec_y)
    return Batch(swap(features), swap(ideal_ratio_mask(spec_x, spec_b)), swap(safe_abs(spec_y)),
                 swap(safe_abs(spec_x)))
