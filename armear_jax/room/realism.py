"""From sound pressure to a recording: array-unit errors, noise floors, converter and loudspeakers.

The simulator renders pressure in Pa at each mic. This module turns it into what a real device records,
with the parameters of `docs/realism.md` (sections 1-5): a `Realism` configuration (`IDEAL`, everything
off, and `LAB`, the paper's setup as public sources describe it), per-unit mic errors (`MicUnit`), the
additive floors (capsule self-noise, diffuse room tone, the arm's ego-noise), the converter
(`quantise`) and the whole chain for one device (`capture`). Levels are dB re 20 µPa, PSDs one-sided in
Pa²/Hz, A-weighting as IEC 61672. Responses use the simulator's time convention e^{+jωt} (``s = jω``),
so they multiply numpy's forward FFT directly.

The level helpers (`a_weighting_db`, `a_weighted_level_db`, `calibrate_speech`, `dba_to_white_psd`,
`draw_unit`) are NumPy float64 functions for concrete arrays at the edges; the signal functions are
jax.numpy and jit with `Realism` and `MicUnit` static.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import scipy.fft

from armear_jax import _checks
from armear_jax.room.fields import diffuse_noise
from armear_jax.stft import SAMPLE_RATE
from armear_jax.steering import SPEED_OF_SOUND

__all__ = [
    "Realism",
    "IDEAL",
    "LAB",
    "PRESETS",
    "EFFECTS",
    "realism_preset",
    "preset_names",
    "with_only",
    "P_REF",
    "GEN3_JOINT_SPEED_LIMITS",
    "a_weighting_db",
    "a_weighted_level_db",
    "calibrate_speech",
    "dba_to_white_psd",
    "MicUnit",
    "draw_unit",
    "mic_response",
    "apply_response",
    "speaker_response",
    "apply_speaker",
    "self_noise",
    "room_tone_psd",
    "room_tone",
    "ego_noise_tone_frequencies",
    "ego_noise_signals",
    "full_scale_peak",
    "quantise",
    "capture",
]

P_REF = 20e-6  # Pa, the reference pressure of dB SPL

# rad/s, joints 1-7: Gen3 URDF velocity limits (GEN3-7DOF-VISION_ARM_URDF_V12.urdf, <limit velocity=...>)
GEN3_JOINT_SPEED_LIMITS = (1.3963, 1.3963, 1.3963, 1.3963, 1.2218, 1.2218, 1.2218)

_OCTAVE_WIDTH_1K = 1000.0 * (2.0**0.5 - 2.0**-0.5)  # Hz, the 1 kHz octave band (707.1 Hz)
_RC_SLOPE = -8.0 / (10.0 * math.log10(2.0))  # PSD exponent of an RC curve: -5 dB/octave of band level, -8 per Hz
_EGO_BAND_LOW = 100.0  # Hz, the ego-noise broadband runs from here to Nyquist
_EGO_TONE_RANGE = (200.0, 4000.0)  # Hz, where each source's holding tone is drawn (log-uniform)
_EGO_TONE_ABOVE_BAND_DB = 6.0  # the tone's power over the broadband power in its 1/3-octave band
_EGO_HARMONICS = 10  # harmonics of the moving fundamental
_EGO_MOVE_F0 = (100.0, 400.0)  # f0 = 100 + 400 |q̇| / q̇_max Hz


def _finite(value, name: str):
    if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)):
        raise ValueError(f"`{name}` must be a finite number; got {value!r}.")


def _non_negative(value, name: str):
    _finite(value, name)
    if value < 0:
        raise ValueError(f"`{name}` must be >= 0; got {value!r}.")


def _integer(value, name: str, minimum: int):
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < minimum:
        raise ValueError(f"`{name}` must be an integer >= {minimum}; got {value!r}.")


@dataclasses.dataclass(frozen=True)
class Realism:
    """What a real array adds to the simulated pressure; the defaults are `IDEAL` (everything off).

    Fields follow `docs/realism.md`: scattering by the links (carried for the propagation model),
    per-mic gain (dB σ), phase (degrees σ), first-order high-pass (Hz, relative σ of the corner) and
    position (m σ per axis) errors; white capsule self-noise (one-sided Pa²/Hz); the converter (`adc_bits`,
    0 = float; `adc_dynamic_range_db`, 0 = noiseless; full scale as the SPL of a full-scale sine; the
    capsule's acoustic overload point, 0 = no clip); the shotgun's self-noise (dB(A), None = none); the
    diffuse room tone (RC rating in dB, None = none; held flat below `room_tone_f_min_hz`); the arm's
    ego-noise (dB(A) at 1 m, all sources together, holding and at full joint speed); the loudspeakers'
    low-frequency limits (Hz, 0 = none; the talker's is 4th order); the talker's A-weighted level at 1 m
    (None = no absolute calibration); and `unit_seed`, which simulated array unit is drawn. Hashable, so
    it can be a static jit argument.
    """

    scattering: bool = False
    scattering_order: int = 1
    mic_gain_sigma_db: float = 0.0
    mic_phase_sigma_deg: float = 0.0
    mic_highpass_hz: float = 0.0
    mic_highpass_sigma: float = 0.0
    mic_position_sigma_m: float = 0.0
    mic_self_noise_psd: float = 0.0
    adc_bits: int = 0
    adc_dynamic_range_db: float = 0.0
    adc_full_scale_db_spl: float = 113.0
    mic_aop_db_spl: float = 0.0
    shotgun_self_noise_dba: float | None = None
    room_tone_rc: float | None = None
    room_tone_f_min_hz: float = 63.0
    ego_noise: bool = False
    ego_noise_hold_dba_1m: float = 30.0
    ego_noise_move_dba_1m: float = 50.0
    talker_speaker_f_low_hz: float = 0.0
    noise_speaker_f_low_hz: float = 0.0
    noise_speaker_order: int = 2
    talker_level_dba_1m: float | None = None
    unit_seed: int = 0

    def __post_init__(self):
        for name in ("scattering", "ego_noise"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"`{name}` must be True or False; got {getattr(self, name)!r}.")
        _integer(self.scattering_order, "scattering_order", 1)
        _integer(self.adc_bits, "adc_bits", 0)
        if self.adc_bits == 1 or self.adc_bits > 32:
            raise ValueError(f"`adc_bits` must be 0 (no quantisation) or 2..32; got {self.adc_bits}.")
        _integer(self.noise_speaker_order, "noise_speaker_order", 1)
        _integer(self.unit_seed, "unit_seed", 0)
        for name in ("mic_gain_sigma_db", "mic_phase_sigma_deg", "mic_highpass_hz", "mic_highpass_sigma",
                     "mic_position_sigma_m", "mic_self_noise_psd", "adc_dynamic_range_db", "mic_aop_db_spl",
                     "talker_speaker_f_low_hz", "noise_speaker_f_low_hz"):
            _non_negative(getattr(self, name), name)
        for name in ("adc_full_scale_db_spl", "ego_noise_hold_dba_1m", "ego_noise_move_dba_1m"):
            _finite(getattr(self, name), name)
        _non_negative(self.room_tone_f_min_hz, "room_tone_f_min_hz")
        if self.room_tone_f_min_hz == 0:
            raise ValueError("`room_tone_f_min_hz` must be > 0 (the RC curve diverges at 0 Hz); got 0.")
        for name in ("shotgun_self_noise_dba", "room_tone_rc", "talker_level_dba_1m"):
            if getattr(self, name) is not None:
                _finite(getattr(self, name), f"{name} (or None)")

    @property
    def converter(self) -> bool:
        """Whether the converter is modelled (quantisation or its noise)."""
        return self.adc_bits > 0 or self.adc_dynamic_range_db > 0

    @property
    def ideal(self) -> bool:
        """True when every effect is off (the calibration, `unit_seed` and inactive settings don't count)."""
        return not (self.scattering or self.ego_noise or self.converter
                    or self.mic_gain_sigma_db or self.mic_phase_sigma_deg or self.mic_highpass_hz
                    or self.mic_position_sigma_m or self.mic_self_noise_psd or self.mic_aop_db_spl
                    or self.shotgun_self_noise_dba is not None or self.room_tone_rc is not None
                    or self.talker_speaker_f_low_hz or self.noise_speaker_f_low_hz)


IDEAL = Realism()
LAB = Realism(
    scattering=True,
    mic_gain_sigma_db=1.0,
    mic_phase_sigma_deg=1.0,
    mic_highpass_hz=100.0,
    mic_highpass_sigma=0.10,
    mic_position_sigma_m=0.002,
    mic_self_noise_psd=6.8e-11,
    adc_bits=24,
    adc_dynamic_range_db=114.0,
    adc_full_scale_db_spl=113.0,
    mic_aop_db_spl=126.0,
    shotgun_self_noise_dba=20.0,
    room_tone_rc=35.0,
    room_tone_f_min_hz=63.0,
    ego_noise=False,  # no measurement exists (docs/realism.md §4): off by default, swept as a sensitivity study
    talker_speaker_f_low_hz=56.0,
    noise_speaker_f_low_hz=100.0,
    noise_speaker_order=2,
    talker_level_dba_1m=60.0,
)
PRESETS = {"ideal": IDEAL, "lab": LAB}

# Each group's fields; those marked by _ABSOLUTE need the talker's absolute level to mean anything.
_GROUPS = {
    "scattering": ("scattering", "scattering_order"),
    "mic_mismatch": ("mic_gain_sigma_db", "mic_phase_sigma_deg", "mic_highpass_hz", "mic_highpass_sigma",
                     "mic_position_sigma_m"),
    "self_noise": ("mic_self_noise_psd", "adc_bits", "adc_dynamic_range_db", "adc_full_scale_db_spl",
                   "mic_aop_db_spl", "shotgun_self_noise_dba"),
    "room_tone": ("room_tone_rc", "room_tone_f_min_hz"),
    "ego_noise": ("ego_noise", "ego_noise_hold_dba_1m", "ego_noise_move_dba_1m"),
    "loudspeakers": ("talker_speaker_f_low_hz", "noise_speaker_f_low_hz", "noise_speaker_order"),
}
_ABSOLUTE = ("self_noise", "room_tone", "ego_noise")
EFFECTS = tuple(_GROUPS)


def realism_preset(name: str) -> Realism:
    """The preset called `name`: ``"ideal"``, ``"lab"``, or ``"ideal+EFFECT"`` (`with_only`, one of `EFFECTS`)."""
    if name.startswith("ideal+") and name[len("ideal+"):] in _GROUPS:
        return with_only(name[len("ideal+"):])
    if name not in PRESETS:
        raise ValueError(f"Unknown realism preset {name!r}; expected one of {preset_names()}.")
    return PRESETS[name]


def preset_names() -> tuple[str, ...]:
    """Every name `realism_preset` takes: the presets, then each effect alone on `IDEAL` (a sensitivity table)."""
    return tuple(PRESETS) + tuple(f"ideal+{effect}" for effect in _GROUPS)


def with_only(effect: str) -> Realism:
    """`IDEAL` with one group of `EFFECTS` at its `LAB` values, for a sensitivity table.

    ``"ego_noise"`` switches the ego-noise on (it is off in `LAB`) at the lab levels. Floors and
    ego-noise are absolute levels, so those groups also take the lab talker level.
    """
    if effect not in _GROUPS:
        raise ValueError(f"Unknown effect {effect!r}; expected one of {EFFECTS}.")
    fields = {name: getattr(LAB, name) for name in _GROUPS[effect]}
    if effect == "ego_noise":
        fields["ego_noise"] = True
    if effect in _ABSOLUTE:
        fields["talker_level_dba_1m"] = LAB.talker_level_dba_1m
    return dataclasses.replace(IDEAL, **fields)


# --- A-weighting and levels -------------------------------------------------------------------------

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


# --- Array-unit errors ------------------------------------------------------------------------------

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


# --- Additive floors ---------------------------------------------------------------------------------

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


# --- The converter and the chain ---------------------------------------------------------------------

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
