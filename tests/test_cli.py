import json
import os
import subprocess
import sys

import pytest

from armear_jax.session_report import summary_from_dict


def _armear(*args, **kwargs):
    env = dict(os.environ, JAX_PLATFORMS="cpu", MUJOCO_GL="egl")
    return subprocess.run([sys.executable, "-m", "armear_jax.cli", *args], capture_output=True, text=True, env=env,
                          **kwargs)


def test_building_the_cli_loads_no_mujoco():
    code = "import sys; from armear_jax.cli import build_parser; build_parser(); print('mujoco' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.stdout.strip() == "False", result.stderr  # subcommands import MuJoCo lazily (MUJOCO_GL first)


def test_help_lists_subcommands():
    result = _armear("--help")
    assert result.returncode == 0 and "demo" in result.stdout and "show-pose" in result.stdout


def test_demo_runs_the_whole_system_and_writes_a_report(tmp_path):
    # ideal hardware and oracle masks: this checks the system and the beamformer; the shipped DNN masker (under-
    # trained on the CPU, docs/masker_card.md) leaves its MVDR below mic 16 at this listening pose (4.4 against
    # 4.7 dB), and its quality is tested in tests/test_mask_net.py; tests/test_hardware_run.py covers `lab`
    result = _armear("demo", "--seed", "2", "--snr", "0", "--realism", "ideal", "--masks", "oracle",
                     "--out", str(tmp_path), timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    for stage in ["record at the start pose", "SSL", "turn, look for the face", "IK: listening pose",
                  "move to the listening pose", "masks and MVDR at the listening pose", "ASR"]:
        assert stage in result.stdout  # progress, stage by stage
    summary = json.loads((tmp_path / "summary.json").read_text())
    summary_from_dict(summary)  # the one layout, `armear run`'s too
    assert summary["status"] == "ok" and summary["command"] == "demo" and summary["scene"]["realism"] == "ideal"
    assert summary["doa"]["error_deg"] < 5.0 and summary["face"]["error_m"] < 0.05  # SSL measured 1.0 deg off
    si = summary["si_sdr_db"]
    # the beamformer itself, at one pose at a time (moving alone gains about 3 dB here): measured +5.3 dB at the
    # listening pose and +5 dB at the start; an MVDR that passes mic 16 through gains 0
    assert si["mvdr_final"] > si["mic16_listening"] + 2.0 and si["mvdr_start"] > si["mic16_start"] + 2.0, si
    assert si["mic16_listening"] > si["mic16_start"]  # the arm moved the end-effector group towards the face
    for key in ["mic16_start", "mic16_listening", "mvdr_final"]:
        assert 0.0 <= summary["asr"][key]["wer"] <= 1.0 and isinstance(summary["asr"][key]["text"], str)
    assert summary["asr"]["mvdr_final"]["wer"] <= summary["asr"]["mic16_start"]["wer"]
    assert len(summary["poses_deg"]["listening"]) == 7 and summary["stage_seconds"]["total"] > 0
    report = (tmp_path / "report.md").read_text()
    assert summary["files"]["figures"] == ["scene_top.png", "arm_poses.png", "srp_map.png", "spectrograms.png"]
    for name in summary["files"]["figures"]:
        assert (tmp_path / name).stat().st_size > 10_000 and name in report
    assert summary["files"]["audio"] == ["start_16ch.wav", "mic16_start.wav", "listening_16ch.wav", "enhanced.wav"]
    for name in summary["files"]["audio"]:
        assert (tmp_path / name).stat().st_size > 0 and name in report
    bad = _armear("demo", "--reference", "17", "--out", str(tmp_path))
    assert bad.returncode == 2 and "1..16" in bad.stdout


def test_show_pose_renders_and_reports(tmp_path):
    result = _armear("show-pose", "--pose", "face_detection", "--out", str(tmp_path), timeout=300)
    assert result.returncode == 0, result.stderr
    assert "safety OK" in result.stdout
    assert (tmp_path / "render.png").stat().st_size > 10_000 and (tmp_path / "mics_3d.png").stat().st_size > 10_000
    bad = _armear("show-pose", "--pose", "nowhere", "--out", str(tmp_path))
    assert bad.returncode == 2 and "unknown pose 'nowhere'" in bad.stdout
