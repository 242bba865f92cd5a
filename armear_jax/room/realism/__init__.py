"""From sound pressure to a recording: array-unit errors, noise floors, converter and loudspeakers.

The simulator renders pressure in Pa at each mic. This package turns it into what a real device records,
with the parameters of `docs/realism.md` (sections 1-5): a `Realism` configuration (`IDEAL`, everything
off, and `LAB`, the paper's setup as public sources describe it), per-unit mic errors (`MicUnit`), the
additive floors (capsule self-noise, diffuse room tone, the arm's ego-noise), the converter
(`quantise`) and the whole chain for one device (`capture`). Levels are dB re 20 µPa, PSDs one-sided in
Pa²/Hz, A-weighting as IEC 61672. Responses use the simulator's time convention e^{+jωt} (``s = jω``),
so they multiply numpy's forward FFT directly.

The level helpers (`a_weighting_db`, `a_weighted_level_db`, `calibrate_speech`, `dba_to_white_psd`,
`draw_unit`) are NumPy float64 functions for concrete arrays at the edges; the signal functions are
jax.numpy and jit with `Realism` and `MicUnit` static. One module per part:

- `config`: `Realism`, the presets (`IDEAL`, `LAB`, `PRESETS`, `realism_preset`, `preset_names`) and
  `with_only` (one of `EFFECTS` alone, for a sensitivity table).
- `levels`: A-weighting and dB(A) levels (`P_REF`, `a_weighting_db`, `a_weighted_level_db`,
  `calibrate_speech`, `dba_to_white_psd`).
- `units`: `MicUnit`, `draw_unit` and the mic and loudspeaker responses (`mic_response`, `apply_response`,
  `speaker_response`, `apply_speaker`).
- `floors`: `self_noise`, the room tone (`room_tone_psd`, `room_tone`) and the ego-noise
  (`ego_noise_tone_frequencies`, `ego_noise_signals`, `GEN3_JOINT_SPEED_LIMITS`).
- `converter`: `full_scale_peak`, `quantise` and the whole chain, `capture`.
"""

from armear_jax.room.realism.config import (
    _GROUPS as _GROUPS,  # the fields of each of `EFFECTS`; tests/test_realism.py reads it
    EFFECTS as EFFECTS,
    IDEAL as IDEAL,
    LAB as LAB,
    PRESETS as PRESETS,
    Realism as Realism,
    preset_names as preset_names,
    realism_preset as realism_preset,
    with_only as with_only,
)
from armear_jax.room.realism.converter import (
    capture as capture,
    full_scale_peak as full_scale_peak,
    quantise as quantise,
)
from armear_jax.room.realism.floors import (
    GEN3_JOINT_SPEED_LIMITS as GEN3_JOINT_SPEED_LIMITS,
    ego_noise_signals as ego_noise_signals,
    ego_noise_tone_frequencies as ego_noise_tone_frequencies,
    room_tone as room_tone,
    room_tone_psd as room_tone_psd,
    self_noise as self_noise,
)
from armear_jax.room.realism.levels import (
    P_REF as P_REF,
    a_weighted_level_db as a_weighted_level_db,
    a_weighting_db as a_weighting_db,
    calibrate_speech as calibrate_speech,
    dba_to_white_psd as dba_to_white_psd,
)
from armear_jax.room.realism.units import (
    MicUnit as MicUnit,
    apply_response as apply_response,
    apply_speaker as apply_speaker,
    draw_unit as draw_unit,
    mic_response as mic_response,
    speaker_response as speaker_response,
)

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
