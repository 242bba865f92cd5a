"""Array-unit errors and loudspeakers: per-mic gain, phase, high-pass and position (`MicUnit`), and
the loudspeakers' low-frequency limits, applied by FFT filtering."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import scipy.fft

from armear_jax import _checks
from armear_jax.room.realism.config import Realism, _integer, _non_negative
from armear_jax.stft import SAMPLE_RATE

__all__ = ["MicUnit", "draw_unit", "mic_response", "apply_response", "speaker_response", "apply_speaker"]


@dataclasses.dataclass(frozen=True, eq=False)
class MicUnit:
    """One simulated array unit: per-mic linear `gain` ``[C]``, constant `phase_rad` ``[C]``, high-pass
    corner `highpass_hz` ``[C]`` (0 = none) and `position_error_m` ``[C, 3]``. The arrays are read-only
    float64; equality and hashing are by identity, so a unit can be a static jit argument."""

    gain: np.ndarray
    phase_rad: np.ndarray
    highpass_hz: np.ndarray
    position_error_m: np.ndarray

    def __post_init__(self):
        arrays = {}
        for name in ("gain", "phase_rad", "highpass_hz", "position_error_m"):
            value = np.array(getattr(self, name), np.float64)
            if not np.all(np.isfinite(value)):
                raise ValueError(f"`{name}` contains NaN or Inf values; expected finite numbers.")
            value.setflags(write=False)
            arrays[name] = value
        c = arrays["gain"].shape[0] if arrays["gain"].ndim == 1 else -1
        for name, layout in (("gain", (c,)), ("phase_rad", (c,)), ("highpass_hz", (c,)),
                             ("position_error_m", (c, 3))):
            if c < 1 or arrays[name].shape != layout:
                raise ValueError(f"MicUnit needs gain, phase_rad, highpass_hz [C] and position_error_m [C, 3]; "
                                 f"got {name} of shape {arrays[name].shape} (C = {c}).")
        if np.any(arrays["gain"] <= 0) or np.any(arrays["highpass_hz"] < 0):
            raise ValueError("MicUnit needs gain > 0 and highpass_hz >= 0.")
        for name, value in arrays.items():
            object.__setattr__(self, name, value)

    @property
    def num_mics(self) -> int:
        return self.gain.shape[0]

    @property
    def identity(self) -> bool:
        """True when the response is exactly 1 (gains 1, no phase, no high-pass)."""
        return bool(np.all(self.gain == 1.0) and np.all(self.phase_rad == 0.0) and np.all(self.highpass_hz == 0.0))


def draw_unit(realism: Realism, num_mics: int, salt: int = 0) -> MicUnit:
    """The array unit ``(realism.unit_seed, num_mics, salt)`` (the same through a whole study): gains
    ``10^(N(0, σ²)/20)``, phases ``N(0, σ²)``, corners ``fc (1 + N(0, σ²))`` clipped at 0, positions
    ``N(0, σ²)`` per axis. All draws are made whatever the σ, so one effect's σ leaves the others alone."""
    _integer(num_mics, "num_mics", 1)
    _integer(salt, "salt", 0)
    rng = np.random.default_rng([realism.unit_seed, num_mics, salt])
    z_gain, z_phase, z_corner = rng.standard_normal((3, num_mics))
    z_position = rng.standard_normal((num_mics, 3))
    return MicUnit(
        gain=10.0 ** (realism.mic_gain_sigma_db * z_gain / 20.0),
        phase_rad=np.deg2rad(realism.mic_phase_sigma_deg) * z_phase,
        highpass_hz=np.maximum(realism.mic_highpass_hz * (1.0 + realism.mic_highpass_sigma * z_corner), 0.0),
        position_error_m=realism.mic_position_sigma_m * z_position,
    )


def mic_response(unit: MicUnit, freqs) -> np.ndarray:
    """Complex response ``[F, C]`` of each mic at `freqs` ``[F]`` Hz: ``g e^{jφ} (jf/fc) / (1 + jf/fc)``
    (1 where fc = 0). In e^{+jωt} the high-pass leads by ``atan(fc / f)``."""
    freqs = np.asarray(freqs, np.float64)
    _checks.check_rank(freqs, 1, "freqs", "[F]")
    fc = unit.highpass_hz[None, :]
    s = 1j * freqs[:, None] / np.where(fc > 0, fc, 1.0)
    highpass = np.where(fc > 0, s / (1.0 + s), 1.0)
    return unit.gain[None, :] * np.exp(1j * unit.phase_rad)[None, :] * highpass


def _filter_length(num_samples: int) -> int:
    """FFT length for linear filtering of N samples: at least 2N, so the response's tail doesn't wrap."""
    return scipy.fft.next_fast_len(2 * num_samples, real=True)


def _filter(signals: jax.Array, response: np.ndarray, n_fft: int) -> jax.Array:
    """`signals` ``[..., N]`` times `response` ``[F]`` or ``[C, F]`` (rfft bins of `n_fft`), cut to N."""
    n = signals.shape[-1]
    spectrum = jnp.fft.rfft(signals, n=n_fft, axis=-1)
    response = jnp.broadcast_to(jnp.asarray(response, spectrum.dtype), spectrum.shape)
    return jnp.fft.irfft(spectrum * response, n=n_fft, axis=-1)[..., :n]


def apply_response(unit: MicUnit, signals: jax.Array, sample_rate: float = SAMPLE_RATE) -> jax.Array:
    """Each channel of `signals` ``[C, N]`` (Pa) through its mic's response, ``[C, N]``. Linear, so the
    speech and noise images can go through separately. FFT filtering zero-padded to
    ``next_fast_len(2N)`` and cut back to N; jits (the unit's arrays are constants)."""
    _checks.check_rank(signals, 2, "signals", "[C, N]")
    _checks.check_floating(signals, "signals")
    _checks.check_axis(signals, 0, unit.num_mics, "signals", "[C, N]", "one channel per mic of the unit")
    n_fft = _filter_length(signals.shape[-1])
    response = mic_response(unit, np.fft.rfftfreq(n_fft, 1.0 / sample_rate)).T  # [C, F]
    return _filter(signals, response, n_fft)


def speaker_response(f_low: float, order: int, freqs) -> np.ndarray:
    """Butterworth high-pass ``[F]`` of `order` with -3 dB at `f_low` Hz (0 = none) at `freqs` ``[F]``:
    ``Π_k s / (s - p_k)`` with ``s = jf/f_low`` and the unit-circle Butterworth poles ``p_k``."""
    _non_negative(f_low, "f_low")
    _integer(order, "order", 1)
    freqs = np.asarray(freqs, np.float64)
    if f_low == 0:
        return np.ones(freqs.shape, np.complex128)
    poles = np.exp(1j * np.pi * (2 * np.arange(1, order + 1) + order - 1) / (2 * order))
    s = 1j * freqs[..., None] / f_low
    return np.prod(s / (s - poles), axis=-1)


def apply_speaker(signals: jax.Array, f_low: float, order: int, sample_rate: float = SAMPLE_RATE) -> jax.Array:
    """Dry `signals` ``[..., N]`` through a loudspeaker's low-frequency limit (`speaker_response`),
    ``[..., N]``; the talker uses ``(talker_speaker_f_low_hz, 4)``, noise ``(noise_speaker_f_low_hz,
    noise_speaker_order)``. Returns `signals` itself when `f_low` is 0."""
    _checks.check_floating(signals, "signals")
    _non_negative(f_low, "f_low")
    if f_low == 0:
        return signals
    n_fft = _filter_length(signals.shape[-1])
    return _filter(signals, speaker_response(f_low, order, np.fft.rfftfreq(n_fft, 1.0 / sample_rate)), n_fft)
