"""Mask training: overfitting, resume = uninterrupted run, config mismatch, data parallel = one device, bad data."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jax
import numpy as np
import pytest
import soundfile as sf

from armear_jax.mask_net import MaskNetConfig
from training import data as TD
from training import train as T
from training.configs import get_config

ROOT = Path(__file__).resolve().parents[1]
FS = 16000


@pytest.fixture(autouse=True)
def _optax_promotion():
    """optax's bias correction mixes Python floats and int32 steps: standard promotion for this module."""
    with jax.numpy_dtype_promotion("standard"):
        yield


def test_eighty_steps_overfit_four_mixtures_tenfold():
    # on these mixtures (level-normalised features, the split's training voices) 40 steps reach 7.8x; 80 steps more
    config = get_config("tiny", model=MaskNetConfig(hidden=128), learning_rate=1e-2, warmup_steps=0,
                        num_steps=10_000, clip_norm=10.0, weight_decay=0.0)
    banks = TD.build_banks(None, None, None, "train", 4, (0.2, 0.9), 0, 8000)
    # the mixtures of the first recipe (no floors, SNR -5 to 15 dB), whose overfitting rate is measured above
    batch = TD.make_batch(banks, jax.random.PRNGKey(0), 4, 8000, TD.Augment(snr_db=(-5.0, 15.0), gain_db=(-10.0, 10.0)),
                          realistic=False)
    assert batch.features.shape == (4, 64, 257) and float(batch.irm.min()) >= 0 and float(batch.irm.max()) <= 1
    state = T.create_train_state(config)
    step = jax.jit(lambda s, b: T.train_step(s, b, config))
    losses = []
    for _ in range(81):  # the 81st call reports the loss after 80 updates
        state, metrics = step(state, batch)
        losses.append(float(metrics["loss"]))
    assert losses[0] / losses[-1] >= 10.0, losses


def _tiny(**overrides):
    return get_config("tiny", num_steps=12, checkpoint_every=3, eval_every=6, log_every=3, val_size=4, num_rooms=4,
                      **overrides)


def test_resume_after_stopping_continues_the_same_run(tmp_path):
    config = _tiny()
    straight = T.train_and_evaluate(config, tmp_path / "a", quiet=True)
    T.train_and_evaluate(config, tmp_path / "b", quiet=True, stop_after=5)  # stops after step 5 (checkpoint at 5)
    saved = T.load_checkpoint(tmp_path / "b", T.create_train_state(config), config)
    assert int(saved.step) == 5
    resumed = T.train_and_evaluate(config, tmp_path / "b", quiet=True)
    for a, b in zip(jax.tree_util.tree_leaves(straight.params), jax.tree_util.tree_leaves(resumed.params)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-7)
    rows_a = [json.loads(x) for x in (tmp_path / "a" / T.METRICS).read_text().splitlines()]
    rows_b = [json.loads(x) for x in (tmp_path / "b" / T.METRICS).read_text().splitlines()]
    assert [r["step"] for r in rows_b] == [r["step"] for r in rows_a] == [3, 6, 9, 12]  # nothing counted twice
    for ra, rb in zip(rows_a, rows_b):
        assert ra["loss"] == pytest.approx(rb["loss"], rel=1e-5)  # the same loss curve, the next loss included
    card = json.loads((tmp_path / "b" / "model_card.json").read_text())
    assert card["steps"] == 12 and np.isfinite(card["val_si_sdr_dnn_db"])
    assert (tmp_path / "b" / "mask_net.msgpack").exists() and (tmp_path / "b" / "metrics.png").exists()
    other = _tiny(model=MaskNetConfig(hidden=24))
    with pytest.raises(ValueError, match="another configuration.*model"):
        T.train_and_evaluate(other, tmp_path / "b", quiet=True)


def test_fitted_schedule_length_fits_the_time_left_and_respects_its_bounds():
    config = get_config("tiny", num_steps=1000, warmup_steps=10)
    assert T.fitted_num_steps(config, 50, 10.0, 20.0) == 50 + int(0.85 * 20.0 * 10.0)  # 220
    assert T.fitted_num_steps(config, 50, 10.0, 1e6) == 1000  # never longer than asked
    assert T.fitted_num_steps(config, 5, 10.0, 0.0) == 11  # never before the warm-up ends
    assert T.fitted_num_steps(config, 50, 10.0, -3.0) == 51  # out of time: the next step ends it
    with pytest.raises(ValueError, match="steps_per_s"):
        T.fitted_num_steps(config, 50, 0.0, 20.0)


def test_fit_to_time_completes_the_decay_inside_the_limit(tmp_path):
    """On a simulated clock (0.05 s per reading, so the machine's load cannot change the outcome): the schedule is
    shortened to what the measured rate allows and the run ends by completing it, not by the limit cutting it."""
    config = get_config("tiny", num_steps=100_000, log_every=10, eval_every=100_000, checkpoint_every=100_000,
                        val_size=4, num_rooms=4)
    readings = iter(range(10**9))
    clock = lambda: 0.05 * next(readings)  # noqa: E731
    T.train_and_evaluate(config, tmp_path / "run", quiet=True, time_limit_s=10.0, fit_to_time=True, clock=clock)
    card = json.loads((tmp_path / "run" / "model_card.json").read_text())
    fitted = card["train_config"]["num_steps"]
    assert T.FIT_PROBE_STEPS < fitted < 100_000 and card["steps"] == fitted, card
    rows = [json.loads(x) for x in (tmp_path / "run" / T.METRICS).read_text().splitlines()]
    assert rows[-1]["step"] == fitted
    assert rows[-1]["lr"] == pytest.approx(0.01 * config.learning_rate, rel=0.05)  # the decay's end value
    with pytest.raises(ValueError, match="time_limit_s"):
        T.train_and_evaluate(config, tmp_path / "other", quiet=True, fit_to_time=True)


def test_init_from_starts_at_the_given_weights_and_refuses_another_model(tmp_path):
    config = _tiny()
    trained = T.train_and_evaluate(config, tmp_path / "a", quiet=True, stop_after=3)
    weights = str(tmp_path / "a" / "mask_net.msgpack")
    start = T.create_train_state(_tiny(init_from=weights))
    fresh = T.create_train_state(config)
    for a, b, c in zip(jax.tree_util.tree_leaves(trained.params), jax.tree_util.tree_leaves(start.params),
                       jax.tree_util.tree_leaves(fresh.params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert any(not np.array_equal(np.asarray(a), np.asarray(c)) for a, c in
               zip(jax.tree_util.tree_leaves(start.params), jax.tree_util.tree_leaves(fresh.params)))
    assert int(start.step) == 0
    with pytest.raises(ValueError, match="init_from.*holds a"):
        T.create_train_state(_tiny(init_from=weights, model=MaskNetConfig(hidden=24)))


def test_ctrl_c_saves_a_checkpoint(tmp_path):
    workdir = tmp_path / "run"
    command = [sys.executable, "-m", "training.main", "--config", "tiny", "--workdir", str(workdir), "--set",
               "num_steps=100000", "checkpoint_every=100000", "num_rooms=4", "val_size=4", "log_every=1"]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    metrics = workdir / T.METRICS
    while time.time() < deadline and not (metrics.exists() and metrics.read_text().strip()):
        time.sleep(0.5)  # the loop is running once a row is logged
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err[-2000:]
    assert "interrupted: saved step" in err
    config = get_config("tiny", num_steps=100000, checkpoint_every=100000, num_rooms=4, val_size=4, log_every=1)
    saved = T.load_checkpoint(workdir, T.create_train_state(config), config)
    assert int(saved.step) >= 1


TWO_DEVICES = textwrap.dedent("""
    import os
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"
    import jax, numpy as np
    from training import data as TD, train as T
    from training.configs import get_config
    assert jax.device_count() == 2
    config = get_config("tiny", num_rooms=4)
    banks = TD.build_banks(None, None, None, "train", 4, (0.2, 0.9), 0, 8000)
    batch = TD.make_batch(banks, jax.random.PRNGKey(0), 4, 8000)
    state = T.create_train_state(config)
    one, m1 = jax.jit(lambda s, b: T.train_step(s, b, config))(state, batch)
    mesh, replicated, sharded = T.data_parallel(config)
    step = jax.jit(lambda s, b: T.train_step(s, b, config), in_shardings=(replicated, sharded),
                   out_shardings=(replicated, replicated))
    two, m2 = step(jax.device_put(state, replicated), jax.device_put(batch, sharded))
    assert len(jax.device_put(batch, sharded).features.sharding.device_set) == 2
    diff = max(float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) / max(float(np.max(np.abs(np.asarray(a)))), 1e-30)
               for a, b in zip(jax.tree_util.tree_leaves(one), jax.tree_util.tree_leaves(two)))  # per leaf, relative
    print("MAXDIFF", diff, float(m1["loss"]), float(m2["loss"]))
""")


def test_two_device_step_equals_one_device_step():
    out = subprocess.run([sys.executable, "-c", TWO_DEVICES], cwd=ROOT, capture_output=True, text=True, timeout=300,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    line = next((x for x in out.stdout.splitlines() if x.startswith("MAXDIFF")), None)
    assert line is not None, out.stderr[-3000:]
    diff, loss_one, loss_two = map(float, line.split()[1:])
    # The first step's learning rate is 0 (warm-up from 0), so the gradient shows in Adam's moments, whose scales
    # run from 1e-4 (mu) to 1e-11 (nu): hence relative to each leaf's largest entry. The loss and each gradient sum
    # 4 x 64 x 257 float32 terms, here as two halves: a random-walk rounding of up to ~√65792 · 6e-8 ≈ 1.5e-5
    # (measured 9e-7). The bound is 1e-4; a step on one device's half of the batch moves the moments by twice
    # their size and the loss by 10 %.
    assert diff < 1e-4 and loss_one == pytest.approx(loss_two, rel=1e-4)


def test_bad_data_gets_clear_errors_or_the_documented_resampling(tmp_path):
    tone = 0.1 * np.sin(2 * np.pi * 300 * np.arange(FS) / FS)
    good = tmp_path / "good"
    good.mkdir()
    sf.write(good / "a.wav", tone, 48000)  # another rate: resampled to 16 kHz
    sf.write(good / "b.wav", np.stack([tone, tone], 1), FS)  # stereo: averaged to mono
    signals = TD.load_speech(str(good), "train") + TD.load_speech(str(good), "test")
    assert abs(len(signals[0]) - FS / 3) <= 1 and signals[0].ndim == 1 and signals[1].shape == (FS,)
    silent = tmp_path / "silent"
    silent.mkdir()
    sf.write(silent / "a.wav", tone, FS)
    sf.write(silent / "z.wav", np.zeros(FS), FS)
    with pytest.raises(ValueError, match=r"z\.wav: the audio is empty, silent"):
        TD.load_speech(str(silent), "test")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no audio files"):
        TD.load_speech(str(tmp_path / "empty"), "train")
    with pytest.raises(ValueError, match="no noise audio files"):
        TD.load_noise(str(tmp_path / "empty"), "train")
    with pytest.raises(ValueError, match="unknown config fields"):
        T.config_from_args("tiny", ["hiden=3"])
