"""The splits: disjoint by construction, and the check catches every kind of overlap it claims to."""

import jax
import numpy as np
import pytest

from armear_jax import datasets as D
from armear_jax import room as R
from armear_jax import splits
from training import data as TD
from training import splits as check

FS = 16000


def test_the_repository_passes_the_split_check():
    """The real check on the shipped data and every study's paper grid: no overlap at all."""
    assert check.check() == []


def test_studies_use_only_test_speakers_and_training_only_training_ones():
    train = check.training_items()
    speakers = {splits.speaker_of(v) for v, _ in train.utterances.values()}
    assert speakers == set(splits.SPEAKERS["train"]) | set(splits.SPEAKERS["validation"])
    for name, items in check.study_items().items():
        assert {splits.speaker_of(v) for v, _ in items.utterances.values()} == set(splits.SPEAKERS["test"]), name
        assert items.utterances and items.noises, name


def _utterance(uid, voice, text):
    return D.Utterance(uid, None, text, voice, "x", splits.split_of_voice(voice))


def test_check_speech_catches_a_voice_in_the_wrong_split_and_a_text_in_two_splits():
    train_voice, test_voice = splits.VOICES["train"][0], splits.VOICES["test"][0]
    good = [_utterance("a", train_voice, "Lift the box."), _utterance("b", test_voice, "Drop the box.")]
    assert splits.check_speech(good) == []
    shared = good + [_utterance("c", test_voice, "lift the BOX")]  # the same text after normalisation
    assert [p.kind for p in splits.check_speech(shared)] == ["text"]
    moved = [D.Utterance("d", None, "Other words here.", test_voice, "x", "train")]
    assert [p.kind for p in splits.check_speech(moved)] == ["voice"]
    unknown = [D.Utterance("e", None, "More words here.", "flite:nobody", "x", "test")]
    assert [p.kind for p in splits.check_speech(unknown)] == ["voice"]


def test_overlaps_catches_each_kind_of_leak():
    train = check.training_items(("tiny",))
    test_voice = splits.VOICES["test"][0]
    room = check._studies_room()
    clean = check.Items(utterances={"t": (test_voice, "A sentence nobody trains on.")},
                        noises={("drill", splits.noise_seed("test", 3))}, rooms=[room], units={0})
    assert check.overlaps(train, clean, "s") == []
    uid, (voice, text) = next(iter(train.utterances.items()))
    leaks = {
        "utterance": check.Items(utterances={uid: (voice, text)}),
        "speaker": check.Items(utterances={"t": (voice, "A sentence nobody trains on.")}),
        "text": check.Items(utterances={"t": (test_voice, text.upper())}),
        "noise": check.Items(noises={next(iter(train.noises))}),
        "not a test-split seed": check.Items(noises={("drill", 5)}),
        "exclusion box": check.Items(rooms=[train.rooms[0]]),
        "array unit": check.Items(units={splits.UNIT_SEEDS["train"][0]}),
    }
    for word, items in leaks.items():
        found = check.overlaps(train, items, "s")
        assert found and any(word in line for line in found), (word, found)


def test_seed_ranges_are_disjoint_and_outside_values_are_refused():
    ranges = list(splits.NOISE_SEEDS.values())
    for i, a in enumerate(ranges):
        for b in ranges[i + 1:]:
            assert max(a.start, b.start) >= min(a.stop, b.stop)
    assert splits.split_of_noise_seed(splits.noise_seed("test", 0)) == "test"
    with pytest.raises(ValueError, match="outside every split"):
        splits.split_of_noise_seed(-1)
    with pytest.raises(ValueError, match="index"):
        splits.noise_seed("test", 10**6)
    with pytest.raises(ValueError, match="split"):
        splits.noise_seed("dev", 0)


def test_evaluation_noise_is_a_test_realisation_unlike_any_training_one():
    n = 2 * FS
    x = R.evaluation_noise("drill", n, 0)
    np.testing.assert_array_equal(x, R.industrial_noise("drill", n, splits.noise_seed("test", 0)))
    for kind, seed in TD.noise_items("train"):
        if kind == "drill":
            assert not np.allclose(x, R.industrial_noise("drill", n, seed))


def test_training_rooms_keep_out_of_every_evaluation_room():
    for room in splits.EVALUATION_ROOMS:
        assert not splits.room_allowed_for_training(room.size, room.rt60)
        near = np.asarray(room.size) + 0.5 * splits.ROOM_EXCLUSION_M
        assert not splits.room_allowed_for_training(near, room.rt60 + 0.5 * splits.ROOM_EXCLUSION_RT60_S)
        assert splits.room_allowed_for_training(room.size, room.rt60 + 2 * splits.ROOM_EXCLUSION_RT60_S)
    # a range that covers the studies' room: 500 draws, some would fall in its box without the rule
    rooms = TD.draw_rooms(seed=3, count=500, rt60_range=(0.3, 0.5))
    assert all(splits.room_allowed_for_training(s, t) for s, t in zip(rooms.sizes, rooms.rt60))
    assert rooms.sizes.shape == (500, 3) and np.all(rooms.mics >= 0.5) and np.all(rooms.mics <= rooms.sizes - 0.5)


@pytest.mark.parametrize("kind", R.ALL_NOISE_TYPES)
def test_every_noise_family_is_deterministic_finite_and_at_unit_rms(kind):
    x = R.industrial_noise(kind, 3 * FS, seed=11)
    assert x.dtype == np.float32 and np.all(np.isfinite(x)) and np.sqrt(np.mean(x**2)) == pytest.approx(1.0, 1e-3)
    np.testing.assert_array_equal(x, R.industrial_noise(kind, 3 * FS, seed=11))
    assert not np.allclose(x, R.industrial_noise(kind, 3 * FS, seed=12))


def test_babble_talks_with_the_voices_of_its_seed_split():
    """Training babble must hold no test voice: its talkers come from the split that owns the seed."""
    from armear_jax.room import noise_families as F

    assert F._babble_split(splits.noise_seed("train", 5)) == "train"
    assert F._babble_split(splits.noise_seed("test", 5)) == "test"
    pool = F._speech_pool("train")
    assert len(pool) == len(D.embedded_speech("train"))


def test_alarm_is_tonal_and_coloured_noise_is_broadband():
    from armear_jax.room.industrial import spectral_flatness

    assert spectral_flatness(R.industrial_noise("alarm", 4 * FS, 1)) < 0.05
    assert spectral_flatness(R.industrial_noise("impulsive", 4 * FS, 1)) > 0.1
    assert "alarm" not in splits.TRAINING_NOISES and set(splits.PAPER_NOISES) <= set(splits.TRAINING_NOISES)


def test_training_features_do_not_depend_on_the_input_level():
    """The network input of training equals that of inference (`predict_masks`): level-normalised, so a mixture
    scaled by 10^±1.5 gives the same features. float32 rounding of the STFT is about 1e-7 of the largest bin, so
    log|Y| agrees within 1e-7 / (|Y| / max|Y|): within 1e-4 for bins down to 60 dB below the peak (a level that
    leaked into the features would move every bin by log(10^1.5) = 3.45)."""
    from armear_jax import stft
    from armear_jax.mask_net import log_magnitude, normalise_level

    banks = TD.build_banks(None, None, None, "train", 4, (0.2, 1.0), 0, FS)
    x, b = TD.mixture(banks, jax.random.PRNGKey(2), FS, TD.Augment(), 0.9)
    spectra = [normalise_level(stft((x + b)[None] * g)) for g in (1.0, 10**-1.5, 10**1.5)]
    loud = np.abs(np.asarray(spectra[0])) > 1e-3 * np.abs(np.asarray(spectra[0])).max()
    features = [np.asarray(log_magnitude(s)) for s in spectra]
    for other in features[1:]:
        assert np.max(np.abs(other - features[0])[loud]) < 1e-4


def test_realistic_mixtures_carry_a_floor_and_a_high_pass():
    """With `realistic`, the noise holds the room tone and self-noise even where the source noise is silent,
    and the speech loses its lowest band to the mic's high-pass."""
    banks = TD.build_banks(None, None, None, "train", 4, (0.2, 1.0), 0, FS)
    silent = banks._replace(noise=banks.noise * 0.0)
    key = jax.random.PRNGKey(4)
    _, b_plain = TD.mixture(silent, key, FS, TD.Augment(), 0.0, realistic=False)
    x, b = TD.mixture(silent, key, FS, TD.Augment(), 0.0, realistic=True)
    assert float(np.max(np.abs(b_plain))) == 0.0 and float(np.std(b)) > 0
    low = lambda s: np.sum(np.abs(np.fft.rfft(np.asarray(s)))[1:20] ** 2) / np.sum(np.asarray(s) ** 2)  # noqa: E731
    x_plain, _ = TD.mixture(silent, key, FS, TD.Augment(), 0.0, realistic=False)
    assert low(x) < low(x_plain)


def test_study_segments_are_long_disjoint_and_rotate_the_test_voices():
    """Each segment holds at least 70 words of one test voice and fits Whisper's 30 s window; no two share an
    utterance (so a table cell of six segments holds over 400 different words)."""
    from studies import evaluation_data as E

    seen = set()
    for k in range(E.num_segments()):
        audio, text = E.segment(k)
        ids = E.segment_ids(k)
        voices = {u.voice for u in D.embedded_speech("test") if u.id in ids}
        assert voices == {E.TEST_VOICES[k % len(E.TEST_VOICES)]}
        assert len(text.split()) >= E.SEGMENT_WORDS and len(audio) <= 30 * FS
        assert not seen & set(ids)
        seen |= set(ids)


def test_clean_wer_chunks_keep_every_word_under_the_length_limit():
    from studies.clean_wer.__main__ import chunks

    utterances = [u for u in D.embedded_speech("validation")][:12]
    clips = chunks(utterances, seconds=8.0)
    assert " ".join(t for _, t in clips) == " ".join(u.text for u in utterances)
    assert all(len(a) <= 8 * FS for a, _ in clips[:-1]) and len(clips) > 1


def test_the_cards_evaluation_mixtures_do_not_change_between_processes():
    """Kills: the evaluation keys drawn from Python's `hash` of the condition's name, which changes per process
    (PYTHONHASHSEED), so the card's figures could not be reproduced."""
    import os
    import subprocess
    import sys

    code = "from training.evaluate import condition_key; print(condition_key('unseen room').tolist())"
    outputs = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                              env={**os.environ, "PYTHONHASHSEED": seed}).stdout for seed in ("1", "2")}
    assert len(outputs) == 1, outputs
