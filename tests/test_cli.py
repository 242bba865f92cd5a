import json
import os
import subprocess
import sys

import pytest


def _armear(*args, **kwargs):
    env = dict(os.environ, JAX_PLATFORMS="cpu", MUJOCO_GL="egl")
    return subprocess.run([sys.executable, "-m", "armear_jax.cli", *args], capture_output=True, text=True, env=env,
                          **kwargs)


def test_help_lists_subcommands():
    result = _armear("--help")
    assert result.returncode == 0 and "demo" in result.stdout and "show-pose" in result.stdout


@pytest.mark.parametrize("snr", [5.0])
def test_demo_localises_enhances_and_writes_a_report(tmp_path, snr):
    result = _armear("demo", "--seconds", "1.5", "--seed", "3", "--snr", str(snr), "--out", str(tmp_path), timeout=300)
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["doa_error_deg"]["whitened"] < 15.0
    assert summary["si_sdr_improvement_db"] > 3.0
    for name in ["report.md", "srp_map.png", "spectrograms.png", "scene_top.png", "enhanced.wav", "mixture_16ch.wav"]:
        assert (tmp_path / name).stat().st_size > 0


def test_show_pose_renders_and_reports(tmp_path):
    result = _armear("show-pose", "--pose", "face_detection", "--out", str(tmp_path), timeout=300)
    assert result.returncode == 0, result.stderr
    assert "safety OK" in result.stdout
    assert (tmp_path / "render.png").stat().st_size > 10_000 and (tmp_path / "mics_3d.png").stat().st_size > 10_000
    bad = _armear("show-pose", "--pose", "nowhere", "--out", str(tmp_path))
    assert bad.returncode == 2 and "unknown pose 'nowhere'" in bad.stdout
