"""`room.render` under the realism presets: `ideal` unchanged, `lab` adds its floors at their physical level, the
unit's errors stay with the unit, and processing keeps the nominal geometry."""

import dataclasses

import numpy as np
import jax.numpy as jnp
import pytest

from armear_jax import arm as A
from armear_jax import room as R
from armear_jax.room import realism as RL

FS = 16000


def _scene(noises=()):
    talker = R.Talker(tuple(R.position_from_doa(60.0, 1.5, 0.8)))
    return R.Scene(talker, tuple(noises), order=2, tail=False, rt60=0.3)


def _speech(seconds=0.5):
    t = np.arange(int(seconds * FS)) / FS
    return (0.1 * np.sin(2 * np.pi * 440 * t) * (1 + np.sin(2 * np.pi * 3 * t))).astype(np.float32)


@pytest.fixture(scope="module")
def stat_1():
    return R.ArmDevice(tuple(float(v) for v in A.named_pose("stat_1")))


def test_ideal_is_the_default_and_adds_nothing(stat_1):
    scene = _scene([R.NoiseSource("drill", tuple(R.position_from_doa(200.0, 2.0, 0.25)))])
    plain = R.render(scene, {"arm": stat_1}, _speech())["arm"]
    ideal = R.render(scene, {"arm": stat_1}, _speech(), realism=RL.IDEAL)["arm"]
    for a, b in zip(plain[:3], ideal[:3]):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(plain.mixture, plain.speech + plain.noise)


def test_lab_floor_is_at_its_physical_level_and_counts_as_noise(stat_1):
    # no noise source: what `noise` holds is the floor alone (room tone + self-noise + converter)
    lab = R.render(_scene(), {"arm": stat_1}, _speech(), realism=RL.LAB)["arm"]
    np.testing.assert_allclose(lab.mixture, lab.speech + lab.noise, atol=1e-7)
    level = RL.a_weighted_level_db(lab.noise.astype(np.float64), FS)  # [C] dB(A)
    # RC-35 room tone is 42 dB(A) (docs/realism.md §3), the capsule 31.5 dB(A): about 42.4 dB(A) together, each
    # mic's own gain error (1 dB σ) on top; 0.5 s of noise estimates a level to a few tenths of a dB
    assert np.all(np.abs(level - 42.4) < 3.5) and abs(np.median(level) - 42.4) < 1.5, level
    again = R.render(_scene(), {"arm": stat_1}, _speech(), realism=RL.LAB)["arm"]
    np.testing.assert_array_equal(lab.noise, again.noise)  # deterministic


def test_lab_talker_is_calibrated_to_60_dba_at_1_m():
    dry = R.dry_speech(_speech(), RL.LAB)
    assert RL.a_weighted_level_db(dry.astype(np.float64), FS) == pytest.approx(60.0, abs=0.05)
    np.testing.assert_array_equal(R.dry_speech(_speech(), RL.IDEAL), _speech())


def test_unit_errors_ride_with_the_links_and_processing_keeps_the_nominal_layout():
    model = A.build_arm()
    poses = [A.named_pose("stat_1"), A.named_pose("stat_2")]
    for q in poses:
        nominal = np.asarray(A.mic_positions(model, jnp.asarray(q, jnp.float32)))
        ideal, _ = R.device_geometry(R.ArmDevice(tuple(map(float, q))))
        np.testing.assert_allclose(np.asarray(ideal), nominal, atol=1e-6)  # ideal renders where it processes
    shifts = []
    for q in poses:
        nominal = np.asarray(A.mic_positions(model, jnp.asarray(q, jnp.float32)))
        true, patterns = R.device_geometry(R.ArmDevice(tuple(map(float, q))), realism=RL.LAB)
        shifts.append(np.linalg.norm(np.asarray(true) - nominal, axis=1))
        assert "scattering" in patterns
    shifts = np.stack(shifts)
    # 2 mm σ per axis: the displacement's norm has mean 2 mm · √(8/π) ≈ 3.2 mm; the same unit in both poses (the
    # error is fixed in each link's frame, so its length is the same wherever the link is)
    assert 1.5e-3 < shifts.mean() < 5e-3
    np.testing.assert_allclose(shifts[0], shifts[1], atol=2e-5)
    other = R.device_geometry(R.ArmDevice(tuple(map(float, poses[0]))),
                              realism=dataclasses.replace(RL.LAB, unit_seed=1))[0]
    nominal = np.asarray(A.mic_positions(model, jnp.asarray(poses[0], jnp.float32)))
    assert not np.allclose(np.linalg.norm(np.asarray(other) - nominal, axis=1), shifts[0], atol=1e-4)


def test_every_sensitivity_preset_switches_one_group_and_parses():
    for name in RL.preset_names():
        preset = RL.realism_preset(name)
        assert (name == "ideal") == preset.ideal
    with pytest.raises(ValueError, match="ideal\\+scattering"):
        RL.realism_preset("labb")
