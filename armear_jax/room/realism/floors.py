"""The additive floors: capsule self-noise, the diffuse room tone (an RC curve) and the arm's ego-noise."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import _checks
from armear_jax.room.fields import diffuse_noise
from armear_jax.room.realism.config import Realism, _finite, _integer, _non_negative
from armear_jax.room.realism.levels import P_REF, _a_weighting_power
from armear_jax.room.realism.units import _filter
from armear_jax.stft import SAMPLE_RATE
from armear_jax.steering import SPEED_OF_SOUND

__all__ = ["GEN3_JOINT_SPEED_LIMITS", "self_noise", "room_tone_psd", "room_tone", "ego_noise_tone_frequencies",
           "ego_noise_signals"]

# rad/s, joints 1-7: Gen3 URDF velocity limits (GEN3-7DOF-VISION_ARM_URDF_V12.urdf, <limit velocity=...>)
GEN3_JOINT_SPEED_LIMITS = (1.3963, 1.3963, 1.3963, 1.3963, 1.2218, 1.2218, 1.2218)

_OCTAVE_WIDTH_1K = 1000.0 * (2.0**0.5 - 2.0**-0.5)  # Hz, the 1 kHz octave band (707.1 Hz)
_RC_SLOPE = -8.0 / (10.0 * math.log10(2.0))  # PSD exponent of an RC curve: -5 dB/octave of band level, -8 per Hz
_EGO_BAND_LOW = 100.0  # Hz, the ego-noise broadband runs from here to Nyquist
_EGO_TONE_RANGE = (200.0, 4000.0)  # Hz, where each source's holding tone is drawn (log-uniform)
_EGO_TONE_ABOVE_BAND_DB = 6.0  # the tone's power over the broadband power in its 1/3-octave band
_EGO_HARMONICS = 10  # harmonics of the moving fundamental
_EGO_MOVE_F0 = (100.0, 400.0)  # f0 = 100 + 400 |q̇| / q̇_max Hz


def _default_dtype(dtype):
    return jnp.result_type(float) if dtype is None else jnp.dtype(dtype)


def self_noise(key: jax.Array, psd: float, num_mics: int, num_samples: int, sample_rate: float = SAMPLE_RATE,
               dtype=None) -> jax.Array:
    """Spatially white Gaussian noise ``[C, N]`` (Pa) of one-sided PSD `psd` (Pa²/Hz): per-sample
    variance ``psd · fs / 2``."""
    _non_negative(psd, "psd")
    _integer(num_mics, "num_mics", 1)
    _integer(num_samples, "num_samples", 1)
    sigma = math.sqrt(psd * sample_rate / 2.0)
    return sigma * jax.random.normal(key, (num_mics, num_samples), _default_dtype(dtype))


def room_tone_psd(rc: float, freqs, f_min: float = 63.0) -> np.ndarray:
    """The RC-curve PSD ``[F]`` (one-sided Pa²/Hz) at `freqs` ``[F]`` Hz: octave-band level
    ``RC + 5 log2(1000/f)``, i.e. ``S_1k (f/1 kHz)^(-8/(10 log10 2))`` with ``S_1k`` putting RC dB in the
    707 Hz-wide 1 kHz octave (1.8e-9 for RC 35); flat below `f_min`, 0 at DC."""
    _finite(rc, "rc")
    freqs = np.abs(np.asarray(freqs, np.float64))
    s_1k = P_REF**2 * 10.0 ** (rc / 10.0) / _OCTAVE_WIDTH_1K
    return np.where(freqs > 0, s_1k * (np.maximum(freqs, f_min) / 1000.0) ** _RC_SLOPE, 0.0)


def room_tone(key: jax.Array, realism: Realism, mics: jax.Array, num_samples: int,
              sample_rate: float = SAMPLE_RATE, speed_of_sound: float = SPEED_OF_SOUND) -> jax.Array:
    """Diffuse room tone ``[C, N]`` (Pa) at `mics` ``[C, 3]``: sinc-coherent (`fields.diffuse_noise`),
    each channel shaped to `room_tone_psd` of ``realism.room_tone_rc`` in the rfft domain (circular, so
    the noise stays stationary)."""
    if realism.room_tone_rc is None:
        raise ValueError("`realism.room_tone_rc` is None (room tone off); set an RC rating in dB.")
    mics = jnp.asarray(mics)
    _checks.check_rank(mics, 2, "mics", "[C, 3]")
    _checks.check_floating(mics, "mics")
    _integer(num_samples, "num_samples", 1)
    white = diffuse_noise(key, mics, num_samples, sample_rate, speed_of_sound)  # unit variance: PSD 2/fs
    freqs = np.fft.rfftfreq(num_samples, 1.0 / sample_rate)
    amplitude = np.sqrt(room_tone_psd(realism.room_tone_rc, freqs, realism.room_tone_f_min_hz) * sample_rate / 2)
    return _filter(white, amplitude, num_samples)


def _key(key_or_seed) -> jax.Array:
    if isinstance(key_or_seed, (int, np.integer)) and not isinstance(key_or_seed, bool):
        return jax.random.PRNGKey(int(key_or_seed))
    return key_or_seed


def ego_noise_tone_frequencies(key_or_seed, num_sources: int = 8) -> jax.Array:
    """Each ego-noise source's holding tone ``[S]`` Hz, log-uniform in 200 Hz-4 kHz (the draw
    `ego_noise_signals` makes from the same key)."""
    _integer(num_sources, "num_sources", 1)
    return _tone_frequencies(jax.random.split(_key(key_or_seed), 5)[0], num_sources)


def _tone_frequencies(key: jax.Array, num_sources: int) -> jax.Array:
    low, high = _EGO_TONE_RANGE
    u = jax.random.uniform(key, (num_sources,), jnp.result_type(float))
    return low * (high / low) ** u


def _band_noise(key: jax.Array, psd: jax.Array, num_samples: int, sample_rate: float, dtype) -> jax.Array:
    """Gaussian noise ``[S, N]`` of one-sided PSD `psd` ``[S]`` between 100 Hz and Nyquist, 0 elsewhere."""
    white = jax.random.normal(key, (psd.shape[0], num_samples), dtype)
    freqs = np.fft.rfftfreq(num_samples, 1.0 / sample_rate)
    spectrum = jnp.fft.rfft(white, axis=-1)
    spectrum = spectrum * jnp.broadcast_to(jnp.asarray(freqs >= _EGO_BAND_LOW, spectrum.dtype), spectrum.shape)
    return jnp.sqrt(psd * sample_rate / 2.0)[:, None] * jnp.fft.irfft(spectrum, n=num_samples, axis=-1)


def ego_noise_signals(key_or_seed, realism: Realism, num_samples: int, sample_rate: float = SAMPLE_RATE,
                      num_sources: int = 8, joint_speed=None, dtype=None) -> jax.Array:
    """Dry ego-noise ``[S, N]``: the pressure at 1 m of the 7 joint actuators (sources 0-6) and the base
    electronics (source 7), to be rendered like any source, at the levels of `realism` (whether to
    render them is the caller's choice, ``realism.ego_noise``).

    **Every part is an assumption; no measurement of the Gen3 exists** (docs/realism.md §4).
    Holding: each source has 1/S of ``ego_noise_hold_dba_1m`` (A-weighted, independent sources), a flat
    PSD from 100 Hz to Nyquist plus one tone (`ego_noise_tone_frequencies`, random phase) 6 dB above the
    broadband power of its 1/3-octave band. Moving (`joint_speed` ``[7]`` rad/s; None or zeros =
    holding): with ``r_i = min(|q̇_i| / q̇_max_i, 1)`` (`GEN3_JOINT_SPEED_LIMITS`), joint i adds
    ``r_i / 7`` of ``ego_noise_move_dba_1m``'s power, half flat broadband and half harmonics
    ``k f0_i`` (k = 1..10, power ∝ 1/k, below Nyquist) with ``f0_i = 100 + 400 r_i`` Hz.
    """
    _integer(num_samples, "num_samples", 1)
    _integer(num_sources, "num_sources", 1)
    dtype = _default_dtype(dtype)
    joints = len(GEN3_JOINT_SPEED_LIMITS)
    if joint_speed is None:
        joint_speed = np.zeros(joints)
    if jnp.shape(joint_speed) != (joints,):
        raise ValueError(f"`joint_speed` must be [{joints}] rad/s (one per Gen3 joint) or None; "
                         f"got shape {jnp.shape(joint_speed)}.")
    if num_sources < joints:
        raise ValueError(f"`num_sources` must be >= {joints} (one per joint, then the base); got {num_sources}.")
    k_freq, k_phase, k_broad, k_move, k_harm = jax.random.split(_key(key_or_seed), 5)
    t = jnp.arange(num_samples, dtype=dtype) / sample_rate
    nyquist = sample_rate / 2.0
    freqs = np.linspace(_EGO_BAND_LOW, nyquist, 100_001)
    band_a = float(np.trapezoid(_a_weighting_power(freqs), freqs))  # A-weighted bandwidth of the broadband, Hz

    # Holding: S_flat (B_A + 10^0.6 B_third(f_t) |A(f_t)|²) = P_source.
    share = P_REF**2 * 10.0 ** (realism.ego_noise_hold_dba_1m / 10.0) / num_sources
    tone_f = _tone_frequencies(k_freq, num_sources).astype(dtype)
    third = tone_f * (2.0 ** (1 / 6) - 2.0 ** (-1 / 6))
    above = 10.0 ** (_EGO_TONE_ABOVE_BAND_DB / 10.0)
    flat = share / (band_a + above * third * _a_weighting_power(tone_f, jnp))  # [S] Pa²/Hz
    tone_power = above * flat * third
    phase = jax.random.uniform(k_phase, (num_sources, 1), dtype, 0.0, 2.0 * jnp.pi)
    holding = _band_noise(k_broad, flat, num_samples, sample_rate, dtype)
    tone = jnp.cos(2.0 * jnp.pi * tone_f[:, None] * t[None, :] + phase)  # [S, N]
    holding = holding + jnp.sqrt(2.0 * tone_power)[:, None] * tone

    # Moving: joint i's power r_i P_move / 7, half broadband, half harmonics of f0_i.
    ratio = jnp.minimum(jnp.abs(jnp.asarray(joint_speed, dtype)) / jnp.asarray(GEN3_JOINT_SPEED_LIMITS, dtype), 1.0)
    move = P_REF**2 * 10.0 ** (realism.ego_noise_move_dba_1m / 10.0) / joints * ratio  # [7]
    moving = _band_noise(k_move, 0.5 * move / band_a, num_samples, sample_rate, dtype)
    f0 = _EGO_MOVE_F0[0] + _EGO_MOVE_F0[1] * ratio
    order = jnp.arange(1, _EGO_HARMONICS + 1, dtype=dtype)
    harmonic_f = f0[:, None] * order[None, :]  # [7, K]
    below = (harmonic_f < nyquist).astype(dtype)
    weight = below / order[None, :]  # power ∝ 1/k
    scale = 0.5 * move / jnp.sum(weight * _a_weighting_power(harmonic_f, jnp), axis=-1)  # [7]
    harm_phase = jax.random.uniform(k_harm, harmonic_f.shape, dtype, 0.0, 2.0 * jnp.pi)
    waves = jnp.cos(2.0 * jnp.pi * harmonic_f[..., None] * t[None, None, :] + harm_phase[..., None])  # [7, K, N]
    moving = moving + jnp.einsum("jk,jkn->jn", jnp.sqrt(2.0 * scale[:, None] * weight), waves)
    return holding.at[:joints].add(moving)
