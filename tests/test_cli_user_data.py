"""`armear enhance` and `armear localize` on a user's own recording (here: one rendered by the library)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import soundfile as sf
from scipy.signal import resample_poly

from tests.conftest import USER_TALKER_DOA as TALKER_DOA

pytestmark = pytest.mark.xdist_group("user_data")  # shares the session fixtures with one worker


def _armear(*args, **kwargs):
    env = dict(os.environ, JAX_PLATFORMS="cpu", MUJOCO_GL="egl")
    return subprocess.run([sys.executable, "-m", "armear_jax.cli", *map(str, args)], check=False, capture_output=True,
                          text=True, env=env, timeout=300, **kwargs)


@pytest.mark.parametrize("localiser", ["whitened-srp-phat", "gevd-music"])
def test_localize_finds_the_talker(recording, tmp_path, localiser):
    import armear_jax as aj

    root, audio, _ = recording
    result = _armear("localize", root / "in16.wav", "--pose", root / "pose.json", "--subarrays", "A,B",
                     "--alpha", "0.1", "--out", tmp_path, "--localiser", localiser)
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads((tmp_path / "localize.json").read_text())
    error = abs((report["azimuth_deg"] - TALKER_DOA + 180) % 360 - 180)
    print(f"localize: {report['azimuth_deg']:.1f} deg, error {error:.1f} deg")
    assert error < 15.0
    assert f"azimuth: {report['azimuth_deg']:.1f} deg" in result.stdout and report["localiser"] == localiser
    assert len(report["frame_azimuths_deg"]) == aj.num_frames(audio.shape[1])
    np.testing.assert_allclose(report["pose"]["q_deg"], [0, 15, 180, -130, 0, 55, 90], atol=1e-6)
    assert (tmp_path / "srp_map.png").stat().st_size > 10_000


def test_enhance_improves_si_sdr_and_resamples(recording, tmp_path):
    import armear_jax as aj

    root, audio, speech = recording
    out = tmp_path / "enhanced.wav"
    result = _armear("enhance", root / "in48.wav", "--pose=0,15,180,-130,0,55,90", "--out", out, "--masks", "dnn",
                     "--reference", "16", "--transcribe")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "reference mic: 16" in result.stdout and "resampled to 16000 Hz" in result.stdout
    transcript = [line for line in result.stdout.splitlines() if line.startswith("transcript:")]
    assert transcript and len(transcript[0].split()) > 2, result.stdout
    enhanced, rate = sf.read(out, dtype="float32")
    info = sf.info(str(out))
    assert rate == 16000 and info.subtype == "FLOAT" and enhanced.ndim == 1
    assert enhanced.shape[0] == audio.shape[1]
    before = float(aj.si_sdr(audio[15].astype(np.float32), speech[15].astype(np.float32)))
    after = float(aj.si_sdr(enhanced.astype(np.float32), speech[15].astype(np.float32)))
    print(f"enhance: SI-SDR mic 16 {before:.2f} dB -> MVDR {after:.2f} dB; {transcript[0]}")
    assert after > before + 2.0


@pytest.mark.parametrize("beamformer", ["gev", "mwf"])
def test_enhance_with_the_other_beamformers_improves_si_sdr(recording, tmp_path, beamformer):
    import armear_jax as aj

    root, audio, speech = recording
    out = tmp_path / "enhanced.wav"
    result = _armear("enhance", root / "in16.wav", "--pose=0,15,180,-130,0,55,90", "--out", out,
                     "--beamformer", beamformer)
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"beamformer: {beamformer}; reference mic: 16" in result.stdout
    enhanced, _ = sf.read(out, dtype="float32")
    before = float(aj.si_sdr(audio[15].astype(np.float32), speech[15].astype(np.float32)))
    after = float(aj.si_sdr(enhanced.astype(np.float32), speech[15].astype(np.float32)))
    print(f"enhance --beamformer {beamformer}: SI-SDR mic 16 {before:.2f} dB -> {after:.2f} dB")
    assert after > before + 2.0


@pytest.mark.parametrize("command", ["enhance", "localize"])
@pytest.mark.parametrize("case, expected", [
    ("stereo", "has 2 channels; expected 16"),
    ("six_angles", "pose '0,15,180,-130,0,55' has 6 numbers; expected 7 comma-separated joint angles"),
    ("unknown_name", "unknown pose 'nowhere'; expected a named pose (face_detection, home"),
])
def test_bad_inputs_exit_2_naming_what_came_and_what_was_expected(recording, tmp_path, command, case, expected):
    root = recording[0]
    wav = root / ("stereo.wav" if case == "stereo" else "in16.wav")
    pose = {"stereo": "stat_1", "six_angles": "0,15,180,-130,0,55", "unknown_name": "nowhere"}[case]
    out = tmp_path / ("out.wav" if command == "enhance" else "out")
    result = _armear(command, wav, "--pose", pose, "--out", out)
    assert result.returncode == 2, result.stdout + result.stderr
    assert f"armear {command}: " in result.stdout and expected in result.stdout, result.stdout
    assert not out.exists()


def test_pose_parser_forms_and_errors(tmp_path):
    from armear_jax.arm import named_pose
    from armear_jax.cli.arguments import parse_pose

    home = named_pose("home")
    np.testing.assert_allclose(parse_pose("home"), home)
    np.testing.assert_allclose(parse_pose(" 0, 15, 180, -130, 0, 55, 90 "), home, atol=1e-12)
    (tmp_path / "rad.json").write_text(json.dumps({"q_rad": home.tolist()}))
    np.testing.assert_allclose(parse_pose(str(tmp_path / "rad.json")), home)
    (tmp_path / "both.json").write_text(json.dumps({"q_deg": np.rad2deg(home).tolist(), "q_rad": home.tolist()}))
    np.testing.assert_allclose(parse_pose(str(tmp_path / "both.json")), home)  # the format optimise-pose writes
    cases = {  # the pose-file reader is `armear_jax.arm.poses` (tests/test_pose_files.py); these pass through
        "clash.json": ({"q_deg": [0] * 7, "q_rad": [0.1] + [0] * 6},
                       "q_deg and q_rad disagree by 5.730 deg at joint 1"),
        "short.json": ({"q_deg": [0] * 6}, "\"q_deg\" has 6 numbers; expected 7"),
        "other.json": ({"angles": [0] * 7}, "has keys \"angles\" but no \"q_deg\""),
        "text.json": ({"q_deg": "0,15"}, "\"q_deg\" must be a list of 7 numbers; got \"0,15\""),
        "limits.json": ({"q_deg": [0, 200, 180, -130, 0, 55, 90]}, "joint 2 at 200.0 deg is outside its limits"),
    }
    for name, (data, message) in cases.items():
        (tmp_path / name).write_text(json.dumps(data))
        with pytest.raises(ValueError) as info:
            parse_pose(str(tmp_path / name))
        assert message in str(info.value), str(info.value)
    for text, message in [("0,15,x,-130,0,55,90", "'x' is not a number"),
                          ("0,200,180,-130,0,55,90", "joint 2 at 200.0 deg is outside its limits"),
                          (str(tmp_path / "missing.json"), "does not exist")]:
        with pytest.raises(ValueError) as info:
            parse_pose(text)
        assert message in str(info.value), str(info.value)
