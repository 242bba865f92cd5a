"""`room.realism.config` against docs/realism.md: the presets, `with_only` and the checks on bad values."""

import dataclasses

import pytest

from armear_jax.room import realism as R


def test_lab_preset_has_the_documented_values():
    expected = dict(scattering=True, mic_gain_sigma_db=1.0, mic_phase_sigma_deg=1.0, mic_highpass_hz=100.0,
                    mic_highpass_sigma=0.10, mic_position_sigma_m=0.002, mic_self_noise_psd=6.8e-11, adc_bits=24,
                    adc_dynamic_range_db=114.0, adc_full_scale_db_spl=113.0, mic_aop_db_spl=126.0,
                    shotgun_self_noise_dba=20.0, room_tone_rc=35.0, room_tone_f_min_hz=63.0, ego_noise=False,
                    ego_noise_hold_dba_1m=30.0, ego_noise_move_dba_1m=50.0, talker_speaker_f_low_hz=56.0,
                    noise_speaker_f_low_hz=100.0, noise_speaker_order=2, talker_level_dba_1m=60.0)
    for name, value in expected.items():
        assert getattr(R.LAB, name) == value, name
    assert R.IDEAL == R.Realism() and R.IDEAL.ideal and not R.LAB.ideal
    assert R.realism_preset("lab") is R.LAB and R.realism_preset("ideal") is R.IDEAL
    with pytest.raises(ValueError, match="'ideal', 'lab'"):
        R.realism_preset("paper")
    hash(R.LAB)  # usable as a static jit argument


def test_with_only_switches_exactly_one_group():
    names = [f.name for f in dataclasses.fields(R.Realism)]
    switched = set()
    for effect in R.EFFECTS:
        config = R.with_only(effect)
        assert not config.ideal, effect
        changed = {n for n in names if getattr(config, n) != getattr(R.IDEAL, n)}
        assert changed, effect
        for n in changed - {"ego_noise"}:
            assert getattr(config, n) == getattr(R.LAB, n), (effect, n)
        assert config.ego_noise == (effect == "ego_noise")  # on only here: LAB keeps it off (docs §4)
        switched |= changed - {"talker_level_dba_1m"}
        absolute = effect in ("self_noise", "room_tone", "ego_noise")
        assert (config.talker_level_dba_1m == 60.0) == absolute, effect
        # the other groups stay ideal
        for other in R.EFFECTS:
            if other != effect:
                assert not (changed & set(R._GROUPS[other])), (effect, other)
    # together the groups cover every lab setting that differs from ideal
    assert switched - {"ego_noise"} == {n for n in names if getattr(R.LAB, n) != getattr(R.IDEAL, n)} - {
        "talker_level_dba_1m"}
    assert set(R.EFFECTS) == {"scattering", "mic_mismatch", "self_noise", "room_tone", "ego_noise", "loudspeakers"}
    with pytest.raises(ValueError, match="mic_mismatch"):
        R.with_only("everything")


@pytest.mark.parametrize("field, value, message", [
    ("mic_gain_sigma_db", -1.0, "mic_gain_sigma_db"),
    ("mic_highpass_sigma", float("nan"), "mic_highpass_sigma"),
    ("mic_self_noise_psd", -1e-12, "mic_self_noise_psd"),
    ("adc_bits", -1, "adc_bits"),
    ("adc_bits", 1, "adc_bits"),
    ("adc_bits", 24.0, "adc_bits"),
    ("adc_dynamic_range_db", -3.0, "adc_dynamic_range_db"),
    ("room_tone_rc", float("inf"), "room_tone_rc"),
    ("room_tone_f_min_hz", 0.0, "room_tone_f_min_hz"),
    ("noise_speaker_order", 0, "noise_speaker_order"),
    ("scattering", 1, "scattering"),
    ("unit_seed", -2, "unit_seed"),
    ("talker_level_dba_1m", "60", "talker_level_dba_1m"),
])
def test_realism_rejects_bad_values(field, value, message):
    with pytest.raises(ValueError, match=message):
        R.Realism(**{field: value})
