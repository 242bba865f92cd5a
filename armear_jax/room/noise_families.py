"""Noise families beyond the paper's six, for training robustness and out-of-domain tests.

Made procedurally from a seed like `industrial` (same call, `industrial_noise(kind, n, seed)`):

=============  ====================================================================================
kind           how it is made
=============  ====================================================================================
babble         3-8 overlapping talkers from the embedded speech set, each at its own level; the
               talkers come from the split that owns the seed (`armear_jax.splits.NOISE_SEEDS`), so
               training babble never holds a test voice
music          a tempo (70-160 bpm), a key and a scale; a melody and chords of harmonic notes with
               random timbres and envelopes over a bass line, a kick and a snare
ventilation    air-handling unit: broadband flow noise low-passed at 0.6-2.5 kHz, fan blade-pass
               harmonics (5-9 blades x 10-25 rev/s), slow turbulence modulation, duct rumble
impulsive      workshop: hammer blows, clanks and drops (decaying resonances) at 1-6 per second,
               irregular or regular, over a faint broadband bed
coloured       Gaussian noise of power ∝ f^-β with β uniform in [0, 2.5], band-limited at random
alarm          (out-of-domain only, never trained on) a warning beeper (0.7-3 kHz tone with
               harmonics, on/off 0.1-0.8 s) or a siren sweeping 0.6-1.6 kHz, over a faint hum
=============  ====================================================================================
"""

from __future__ import annotations

import functools

import numpy as np

from armear_jax.room.industrial import _coloured, _harmonics, _impacts

__all__ = ["FAMILIES", "GENERATORS"]

FAMILIES = ("babble", "music", "ventilation", "impulsive", "coloured", "alarm")


@functools.lru_cache(maxsize=3)
def _speech_pool(split: str) -> tuple[np.ndarray, ...]:
    from armear_jax.datasets import embedded_speech

    return tuple(u.load() for u in embedded_speech(split))


def _babble_split(seed: int) -> str:
    from armear_jax.splits import split_of_noise_seed

    try:
        return split_of_noise_seed(seed)
    except ValueError:
        return "train"


def _babble(rng, n, fs, seed: int):
    pool = _speech_pool(_babble_split(seed))
    out = np.zeros(n)
    for _ in range(int(rng.integers(3, 9))):
        track = np.zeros(n)
        position = int(rng.uniform(-1.0, 0.5) * fs)
        while position < n:
            utterance = pool[int(rng.integers(len(pool)))].astype(float)
            start, stop = max(position, 0), min(position + len(utterance), n)
            if stop > start:
                track[start:stop] += utterance[start - position: stop - position]
            position += len(utterance) + int(rng.uniform(0.05, 0.6) * fs)
        out += 10 ** (rng.uniform(-6, 6) / 20) * track
    return out


def _note(rng, f0, length, fs):
    t = np.arange(length) / fs
    slope = rng.uniform(0.8, 2.5)
    tone = sum(k ** -slope * np.sin(2 * np.pi * k * f0 * t + rng.uniform(0, 2 * np.pi))
               for k in range(1, 12) if k * f0 < fs / 2)
    attack = max(int(rng.uniform(0.003, 0.05) * fs), 1)
    envelope = np.minimum(np.arange(length) / attack, 1.0) * np.exp(-t / rng.uniform(0.15, 1.2))
    return tone * envelope


def _music(rng, n, fs, seed: int):
    beat = 60.0 / rng.uniform(70, 160)
    root = 110.0 * 2 ** (rng.integers(0, 12) / 12)
    scale = np.array([0, 2, 4, 5, 7, 9, 11] if rng.uniform() < 0.5 else [0, 2, 3, 5, 7, 8, 10])
    out = np.zeros(n)
    for i, t in enumerate(np.arange(0.0, n / fs, beat / 2)):
        start = int(t * fs)
        length = min(int(beat * fs * rng.choice([0.5, 1, 2])), n - start)
        if length <= 0:
            continue
        degree = scale[rng.integers(len(scale))] + 12 * rng.integers(1, 3)
        out[start:start + length] += 0.6 * _note(rng, root * 2 ** (degree / 12), length, fs)
        if i % 4 == 0:  # a chord and the bass on each bar's beat
            for step in (0, 2, 4):
                degree = scale[(step + rng.integers(len(scale))) % len(scale)] + 12
                out[start:start + length] += 0.3 * _note(rng, root * 2 ** (degree / 12), length, fs)
            out[start:start + length] += 0.8 * _note(rng, root / 2, length, fs)
        if i % 2 == 0:  # kick: a falling sine; snare on the off-beats: a noise burst
            k = np.arange(min(int(0.15 * fs), n - start)) / fs
            out[start:start + len(k)] += np.sin(2 * np.pi * (50 + 80 * np.exp(-k / 0.03)) * k) * np.exp(-k / 0.06)
        else:
            k = np.arange(min(int(0.12 * fs), n - start)) / fs
            out[start:start + len(k)] += 0.4 * rng.standard_normal(len(k)) * np.exp(-k / 0.04)
    return out


def _ventilation(rng, n, fs, seed: int):
    flow = _coloured(rng, n, fs, rng.uniform(0.5, 1.5), low=40.0, high=rng.uniform(600, 2500))
    turbulence = 1.0 + 0.3 * _coloured(rng, n, fs, 2.0, high=2.0)
    blade = rng.integers(5, 10) * rng.uniform(10, 25)
    tones = _harmonics(np.full(n, blade), n, fs, [1.0, 0.5, 0.3, 0.15], rng)
    rumble = _coloured(rng, n, fs, 2.0, high=120.0)
    return flow * turbulence + rng.uniform(0.1, 0.5) * tones + 0.6 * rumble


def _impulsive(rng, n, fs, seed: int):
    rate = rng.uniform(1.0, 6.0)
    if rng.uniform() < 0.5:
        times = np.arange(rng.uniform(0, 1 / rate), n / fs, 1 / rate)
        times = times + rng.normal(0, 0.01, len(times))  # a person hammering: regular, not exact
    else:
        times = np.sort(rng.uniform(0, n / fs, int(n / fs * rate)))
    hits = _impacts(rng, n, fs, times[(times > 0) & (times < n / fs)], (150.0, 5000.0), (0.01, 0.12))
    return hits + 0.05 * _coloured(rng, n, fs, 1.0, low=50.0)


def _coloured_noise(rng, n, fs, seed: int):
    low = rng.uniform(20, 300)
    return _coloured(rng, n, fs, rng.uniform(0.0, 2.5), low=low, high=rng.uniform(3000, fs / 2))


def _alarm(rng, n, fs, seed: int):
    t = np.arange(n) / fs
    if rng.uniform() < 0.5:
        f0 = rng.uniform(700, 3000)
        period, duty = rng.uniform(0.2, 1.6), rng.uniform(0.3, 0.7)
        gate = ((t % period) < duty * period).astype(float)
        tone = _harmonics(np.full(n, f0), n, fs, [1.0, 0.3, 0.2], rng)
    else:
        rate = rng.uniform(0.3, 2.0)
        sweep = 600 + 1000 * np.abs(2 * ((t * rate) % 1.0) - 1.0)
        gate, tone = np.ones(n), _harmonics(sweep, n, fs, [1.0, 0.4, 0.2], rng)
    hum = _harmonics(np.full(n, 50.0 * rng.choice([1, 1.2])), n, fs, [0.5, 1.0, 0.3], rng)
    return gate * tone + 0.05 * hum


GENERATORS = dict(zip(FAMILIES, (_babble, _music, _ventilation, _impulsive, _coloured_noise, _alarm)))
