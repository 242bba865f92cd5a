"""`armear listen` (hardware/cli/listen.py) on a 16-channel WAV, a moving-arm trajectory and the fake 16SoundsUSB
(tests/fake_sounddevice.py), against `armear_jax.streaming` itself; the live view's line; the errors."""

import io
import json
import os
import signal
import sys
import time

import jax
import numpy as np
import pytest
import soundfile as sf

from armear_jax import streaming as S
from armear_jax.arm.poses import named_pose
from armear_jax.cli import main
from armear_jax.mask_net import MASK_NET_CONFIGS, MaskNetConfig, init_mask_net, save_mask_net
from armear_jax.room.moving import hop_joints
from hardware.listen_stream import azimuth_line
from tests.fake_sounddevice import FakeSoundDevice

RATE, HOP, N = 16_000, 128, 24_000  # 1.5 s: 187.5 hops, so the last hop and the last chunk are partial
HOPS = -(-N // HOP)
FIELDS = ("hop", "time_s", "azimuth_deg", "tracked_deg", "activity", "active", "started", "stopped", "input_db",
          "output_db", "peak")


@pytest.fixture(scope="module")
def signal_16():
    """``[16, N]``: a 700 Hz tone with a phase step per mic over white noise (every channel distinct)."""
    rng = np.random.default_rng(3)
    t = np.arange(N) / RATE
    tone = 0.2 * np.sin(2 * np.pi * 700 * t[None] + 0.4 * np.arange(16)[:, None])
    return (tone + 0.05 * rng.standard_normal((16, N))).astype(np.float32)


@pytest.fixture(scope="module")
def files(tmp_path_factory, signal_16):
    root = tmp_path_factory.mktemp("listen")
    config = MASK_NET_CONFIGS["causal"]
    save_mask_net(root / "causal.msgpack", config, init_mask_net(config, jax.random.PRNGKey(0)))
    sf.write(root / "in.wav", signal_16.T, RATE, subtype="FLOAT")
    return root


def _listen(*args) -> int:
    return main(["listen", *map(str, args)])


def _read(out):
    frames = [json.loads(line) for line in (out / "frames.jsonl").read_text().splitlines()]
    enhanced, rate = sf.read(out / "enhanced.wav", dtype="float32")
    return frames, enhanced, rate, json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def file_run(files):
    out = files / "run8"
    assert _listen(files / "in.wav", "--pose", "stat_1", "--out", out, "--weights", files / "causal.msgpack",
                   "--quiet") == 0
    return (out, *_read(out))


def test_file_run_writes_frames_wav_and_summary(files, file_run, signal_16):
    out, frames, enhanced, rate, summary = file_run
    assert sorted(p.name for p in out.iterdir()) == ["enhanced.wav", "frames.jsonl", "summary.json"]  # no .tmp left
    assert len(frames) == HOPS and [f["hop"] for f in frames] == list(range(HOPS))
    assert all(tuple(f) == FIELDS for f in frames)
    assert frames[0]["time_s"] == HOP / RATE and frames[-1]["time_s"] == HOPS * HOP / RATE
    assert rate == RATE and enhanced.shape == (N,) and sf.info(out / "enhanced.wav").subtype == "FLOAT"
    # aligned with the input: until the first weight refresh (frame 2C - 1 = 31) the stream passes mic 16 through,
    # so output sample n is input sample n of mic 16 (a kept or mis-removed delay is off by a 700 Hz tone)
    np.testing.assert_allclose(enhanced[:31 * HOP - 384], signal_16[15, :31 * HOP - 384], atol=1e-5)
    assert np.all(np.isfinite(enhanced)) and np.std(enhanced[-384:]) > 0.01  # the drained tail is signal, not zeros

    # the frames are the library's own stream over the whole recording (one `process` call)
    config = S.StreamConfig(masker=MASK_NET_CONFIGS["causal"])
    from armear_jax.arm.kinematics import build_arm
    from armear_jax.mask_net import load_mask_net

    _, variables = load_mask_net(files / "causal.msgpack")
    padded = np.concatenate([signal_16, np.zeros((16, HOPS * HOP - N), np.float32)], axis=1)
    _, ref = S.process(config, S.stream_params(build_arm(), masker_variables=variables), S.stream_init(config),
                       padded, np.asarray(named_pose("stat_1"), np.float32))
    got = {k: np.array([f[k] for f in frames], float) for k in FIELDS[2:]}
    for key, atol in (("azimuth_deg", 0.011), ("tracked_deg", 0.011), ("activity", 1e-4), ("input_db", 0.011),
                      ("output_db", 0.011)):
        np.testing.assert_allclose(got[key], np.asarray(getattr(ref, key), float), atol=atol, err_msg=key)
    for key in ("active", "started", "stopped"):
        np.testing.assert_array_equal(got[key], np.asarray(getattr(ref, key)), err_msg=key)
    np.testing.assert_allclose(enhanced[:N - 384], np.asarray(ref.enhanced).reshape(-1)[384:N], atol=1e-5)

    assert summary["source"]["version"] == __import__("armear_jax").__version__ and summary["source"]["commit"]
    assert summary["input"] == {"kind": "file", "path": str(files / "in.wav"), "channels": 16, "sample_rate": RATE}
    assert summary["pose"]["q_deg"] == pytest.approx([0, 15, 180, -130, 0, 55, 90]) and summary["trajectory"] is None
    assert summary["config"]["beamformer"] == "mvdr" and summary["config"]["localiser"] == "whitened-srp-phat"
    assert summary["config"]["chunk_hops"] == 8 and summary["config"]["masker"]["bidirectional"] is False
    assert summary["frames"] == HOPS and summary["audio_seconds"] == N / RATE
    assert summary["stopped_by"] == "end of input"
    assert summary["talker_starts"] == sum(f["started"] for f in frames) >= 1
    assert summary["talker_stops"] == sum(f["stopped"] for f in frames)
    assert summary["final_tracked_deg"] == frames[-1]["tracked_deg"]
    assert summary["active_at_end"] == frames[-1]["active"]
    assert summary["real_time_factor"] == pytest.approx(summary["processing_seconds"] / summary["audio_seconds"],
                                                        rel=1e-2) and summary["real_time_factor"] > 0
    assert summary["latency_ms"] == 24.0 and summary["latency_samples"] == 384
    print(f"real-time factor {summary['real_time_factor']:.3f} (compile {summary['compile_seconds']} s apart)")


def test_chunk_size_does_not_change_the_stream(files, file_run, monkeypatch):
    _, frames, enhanced, _, _ = file_run
    tty = io.StringIO()
    tty.isatty = lambda: True
    monkeypatch.setattr(sys, "stderr", tty)
    out = files / "run1"
    assert _listen(files / "in.wav", "--pose", "stat_1", "--out", out, "--weights", files / "causal.msgpack",
                   "--chunk-hops", "1") == 0
    frames_1, enhanced_1, _, summary = _read(out)
    assert frames_1 == frames and summary["config"]["chunk_hops"] == 1
    np.testing.assert_allclose(enhanced_1, enhanced, atol=1e-6)
    # the live view: one line per chunk (here per hop) redrawn with \r, the last one the last frame's
    lines = tty.getvalue().split("\r")[1:]
    assert len(lines) == HOPS
    last = frames[-1]
    assert lines[-1].rstrip("\n") == azimuth_line(last["time_s"], last["tracked_deg"], last["active"], last["input_db"])


def test_trajectory_feeds_the_joint_stream_of_hop_joints(files, monkeypatch):
    q0 = np.rad2deg(named_pose("stat_1"))
    q1 = q0 + np.array([90.0, 0, 0, 0, 0, 0, 0])
    trajectory = {"times_s": [0.0, 1.0], "q_deg": [q0.tolist(), q1.tolist()], "start_s": 0.25}
    (files / "turn.json").write_text(json.dumps(trajectory))
    calls, original = [], S.process

    def spy(config, params, state, audio, joints, masks=None):
        if np.any(np.asarray(audio)):  # not the warm-up or the drain (silence)
            calls.append(np.asarray(joints))
        return original(config, params, state, audio, joints, masks)

    monkeypatch.setattr(S, "process", spy)
    out = files / "turn"
    assert _listen(files / "in.wav", "--trajectory", files / "turn.json", "--out", out, "--weights",
                   files / "causal.msgpack", "--quiet") == 0
    joints = np.concatenate(calls)[:HOPS]
    expected = hop_joints([0.0, 1.0], np.deg2rad([q0, q1]), N, start_s=0.25)  # the pose at the END of each hop
    np.testing.assert_allclose(joints, expected, atol=1e-6)
    assert np.ptp(joints[:, 0]) == pytest.approx(np.pi / 2, abs=1e-6)
    frames, _, _, summary = _read(out)
    assert len(frames) == HOPS and summary["pose"] is None
    assert summary["trajectory"]["start_s"] == 0.25 and summary["trajectory"]["q_deg"][1][0] == pytest.approx(q1[0])


def _fake(samples, **kwargs):
    """A fake 16SoundsUSB at 16 kHz playing `samples` ``[16, M]`` (looped), float32 frames."""
    return FakeSoundDevice(np.asarray(samples, np.float64).T, samplerate=RATE, speedup=10.0, **kwargs)


def _live_args(files, out, *extra):
    return ("--device", "16SoundsUSB", "--samplerate", "16000", "--dtype", "float32", "--pose", "stat_1", "--out",
            out, "--weights", files / "causal.msgpack", "--quiet", *extra)


def test_live_capture_gives_the_file_streams_frames(files, file_run, signal_16, monkeypatch):
    _, frames, enhanced, _, _ = file_run
    monkeypatch.setitem(sys.modules, "sounddevice", _fake(signal_16))
    out = files / "live"
    assert _listen(*_live_args(files, out, "--seconds", "1")) == 0
    live, live_enhanced, rate, summary = _read(out)
    # the stream is causal: hops 0..124 of the whole file saw exactly the first second
    assert live == frames[:125]
    assert rate == RATE and live_enhanced.shape == (RATE,)
    np.testing.assert_allclose(live_enhanced[:RATE - 384], enhanced[:RATE - 384], atol=1e-6)
    assert summary["stopped_by"] == "--seconds" and summary["frames"] == 125
    assert summary["input"]["device"].startswith("16SoundsUSB") and summary["input"]["overruns"] == 0


def test_ctrl_c_stops_the_live_stream_and_still_writes(files, file_run, signal_16, monkeypatch):
    _, frames, enhanced, _, _ = file_run
    sent = []

    def source(first, n):
        if first >= 8192:  # Ctrl-C half a second in; then the device stalls, so exactly 8192 samples have come
            if not sent:
                sent.append(first)
                os.kill(os.getpid(), signal.SIGINT)
            while sd.streams[-1].running:
                time.sleep(0.001)
        return signal_16.T[(first + np.arange(n)) % N]

    sd = FakeSoundDevice(source, samplerate=RATE, speedup=10.0)  # faster than the stream: it is behind at the stop
    monkeypatch.setitem(sys.modules, "sounddevice", sd)
    out = files / "interrupted"
    before = signal.getsignal(signal.SIGINT)  # the default, or SIG_IGN under a shell that started us in background
    assert _listen(*_live_args(files, out)) == 0
    live, live_enhanced, _, summary = _read(out)
    # everything that came before the stop is processed, however far behind the stream was
    assert sent == [8192] and summary["stopped_by"] == "Ctrl-C" and summary["audio_seconds"] == 8192 / RATE
    assert len(live) == summary["frames"] == 64 and live == frames[:64]
    assert live_enhanced.shape == (8192,)
    np.testing.assert_allclose(live_enhanced[:8192 - 384], enhanced[:8192 - 384], atol=1e-6)
    assert signal.getsignal(signal.SIGINT) == before  # the handler is given back


def test_48k_capture_is_resampled_seamlessly_across_chunks():
    from scipy.signal import resample_poly

    from hardware.listen_io import LiveCapture
    from hardware.recorder import Recorder, RecorderConfig

    rng = np.random.default_rng(0)
    source = rng.uniform(-0.5, 0.5, (48_000, 16))
    with Recorder(RecorderConfig(samplerate=48_000, dtype="float32"), sd=FakeSoundDevice(source)) as recorder:
        capture = LiveCapture(recorder)
        chunks = [capture.read(k * 1024, 1024) for k in range(12)]
    whole = resample_poly(source.astype(np.float32).T, 1, 3, axis=-1)
    np.testing.assert_allclose(np.concatenate(chunks, axis=1), whole[:, :12 * 1024], atol=1e-6)


@pytest.mark.parametrize("deg, column", [(0.0, 0), (90.0, 9), (350.0, 35), (355.0, 0), (-10.0, 35), (4.9, 0)])
def test_azimuth_line_puts_the_caret_at_the_azimuths_bin(deg, column):
    line = azimuth_line(1.5, deg, True, -20.0)
    bar = line[line.index("|") + 1:line.rindex("|")]
    assert len(bar) == 36 and bar.count("^") == 1 and bar.index("^") == column
    assert "ACTIVE" in line and "-20.0 dB" in line and f"{deg % 360:.1f} deg" in line and line.startswith("   1.50 s")
    quiet = azimuth_line(0.0, None, False, None)
    assert "^" not in quiet and "quiet" in quiet


def _wav(path, channels, rate, seconds=0.5):
    rng = np.random.default_rng(1)
    sf.write(path, 0.1 * rng.standard_normal((int(seconds * rate), channels)).astype(np.float32), rate,
             subtype="FLOAT")
    return path


def test_errors_name_what_came_and_what_was_expected(files, tmp_path, capsys, monkeypatch):
    from hardware.cli import listen

    weights = files / "causal.msgpack"
    cases = [
        ((_wav(tmp_path / "eight.wav", 8, RATE), "--pose", "home", "--weights", weights),
         "has 8 channels; expected 16"),
        ((_wav(tmp_path / "cd.wav", 16, 44_100), "--pose", "home", "--weights", weights),
         "44100 Hz; expected 16000 Hz"),
        ((files / "in.wav", "--device", "1", "--pose", "home"), "exactly one source"),
    ]
    (tmp_path / "bad.json").write_text(json.dumps({"times_s": [0, 1], "q_deg": [[0] * 6, [0] * 6]}))
    cases.append(((files / "in.wav", "--trajectory", tmp_path / "bad.json", "--weights", weights),
                  '"times_s" has shape [2] and "q_deg" [2, 6]; expected [K] and [K, 7]'))
    bidirectional = tmp_path / "blstm.msgpack"
    save_mask_net(bidirectional, MaskNetConfig(hidden=8), init_mask_net(MaskNetConfig(hidden=8), jax.random.PRNGKey(0)))
    cases.append(((files / "in.wav", "--pose", "home", "--weights", bidirectional), "bidirectional"))
    for argv, message in cases:
        assert _listen(*argv, "--out", tmp_path / "out") == 2, message
        assert message in capsys.readouterr().out

    missing = tmp_path / "data" / "mask_net_causal.msgpack"
    monkeypatch.setattr(listen, "DEFAULT_WEIGHTS", missing)
    assert _listen(files / "in.wav", "--pose", "home", "--out", tmp_path / "out") == 2
    text = capsys.readouterr().out
    assert str(missing) in text and "--weights" in text and "shipped" in text

    monkeypatch.setitem(sys.modules, "sounddevice", _fake(np.zeros((16, 1024))))
    assert _listen("--device", "ReSpeaker", "--pose", "home", "--weights", weights, "--out", tmp_path / "out") == 2
    text = capsys.readouterr().out
    assert "no input device named like 'ReSpeaker'" in text and "16SoundsUSB Audio 2.0" in text
    assert not (tmp_path / "out").exists()  # nothing written on a refused input
