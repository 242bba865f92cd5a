"""The `Realism` configuration: its fields and checks, the presets (`IDEAL`, `LAB`) and one effect at a time."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["Realism", "IDEAL", "LAB", "PRESETS", "EFFECTS", "realism_preset", "preset_names", "with_only"]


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
