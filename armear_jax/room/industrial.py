"""The paper's six industrial noise types, made procedurally and deterministically from a seed.

Each generator builds its sound from the physics of its source (rotation and firing rates,
harmonic series with slow speed drift, impacts, valve bursts, coloured broadband noise), so
its spectral and temporal character follows from its name. The same (kind, seed, length,
rate) always gives the same samples; output is ``[N]`` float32 at unit RMS.

=================  ==================================================================================
kind               how it is made
=================  ==================================================================================
vacuum_pump        rotary-vane pump: vane-pass harmonics (4 vanes x 24-26 Hz) pulsing at the shaft rate,
                   gurgling low-passed noise
drill              hammer drill: universal-motor whine (~450 Hz harmonics, trigger speed drift),
                   gearbox mesh band near 2.4 kHz, hammer impacts at 35-45 per second
engine             four-stroke diesel: firing harmonics of 30-45 Hz with half orders, rpm drift,
                   brown-noise combustion rumble, valve-train noise 0.4-2.5 kHz, a faint turbo whine
electric_noise     mains hum: a rectifier buzz (spikes every half cycle, flat harmonics of 100 Hz to 4 kHz), transformer 100 Hz,
                   random arcing crackle
compressed_air     air-jet hiss (noise rising above 1.5 kHz) in valve bursts of 0.3-1.5 s, a faint leak
                   whistle
mine_noise         underground: low rumble, ventilation fan blade-pass tone, conveyor rattle, random
                   rock impacts (decaying resonances)
=================  ==================================================================================
"""

from __future__ import annotations

import numpy as np
from scipy.special import expit

from armear_jax.stft import SAMPLE_RATE

__all__ = ["NOISE_TYPES", "ALL_NOISE_TYPES", "industrial_noise", "evaluation_noise", "spectral_centroid", "spectral_flatness"]

NOISE_TYPES = ("vacuum_pump", "drill", "engine", "electric_noise", "compressed_air", "mine_noise")
# Every kind `industrial_noise` makes (the families' names are also in room.noise_families.FAMILIES).
ALL_NOISE_TYPES = NOISE_TYPES + ("babble", "music", "ventilation", "impulsive", "coloured", "alarm")


def _coloured(rng, n, fs, exponent=0.0, low=0.0, high=None):
    """Gaussian noise ``[n]`` with power ∝ f^-exponent, band-limited to [low, high] Hz, unit RMS."""
    spectrum = rng.standard_normal(n // 2 + 1) + 1j * rng.standard_normal(n // 2 + 1)
    f = np.fft.rfftfreq(n, 1.0 / fs)
    shape = np.where(f > 0, np.maximum(f, 1.0) ** (-exponent / 2), 0.0)
    if low > 0:
        shape = shape * expit((f - low) / (low * 0.1))
    if high is not None:
        shape = shape * expit((high - f) / (high * 0.1))
    x = np.fft.irfft(spectrum * shape, n)
    return x / (np.std(x) + 1e-12)


def _drift(rng, n, fs, depth, rate_hz):
    """Slow random speed variation ``[n]`` around 1 (relative depth, changes at about `rate_hz`)."""
    knots = int(np.ceil(n / fs * rate_hz)) + 2
    values = 1.0 + depth * rng.uniform(-1, 1, knots)
    return np.interp(np.arange(n), np.linspace(0, n, knots), values)


def _harmonics(f0, n, fs, amplitudes, rng, orders=None):
    """Sum of harmonics ``k f0(t)`` (k = `orders`, default 1..) with random phases; `f0` ``[n]`` Hz."""
    orders = np.arange(1, len(amplitudes) + 1) if orders is None else np.asarray(orders)
    phase = 2 * np.pi * np.cumsum(f0) / fs
    out = np.zeros(n)
    for k, a in zip(orders, amplitudes):
        out += a * np.where(k * f0 < fs / 2, np.sin(k * phase + rng.uniform(0, 2 * np.pi)), 0.0)
    return out


def _impacts(rng, n, fs, times, freq_range, decay_range):
    """Decaying resonant bursts at `times` (s): each a damped sinusoid plus a click."""
    out = np.zeros(n)
    for t in times:
        start = int(t * fs)
        length = min(int(0.25 * fs), n - start)
        if length <= 0:
            continue
        tt = np.arange(length) / fs
        f, tau = rng.uniform(*freq_range), rng.uniform(*decay_range)
        burst = np.exp(-tt / tau) * (np.sin(2 * np.pi * f * tt) + 0.5 * rng.standard_normal(length))
        out[start:start + length] += rng.uniform(0.5, 1.0) * burst
    return out


def _vacuum_pump(rng, n, fs):
    shaft = 25.0 * rng.uniform(0.96, 1.04) * _drift(rng, n, fs, 0.01, 0.5)
    vane = _harmonics(4 * shaft, n, fs, [1.0 / k for k in range(1, 21)], rng)
    pulse = 1.0 + 0.6 * np.sin(2 * np.pi * np.cumsum(shaft) / fs)
    gurgle = _coloured(rng, n, fs, 1.0, high=1200.0) * (1.0 + 0.5 * _coloured(rng, n, fs, 2.0, high=8.0))
    return pulse * vane + 0.35 * gurgle


def _drill(rng, n, fs):
    speed = _drift(rng, n, fs, 0.08, 1.5)
    whine = _harmonics(450.0 * rng.uniform(0.9, 1.1) * speed, n, fs, [1.0, 0.6, 0.5, 0.3, 0.25, 0.2, 0.1], rng)
    gear = _coloured(rng, n, fs, 0.0, low=2000.0, high=2900.0)
    rate = rng.uniform(35.0, 45.0)
    hits = np.arange(rng.uniform(0, 1 / rate), n / fs, 1 / rate)
    hits = hits + rng.normal(0, 0.001, len(hits))  # jitter of the hammer mechanism
    hammer = _impacts(rng, n, fs, hits[hits > 0], (1500.0, 4500.0), (0.002, 0.006))
    hiss = _coloured(rng, n, fs, 0.0, low=800.0)
    return 0.6 * whine + 0.8 * gear + 2.5 * hammer + 0.4 * hiss


def _engine(rng, n, fs):
    firing = rng.uniform(30.0, 45.0) * _drift(rng, n, fs, 0.05, 0.3)
    orders = np.arange(1, 41) / 2.0  # half orders: cylinder-to-cylinder differences
    amps = np.array([0.5 if o % 1 else 1.0 for o in orders]) / orders**0.5
    tones = _harmonics(firing, n, fs, amps, rng, orders=orders)
    rumble = _coloured(rng, n, fs, 2.0, low=20.0, high=900.0)
    mechanical = _coloured(rng, n, fs, 1.0, low=400.0, high=2500.0)  # valve train, injectors
    turbo = _harmonics(np.full(n, rng.uniform(2500.0, 3500.0)) * _drift(rng, n, fs, 0.02, 0.3), n, fs, [1.0], rng)
    return tones + 0.6 * rumble + 0.9 * mechanical + 0.08 * turbo


def _electric_noise(rng, n, fs):
    mains = 50.0 * (1.0 + 0.001 * _drift(rng, n, fs, 1.0, 0.2) - 0.001)
    phase = 2 * np.pi * np.cumsum(mains) / fs + rng.uniform(0, 2 * np.pi)
    buzz = np.exp(-((np.sin(phase) ** 2) / 0.002))  # a spike every half cycle: a rectifier's 100 Hz buzz
    buzz = np.fft.irfft(np.fft.rfft(buzz - buzz.mean()) * (np.fft.rfftfreq(n, 1 / fs) < 4000.0), n)
    buzz /= np.std(buzz)
    hum = np.sin(2 * phase + rng.uniform(0, 2 * np.pi))
    arcs = np.zeros(n)
    clicks = rng.integers(0, n, int(n / fs * rng.uniform(8, 20)))
    arcs[clicks] = rng.standard_normal(len(clicks)) * 4.0
    crackle = np.convolve(arcs, np.exp(-np.arange(int(0.003 * fs)) / (0.0006 * fs)), mode="same")
    return 1.0 * buzz + 0.5 * hum + 0.6 * crackle


def _compressed_air(rng, n, fs):
    hiss = _coloured(rng, n, fs, -1.0, low=1500.0)  # rising with frequency above 1.5 kHz
    envelope = np.zeros(n)
    t = rng.uniform(0.0, 0.2)
    while t < n / fs:
        duration, gap = rng.uniform(0.3, 1.5), rng.uniform(0.05, 0.4)
        a, b = int(t * fs), min(int((t + duration) * fs), n)
        ramp = np.minimum(1.0, np.minimum(np.arange(b - a), np.arange(b - a)[::-1]) / (0.02 * fs))
        envelope[a:b] = rng.uniform(0.7, 1.0) * ramp
        t += duration + gap
    whistle = _harmonics(np.full(n, rng.uniform(3000.0, 5000.0)), n, fs, [0.1], rng)
    return (envelope + 0.03) * hiss + whistle


def _mine_noise(rng, n, fs):
    rumble = _coloured(rng, n, fs, 2.0, low=15.0, high=400.0)
    fan = _harmonics(8 * rng.uniform(22.0, 28.0) * _drift(rng, n, fs, 0.005, 0.2), n, fs, [1.0, 0.5, 0.25], rng)
    belt = _coloured(rng, n, fs, 0.5, low=300.0, high=3000.0) * (1.0 + 0.8 * np.sin(2 * np.pi * 6.0 *
                                                                                    np.arange(n) / fs) ** 8)
    rocks = _impacts(rng, n, fs, np.sort(rng.uniform(0, n / fs, int(n / fs * rng.uniform(1.5, 3.0)))),
                     (200.0, 2000.0), (0.02, 0.08))
    return 1.2 * rumble + 0.35 * fan + 0.3 * belt + 4.0 * rocks


_GENERATORS = dict(zip(NOISE_TYPES, (_vacuum_pump, _drill, _engine, _electric_noise, _compressed_air, _mine_noise)))


def industrial_noise(kind: str, num_samples: int, seed: int = 0, sample_rate: float = SAMPLE_RATE) -> np.ndarray:
    """`num_samples` of noise `kind` (one of `ALL_NOISE_TYPES`: the paper's six `NOISE_TYPES`, then the
    families of `room.noise_families`) from `seed`: ``[N]`` float32, unit RMS."""
    from armear_jax.room.noise_families import GENERATORS

    if kind not in ALL_NOISE_TYPES:
        raise ValueError(f"`kind` must be one of {ALL_NOISE_TYPES}; got {kind!r}.")
    if num_samples < 1:
        raise ValueError(f"`num_samples` must be positive; got {num_samples}.")
    if seed < 0:
        raise ValueError(f"`seed` must be >= 0; got {seed}.")
    rng = np.random.default_rng([int(seed), ALL_NOISE_TYPES.index(kind)])
    if kind in _GENERATORS:
        x = _GENERATORS[kind](rng, int(num_samples), float(sample_rate))
    else:
        x = GENERATORS[kind](rng, int(num_samples), float(sample_rate), int(seed))
    return (x / (np.sqrt(np.mean(x**2)) + 1e-12)).astype(np.float32)


def evaluation_noise(kind: str, num_samples: int, index: int = 0, sample_rate: float = SAMPLE_RATE) -> np.ndarray:
    """Realisation `index` of the *test* split (`armear_jax.splits.noise_seed`): what every scene, study and
    demo renders, so no evaluation hears a training realisation. ``[N]`` float32, unit RMS."""
    from armear_jax.splits import noise_seed

    return industrial_noise(kind, num_samples, noise_seed("test", index), sample_rate)


def _mean_power_spectrum(x: np.ndarray, sample_rate: float, n_fft: int = 1024):
    frames = np.lib.stride_tricks.sliding_window_view(x, n_fft)[:: n_fft // 2] * np.hanning(n_fft)
    return np.fft.rfftfreq(n_fft, 1.0 / sample_rate), np.mean(np.abs(np.fft.rfft(frames, axis=-1)) ** 2, axis=0)


def spectral_centroid(x: np.ndarray, sample_rate: float = SAMPLE_RATE) -> float:
    """Power-weighted mean frequency (Hz) of the long-term spectrum of `x` ``[N]``."""
    f, p = _mean_power_spectrum(x, sample_rate)
    return float(np.sum(f * p) / np.sum(p))


def spectral_flatness(x: np.ndarray, sample_rate: float = SAMPLE_RATE) -> float:
    """Geometric over arithmetic mean of the long-term power spectrum of `x` ``[N]`` (0 tonal, 1 white)."""
    _, p = _mean_power_spectrum(x, sample_rate)
    p = p[1:] + 1e-20
    return float(np.exp(np.mean(np.log(p))) / np.mean(p))
