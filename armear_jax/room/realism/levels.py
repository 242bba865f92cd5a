"""A-weighting (IEC 61672) and dB(A) levels: NumPy float64 helpers for concrete arrays at the edges."""

from __future__ import annotations

import math

import numpy as np

from armear_jax import _checks
from armear_jax.room.realism.config import _finite
from armear_jax.stft import SAMPLE_RATE

__all__ = ["P_REF", "a_weighting_db", "a_weighted_level_db", "calibrate_speech", "dba_to_white_psd"]

P_REF = 20e-6  # Pa, the reference pressure of dB SPL

def _a_weighting_power(freqs, xp=np):
    """|A(f)|² (linear power gain, 1 at 1 kHz) at `freqs` Hz; 0 at DC. `xp` is numpy or jax.numpy."""
    f2 = freqs * freqs
    amplitude = (12194.0**2 * f2 * f2) / (
        (f2 + 20.6**2) * xp.sqrt((f2 + 107.7**2) * (f2 + 737.9**2)) * (f2 + 12194.0**2))
    return (amplitude * 10.0 ** (2.00 / 20.0)) ** 2


def a_weighting_db(freqs) -> np.ndarray:
    """IEC 61672 A-weighting in dB at `freqs` ``[...]`` Hz (the analytic form, +2.00 dB so that 1 kHz
    is 0); -inf at 0 Hz."""
    freqs = np.abs(np.asarray(freqs, np.float64))
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(_a_weighting_power(freqs))


def a_weighted_level_db(signal, sample_rate: float = SAMPLE_RATE) -> np.ndarray:
    """A-weighted level in dB re 20 µPa of pressure `signal` ``[..., N]`` (Pa), weighted in the FFT
    domain; ``[...]``. -inf for silence."""
    x = np.asarray(signal, np.float64)
    if x.ndim < 1 or x.shape[-1] < 1:
        raise ValueError(f"`signal` must be [..., N] with N >= 1 samples; got shape {x.shape}.")
    _checks.check_finite(x, "signal")
    n = x.shape[-1]
    spectrum = np.fft.rfft(x, axis=-1)
    fold = np.full(spectrum.shape[-1], 2.0)  # one-sided: every bin but DC and Nyquist stands for two
    fold[0] = 1.0
    if n % 2 == 0:
        fold[-1] = 1.0
    weight = fold * _a_weighting_power(np.fft.rfftfreq(n, 1.0 / sample_rate))
    mean_square = np.sum(weight * np.abs(spectrum) ** 2, axis=-1) / n**2
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(mean_square / P_REF**2)


def calibrate_speech(dry, level_dba_1m: float, sample_rate: float = SAMPLE_RATE):
    """`dry` ``[N]`` scaled to `level_dba_1m` dB(A). The free field is ``1/r`` (no 4π), so the dry signal
    is the pressure at 1 m. Keeps `dry`'s array type and dtype."""
    _finite(level_dba_1m, "level_dba_1m")
    _checks.check_rank(dry, 1, "dry", "[N]")
    level = float(a_weighted_level_db(dry, sample_rate))
    if not math.isfinite(level):
        raise ValueError("`dry` has no A-weighted energy (silent or DC only); it cannot be calibrated.")
    return dry * float(10.0 ** ((level_dba_1m - level) / 20.0))


def dba_to_white_psd(level_dba: float, f_low: float = 20.0, f_high: float = 8000.0) -> float:
    """The one-sided white PSD (Pa²/Hz) whose A-weighted level over [`f_low`, `f_high`] Hz is
    `level_dba` (31.5 dB(A) -> 6.77e-11, docs/realism.md §1)."""
    _finite(level_dba, "level_dba")
    if not 0 <= f_low < f_high:
        raise ValueError(f"need 0 <= f_low < f_high; got f_low={f_low}, f_high={f_high}.")
    freqs = np.linspace(f_low, f_high, 200_001)
    bandwidth = np.trapezoid(_a_weighting_power(freqs), freqs)  # the A-weighted noise bandwidth, Hz
    return float(P_REF**2 * 10.0 ** (level_dba / 10.0) / bandwidth)
