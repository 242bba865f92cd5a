"""Per-channel gain and delay of the 16 mics from a played log chirp (what `armear calibrate` runs).

Delay: GCC-PHAT between each channel and the played chirp, whitened only inside the chirp's band
(outside it the cross-spectrum is noise), peak refined by a parabola -> fractional samples.
Gain: the matched-filter amplitude of the chirp at that delay, in dB relative to the median
channel. Both assume one loudspeaker at a fixed place; relative delays then mix the acoustic
path differences with any per-channel latency, so calibrate with the speaker at a known spot
(e.g. equidistant from a sub-array) or compare against the geometry.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["log_chirp", "gcc_phat", "ChannelCalibration", "estimate_gain_delay"]


def log_chirp(seconds: float, f0: float, f1: float, samplerate: int, level: float = 0.2,
              fade_s: float = 0.01) -> np.ndarray:
    """A logarithmic sweep f0 -> f1 Hz ``[round(seconds * fs)]`` float32 at peak `level`, with raised-cosine fades."""
    from scipy.signal import chirp

    if not 0 < f0 < f1 < samplerate / 2:
        raise ValueError(f"need 0 < f0 < f1 < fs/2 = {samplerate / 2}; got f0={f0}, f1={f1}.")
    n = int(round(seconds * samplerate))
    t = np.arange(n) / samplerate
    x = chirp(t, f0, seconds, f1, method="logarithmic", phi=-90)
    ramp = min(int(fade_s * samplerate), n // 2)
    if ramp > 0:
        window = 0.5 - 0.5 * np.cos(np.pi * np.arange(ramp) / ramp)
        x[:ramp] *= window
        x[n - ramp:] *= window[::-1]
    return (level * x).astype(np.float32)


def gcc_phat(x: np.ndarray, reference: np.ndarray, samplerate: int, band: tuple[float, float] | None = None,
             max_lag: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Delay of each channel of `x` ``[C, N]`` behind `reference` ``[M]`` by GCC-PHAT.

    Returns:
      ``(lags [C], peaks [C])``: lags in samples (fractional, >= 0 within `max_lag`, default N - 1), and the
      PHAT peak height (1 = a clean single path; a low value means the estimate is not to be trusted).
    """
    x, reference = np.atleast_2d(np.asarray(x, float)), np.asarray(reference, float)
    if reference.ndim != 1:
        raise ValueError(f"`reference` must be [M]; got shape {reference.shape}.")
    n = 1 << int(np.ceil(np.log2(x.shape[-1] + len(reference))))
    cross = np.fft.rfft(x, n) * np.conj(np.fft.rfft(reference, n))[None]
    weight = 1.0 / np.maximum(np.abs(cross), 1e-12)
    if band is not None:
        freqs = np.fft.rfftfreq(n, 1.0 / samplerate)
        weight = weight * ((freqs >= band[0]) & (freqs <= band[1]))[None]
    cc = np.fft.irfft(cross * weight, n)
    cc /= max(np.count_nonzero(weight[0]), 1) / (n / 2)  # a perfect single path peaks near 1
    limit = x.shape[-1] - 1 if max_lag is None else int(max_lag)
    window = cc[:, :limit + 1]
    k = np.argmax(window, axis=-1)
    peaks = window[np.arange(len(k)), k]
    left = cc[np.arange(len(k)), k - 1]
    right = cc[np.arange(len(k)), (k + 1) % n]
    denom = left - 2 * peaks + right
    shift = np.where(np.abs(denom) > 1e-12, 0.5 * (left - right) / np.where(denom == 0, 1, denom), 0.0)
    return k + np.clip(shift, -0.5, 0.5), peaks


class ChannelCalibration(NamedTuple):
    """Per channel ``[C]``: gain (dB rel. the median channel), delay (samples behind the played chirp),
    delay relative to the median channel, linear matched-filter amplitude, and the GCC-PHAT peak."""

    gain_db: np.ndarray
    delay_samples: np.ndarray
    relative_delay_samples: np.ndarray
    amplitude: np.ndarray
    peak: np.ndarray


def estimate_gain_delay(recorded: np.ndarray, chirp: np.ndarray, samplerate: int,
                        band: tuple[float, float] | None = None, max_lag: int | None = None) -> ChannelCalibration:
    """Gains and delays of `recorded` ``[C, N]`` against the played `chirp` ``[M]`` (same rate, M <= N)."""
    recorded, chirp = np.asarray(recorded, float), np.asarray(chirp, float)
    if recorded.ndim != 2 or recorded.shape[1] < len(chirp):
        raise ValueError(f"`recorded` must be [C, N] with N >= len(chirp) = {len(chirp)}; got {recorded.shape}.")
    lags, peaks = gcc_phat(recorded, chirp, samplerate, band, max_lag)
    amplitude = np.array([_amplitude(channel, chirp, lag) for channel, lag in zip(recorded, lags, strict=True)])
    gain_db = 20 * np.log10(np.maximum(np.abs(amplitude), 1e-12))
    return ChannelCalibration(gain_db - np.median(gain_db), lags, lags - np.median(lags), amplitude, peaks)


def _amplitude(channel: np.ndarray, chirp: np.ndarray, lag: float) -> float:
    """Least-squares amplitude a of ``channel[lag + n] ≈ a chirp[n]``, the fractional shift done exactly
    in the frequency domain (Parseval over the rfft bins)."""
    n = 1 << int(np.ceil(np.log2(len(channel) + len(chirp))))
    x, c = np.fft.rfft(channel, n), np.fft.rfft(chirp, n)
    weights = np.full(len(c), 2.0)
    weights[0] = weights[-1] = 1.0
    shift = np.exp(2j * np.pi * np.arange(len(c)) * lag / n)
    return float(np.sum(weights * np.real(x * np.conj(c) * shift)) / np.sum(weights * np.abs(c) ** 2))
