"""`hardware.recorder` and `hardware.calibration` against a fake sounddevice (tests/fake_sounddevice.py)."""

import argparse
import json
import sys

import numpy as np
import pytest
import soundfile

from armear_jax.arm.poses import named_pose
from hardware.calibration import estimate_gain_delay, log_chirp
from hardware.recorder import (OverrunError, RealMicrophones, Recorder, RecorderConfig, RingBuffer, find_device,
                               write_recording)
from tests.fake_sounddevice import FakeSoundDevice

PERMUTATION = (3, 0, 1, 2, 7, 4, 5, 6, 15, 14, 13, 12, 11, 10, 9, 8)


def _ramp_source(n=48_000):
    """Device channel d carries a distinct exact value per sample: ((d + 1) * 1000 + n % 1000) / 2^20."""
    d, k = np.meshgrid(np.arange(16), np.arange(n))
    return ((d + 1) * 1000 + k % 1000) / 2**20


def _sine_source(freq=1000.0, amplitude=0.5, rate=48_000):
    t = np.arange(rate)[:, None] / rate  # 1 s: a whole number of periods, so the looped source is seamless
    return amplitude * np.sin(2 * np.pi * freq * t + np.arange(16)[None, :] * 0.3)


def test_finds_the_card_by_name_substring():
    sd = FakeSoundDevice(_ramp_source())
    assert find_device(sd) == (1, "16SoundsUSB Audio 2.0: USB Audio (hw:1,0)")
    assert find_device(sd, "16soundsusb")[0] == 1 and find_device(sd, 0)[0] == 0
    with pytest.raises(ValueError, match="no input device named like 'ReSpeaker'.*HDA Intel"):
        find_device(sd, "ReSpeaker")
    with pytest.raises(ValueError, match=">= 16 channels"):
        find_device(sd, "HDA Intel")


@pytest.mark.parametrize("dtype", ["int32", "float32"])
def test_channel_map_puts_device_channels_in_mic_order(dtype):
    source = _ramp_source()
    sd = FakeSoundDevice(source, samplerate=16_000)
    recorder = Recorder(RecorderConfig(samplerate=16_000, dtype=dtype, channel_map=PERMUTATION), sd=sd)
    audio = recorder.record(0.5)
    assert audio.shape == (16, 8000) and audio.dtype == np.float32
    for d, m in enumerate(PERMUTATION):
        np.testing.assert_allclose(audio[m], source[:8000, d], rtol=1e-6 if dtype == "float32" else 0)
    stream = sd.streams[0]
    assert (stream.channels, stream.samplerate, stream.dtype, stream.device) == (16, 16_000, np.dtype(dtype), 1)
    assert stream.closed and not stream.running
    assert recorder.last.overruns == 0 and recorder.last.stream_time == pytest.approx(100.0)
    assert recorder.last.channel_map == PERMUTATION


def test_48k_is_resampled_to_16k_keeping_frequency_and_amplitude():
    sd = FakeSoundDevice(_sine_source(1000.0, 0.5))
    audio = Recorder(RecorderConfig(samplerate=48_000), sd=sd).record(1.0)
    assert audio.shape == (16, 16_000) and audio.dtype == np.float32
    core = audio[:, 500:-500]
    spectrum = np.abs(np.fft.rfft(core * np.hanning(core.shape[1]), axis=-1))
    freqs = np.fft.rfftfreq(core.shape[1], 1 / 16_000)
    np.testing.assert_allclose(freqs[np.argmax(spectrum, axis=-1)], 1000.0, atol=2.0)
    np.testing.assert_allclose(np.sqrt(2) * core.std(axis=-1), 0.5, rtol=0.01)
    # the resampled channel is the 16 kHz-sampled sine itself (zero-phase filter)
    t = np.arange(16_000) / 16_000
    np.testing.assert_allclose(audio[3, 500:-500], 0.5 * np.sin(2 * np.pi * 1000 * t + 0.9)[500:-500], atol=5e-3)


@pytest.mark.parametrize("policy", ["count", "warn", "raise"])
def test_overruns_are_detected_and_reported(policy):
    sd = FakeSoundDevice(_ramp_source(), samplerate=16_000, overflow_blocks={3, 5})
    recorder = Recorder(RecorderConfig(samplerate=16_000, on_overrun=policy), sd=sd)
    if policy == "raise":
        with pytest.raises(OverrunError, match="2 input overrun"):
            recorder.record(0.5)
    elif policy == "warn":
        with pytest.warns(RuntimeWarning, match="2 input overrun"):
            recorder.record(0.5)
    else:
        recorder.record(0.5)
    assert recorder.overruns >= 2 and recorder.last.overruns == 2
    assert recorder.overrun_frames[:2] == [3 * 1024, 5 * 1024]


def test_a_running_stream_gives_consecutive_takes():
    sd = FakeSoundDevice(_ramp_source(), samplerate=16_000)
    with Recorder(RecorderConfig(samplerate=16_000, dtype="float32"), sd=sd) as recorder:
        mark = recorder.frames_written
        a = recorder.take(mark, 0.25)
        b = recorder.take(mark + 4000, 0.25)
    expected = recorder._to_mics(np.asarray(sd.frames(mark, 8000), np.float32))
    np.testing.assert_allclose(np.concatenate([a, b], axis=1), expected)
    assert len(sd.streams) == 1 and sd.streams[0].closed


def test_ring_buffer_wraps_times_frames_and_refuses_lost_data():
    ring = RingBuffer(10, 2, np.int32, samplerate=100.0)
    for k in range(4):
        ring.write(np.full((4, 2), k, np.int32), timestamp=5.0 + 0.04 * k)
    frames, stamp = ring.read(6, 10)
    np.testing.assert_array_equal(frames[:, 0], [1, 1, 2, 2, 2, 2, 3, 3, 3, 3])
    assert stamp == pytest.approx(5.06)
    with pytest.raises(ValueError, match="not in the ring buffer"):
        ring.read(5, 3)  # overwritten
    with pytest.raises(ValueError, match="not in the ring buffer"):
        ring.read(12, 5)  # not written yet


def test_config_is_checked():
    with pytest.raises(ValueError, match="16000 or 48000"):
        RecorderConfig(samplerate=44_100)
    with pytest.raises(ValueError, match="permutation of 0..15"):
        RecorderConfig(channel_map=(0,) * 16)
    with pytest.raises(ValueError, match="'count', 'warn' or 'raise'"):
        RecorderConfig(on_overrun="ignore")
    sd = FakeSoundDevice(_ramp_source(), rates=(48_000,))
    with pytest.raises(ValueError, match="refuses 16 ch, int32, 16000 Hz"):
        Recorder(RecorderConfig(samplerate=16_000), sd=sd).record(0.1)


@pytest.mark.parametrize("suffix, channels, tolerance", [(".wav", 16, 0.0), (".flac", 8, 2**-22)])
def test_write_recording_writes_the_channels_and_a_sidecar(tmp_path, suffix, channels, tolerance):
    rng = np.random.default_rng(0)
    audio = (0.3 * rng.standard_normal((channels, 1600))).clip(-0.99, 0.99).astype(np.float32)
    q = named_pose("home")
    sidecar = write_recording(tmp_path / f"take{suffix}", audio,
                              {"pose": {"q_deg": np.rad2deg(q)}, "device": "16SoundsUSB", "time": "now"})
    data, rate = soundfile.read(tmp_path / f"take{suffix}", dtype="float32", always_2d=True)
    assert rate == 16_000 and data.shape == (1600, channels)
    np.testing.assert_allclose(data.T, audio, atol=tolerance)
    meta = json.loads(sidecar.read_text())
    assert sidecar == tmp_path / "take.json" and meta["channels"] == channels and meta["frames"] == 1600
    assert meta["pose"]["q_deg"] == pytest.approx([0, 15, 180, -130, 0, 55, 90]) and meta["device"] == "16SoundsUSB"


def test_write_recording_refuses_bad_shapes_and_formats(tmp_path):
    audio = np.zeros((16, 1600), np.float32)
    with pytest.raises(ValueError, match=r"\[C, N\]"):
        write_recording(tmp_path / "bad.wav", audio.T)
    with pytest.raises(ValueError, match=".wav or .flac"):
        write_recording(tmp_path / "bad.mp3", audio)
    with pytest.raises(ValueError, match="FLAC holds at most 8 channels"):
        write_recording(tmp_path / "bad.flac", audio)
    assert not (tmp_path / "bad.flac").exists()


def test_real_microphones_is_a_microphone_backend(tmp_path):
    sd = FakeSoundDevice(_sine_source())
    mics = RealMicrophones(Recorder(RecorderConfig(), sd=sd), seconds=0.25, save_dir=tmp_path)
    q = named_pose("face_detection")
    recording = mics.record(q)
    assert recording.audio.shape == (16, 4000) and recording.audio.dtype == np.float32
    np.testing.assert_array_equal(recording.q, q)
    assert recording.speech is None and recording.noise is None
    meta = json.loads((tmp_path / "take_000.json").read_text())
    assert meta["pose"]["q_rad"] == pytest.approx(q.tolist())
    assert meta["recording"]["device"].startswith("16SoundsUSB") and meta["recording"]["device_samplerate"] == 48_000


def test_missing_portaudio_gives_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "sounddevice", None)
    with pytest.raises(ImportError, match="libportaudio2"):
        Recorder().record(1.0)


# ----------------------------------------------------------------------------------- calibration


def _delayed(signal, delay, n, rate):
    freqs = np.fft.rfftfreq(2 * n, 1 / rate)
    return np.fft.irfft(np.fft.rfft(signal, 2 * n) * np.exp(-2j * np.pi * freqs * delay / rate), 2 * n)[:n]


def test_gain_and_delay_estimates():
    rate, n = 16_000, 32_000
    chirp = log_chirp(1.0, 100, 7000, rate)
    delays = 100 + np.array([0, 3, 10, -1, 50, 51, 52, 20, 0.5, 0, 40, 0, 0, 0, 0, 0])
    gains = np.array([0, 1, -2, 3, 0, 0, 0, -6, 0, 0, 0, 0, 0, 0, 0, 0.5])
    recorded = np.stack([10 ** (g / 20) * _delayed(chirp, d, n, rate) for g, d in zip(gains, delays, strict=True)])
    recorded += 1e-3 * np.random.default_rng(0).standard_normal(recorded.shape)
    result = estimate_gain_delay(recorded, chirp, rate, band=(100, 7000))
    np.testing.assert_allclose(result.delay_samples, delays, atol=0.05)
    np.testing.assert_allclose(result.gain_db, gains - np.median(gains), atol=0.05)
    np.testing.assert_allclose(result.relative_delay_samples, delays - np.median(delays), atol=0.05)
    assert np.all(result.peak > 0.6)


def _cli(module, argv):
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    return module.run(parser.parse_args(argv))


def test_armear_record_writes_the_take_and_sidecar(monkeypatch, tmp_path, capsys):
    from hardware.cli import record

    monkeypatch.setitem(sys.modules, "sounddevice", FakeSoundDevice(_sine_source()))
    out = tmp_path / "x.wav"
    assert _cli(record, ["--seconds", "0.5", "--out", str(out), "--pose", "home"]) == 0
    data, rate = soundfile.read(out, always_2d=True)
    assert rate == 16_000 and data.shape == (8000, 16)
    meta = json.loads((tmp_path / "x.json").read_text())
    assert meta["pose"]["q_deg"] == pytest.approx([0, 15, 180, -130, 0, 55, 90])
    assert meta["recording"]["overruns"] == 0 and "written" in meta
    assert "recorded 0.50 s x 16 ch" in capsys.readouterr().out


def test_armear_calibrate_recovers_gains_and_delays(monkeypatch, tmp_path, capsys):
    from hardware.cli import calibrate

    device_delays = 300 + 3 * np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 20])  # 48 kHz samples
    gains_db = np.array([0, -1, -2, -3, 0, 1, 2, 3, 0, 0, 0, 0, -6, 0, 0, 0.0])
    quiet = np.zeros((48_000, 16))
    sd = FakeSoundDevice(quiet, echo=(10 ** (gains_db / 20), device_delays))
    monkeypatch.setitem(sys.modules, "sounddevice", sd)
    out = tmp_path / "cal.json"
    assert _cli(calibrate, ["--out", str(out), "--chirp-seconds", "0.5", "--tail", "0.05"]) == 0
    (played,) = sd.played
    assert played["mapping"] == [1] and played["samplerate"] == 48_000 and played["device"] == 1
    result = json.loads(out.read_text())
    delays_16k = device_delays / 3
    np.testing.assert_allclose(result["relative_delay_samples"], delays_16k - np.median(delays_16k), atol=0.1)
    np.testing.assert_allclose(result["gain_db"], gains_db - np.median(gains_db), atol=0.1)
    assert result["samplerate"] == 16_000 and len(result["delay_samples"]) == 16
    assert "wrote" in capsys.readouterr().out
