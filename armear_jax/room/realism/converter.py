"""The converter (`quantise`) and the whole chain for one device (`capture`)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from armear_jax import _checks
from armear_jax.room.realism.config import Realism
from armear_jax.room.realism.floors import room_tone, self_noise
from armear_jax.room.realism.levels import P_REF, dba_to_white_psd
from armear_jax.room.realism.units import MicUnit, apply_response
from armear_jax.stft import SAMPLE_RATE

__all__ = ["full_scale_peak", "quantise", "capture"]


def full_scale_peak(realism: Realism) -> float:
    """The converter's full-scale peak (Pa): ``20 µPa · 10^(fs/20) · √2`` (a full-scale sine's RMS is the SPL)."""
    return P_REF * 10.0 ** (realism.adc_full_scale_db_spl / 20.0) * math.sqrt(2.0)


def quantise(realism: Realism, mixture: jax.Array, key: jax.Array | None = None) -> jax.Array:
    """The recorded `mixture` ``[C, N]`` (Pa), ``[C, N]``: clipped at the capsule's AOP peak
    (``mic_aop_db_spl`` > 0); then, with a converter, white noise ``adc_dynamic_range_db`` under the
    full-scale sine's RMS (needs `key`), clipped to the codes of full scale ``±p_fs`` and rounded to steps
    of ``p_fs / 2^(bits-1)`` (``adc_bits`` > 0). The caller takes ``recorded - mixture`` as a noise term."""
    _checks.check_rank(mixture, 2, "mixture", "[C, N]")
    _checks.check_floating(mixture, "mixture")
    x = mixture
    if realism.mic_aop_db_spl > 0:
        aop = P_REF * 10.0 ** (realism.mic_aop_db_spl / 20.0) * math.sqrt(2.0)
        x = jnp.clip(x, -aop, aop)
    if not realism.converter:
        return x
    peak = full_scale_peak(realism)
    if realism.adc_dynamic_range_db > 0:
        if key is None:
            raise ValueError("`quantise` needs a `key` for the converter noise (adc_dynamic_range_db > 0).")
        sigma = peak / math.sqrt(2.0) * 10.0 ** (-realism.adc_dynamic_range_db / 20.0)
        x = x + sigma * jax.random.normal(key, x.shape, x.dtype)
    if realism.adc_bits == 0:
        return jnp.clip(x, -peak, peak)
    step = peak / 2.0 ** (realism.adc_bits - 1)
    codes = jnp.clip(jnp.round(x / step), -(2.0 ** (realism.adc_bits - 1)), 2.0 ** (realism.adc_bits - 1) - 1)
    return codes * step


def capture(realism: Realism, unit: MicUnit, key: jax.Array, speech: jax.Array, noise: jax.Array,
            mics_true: jax.Array, sample_rate: float = SAMPLE_RATE, shotgun: bool = False
            ) -> tuple[jax.Array, jax.Array]:
    """What one device records, as ``(speech_rec [C, N], noise_rec [C, N])``; their sum is the recording.

    From the pressure images `speech` and `noise` ``[C, N]`` (Pa) at `mics_true` ``[C, 3]``: the room tone
    joins the noise; the mic response (`unit`) filters speech and noise separately (not for the `shotgun`,
    its own mic with an ideal response); white self-noise (``mic_self_noise_psd``, or for the shotgun the
    PSD of ``shotgun_self_noise_dba`` over 20 Hz-8 kHz) joins the noise; the converter's error on
    speech + noise joins the noise. With `IDEAL` and an identity unit it returns its inputs unchanged.
    """
    _checks.check_rank(speech, 2, "speech", "[C, N]")
    _checks.check_floating(speech, "speech")
    _checks.check_same_shape(speech, noise, "speech", "noise")
    c, n = speech.shape
    _checks.check_axis(jnp.asarray(mics_true), 0, c, "mics_true", "[C, 3]", "one position per channel of speech")
    if not shotgun:
        _checks.check_axis(speech, 0, unit.num_mics, "speech", "[C, N]", "one channel per mic of the unit")
    k_tone, k_self, k_adc = jax.random.split(key, 3)
    if realism.room_tone_rc is not None:
        noise = noise + room_tone(k_tone, realism, jnp.asarray(mics_true, speech.dtype), n, sample_rate)
    if not shotgun and not unit.identity:
        speech = apply_response(unit, speech, sample_rate)
        noise = apply_response(unit, noise, sample_rate)
    if shotgun:
        psd = 0.0 if realism.shotgun_self_noise_dba is None else dba_to_white_psd(realism.shotgun_self_noise_dba)
    else:
        psd = realism.mic_self_noise_psd
    if psd > 0:
        noise = noise + self_noise(k_self, psd, c, n, sample_rate, speech.dtype)
    if realism.converter or realism.mic_aop_db_spl > 0:
        mixture = speech + noise
        noise = noise + (quantise(realism, mixture, k_adc) - mixture)
    return speech, noise
