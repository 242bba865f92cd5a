"""`armear run`: the simulated pipeline end to end (subprocess), its summary beside `armear demo`'s (one layout),
and the real backends over the fakes of kortex_api (tests/fake_kortex.py), sounddevice (tests/fake_sounddevice.py)
and a blank camera."""

import argparse
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from armear_jax.session_report import summary_from_dict
from hardware.cli import run as run_cli
from hardware.envfile import load_environment
from tests.fake_kortex import FakeRobot
from tests.fake_sounddevice import FakeSoundDevice


def _armear(*args, **kwargs):
    env = dict(os.environ, JAX_PLATFORMS="cpu", MUJOCO_GL="egl")
    return subprocess.run([sys.executable, "-m", "armear_jax.cli", *args], check=False, capture_output=True, text=True,
                          env=env, **kwargs)


def _run(argv) -> int:
    parser = argparse.ArgumentParser()
    run_cli.add_arguments(parser)
    return run_cli.run(parser.parse_args(argv))


def test_sim_backend_runs_the_pipeline_and_writes_a_summary(tmp_path):
    result = _armear("run", "--backend", "sim", "--no-asr", "--seed", "2", "--snr", "0", "--masks", "oracle",
                     "--out", str(tmp_path), timeout=600)  # the default `lab` hardware (docs/realism.md)
    assert result.returncode == 0, result.stdout + result.stderr
    for stage in ["record at the start pose", "SSL", "turn, look for the face", "IK: listening pose",
                  "move to the listening pose", "masks and MVDR at the listening pose"]:
        assert stage in result.stdout  # progress, stage by stage
    summary = json.loads((tmp_path / "summary.json").read_text())
    summary_from_dict(summary)
    assert summary["backend"] == "sim" and summary["status"] == "ok" and summary["enhanced_at"] == "listening"
    assert summary["scene"]["realism"] == "lab"
    assert summary["doa"]["error_deg"] < 5.0 and summary["face"]["error_m"] < 0.05  # SSL measured 1.0 deg off
    si = summary["si_sdr_db"]  # the MVDR against mic 16 at the same (listening) pose: measured 5.8 -> 8.8 dB
    assert si["mvdr_final"] > si["mic16_listening"] + 2.0 and si["mic16_listening"] > si["mic16_start"], si
    assert summary["asr"]["mvdr_final"] is None and len(summary["scene"]["utterances"]) == 2
    assert summary["files"]["figures"] == [] and "enhanced.wav" in summary["files"]["audio"]
    assert (tmp_path / "enhanced.wav").stat().st_size > 0 and "armear run report (sim)" in (
        tmp_path / "report.md").read_text()


def _layout(value):
    """The shape of a JSON value: the keys of objects (recursively), "list" for lists, the type name of scalars,
    None for null."""
    if isinstance(value, dict):
        return {key: _layout(v) for key, v in value.items()}
    return "list" if isinstance(value, list) else None if value is None else type(value).__name__


def test_demo_and_the_sim_run_write_one_summary_layout(tmp_path, capsys):
    from armear_jax.cli import demo

    parser = argparse.ArgumentParser()
    demo.add_arguments(parser)
    scene = ["--seed", "2", "--realism", "ideal", "--masks", "oracle", "--no-asr"]
    assert demo.run(parser.parse_args([*scene, "--out", str(tmp_path / "demo")])) == 0
    assert _run(["--backend", "sim", *scene, "--out", str(tmp_path / "run")]) == 0
    capsys.readouterr()
    summaries = {name: json.loads((tmp_path / name / "summary.json").read_text()) for name in ("demo", "run")}
    for summary in summaries.values():
        summary_from_dict(summary)  # every field of the layout, no other, each of its type
    demo_summary, run_summary = summaries["demo"], summaries["run"]
    assert _layout(demo_summary) == _layout(run_summary)  # None in one and a value in the other diverges too
    assert (demo_summary["command"], run_summary["command"]) == ("demo", "run")
    assert len(demo_summary["files"]["figures"]) == 4 and run_summary["files"]["figures"] == []
    # one implementation of the run: the same scene, the same answers (only the planned move times differ, the
    # demo moving at the pipeline's default speed fraction, `armear run` at its --speed-fraction 0.2)
    for key in ("scene", "methods", "doa", "face", "poses_deg", "listening", "reference_mic", "si_sdr_db", "asr"):
        assert demo_summary[key] == run_summary[key], key
    for name in ("demo", "run"):
        assert "| signal | SI-SDR | WER |" in (tmp_path / name / "report.md").read_text()


# ------------------------------------------------------------------------------------------ real, over fakes


class BlankCamera:
    """A `CameraBackend` that sees nothing: black colour frames, no depth, at the default resolutions."""

    def __init__(self, color=None, depth=None):
        from armear_jax.vision import COLOR, DEPTH

        self.color, self.depth, self.source = color or COLOR, depth or DEPTH, "given"
        self.captured, self.closed = [], False

    def capture(self, q, frames=5):
        from armear_jax.vision import Capture

        self.captured.append(np.asarray(q, float))
        rgb = np.zeros((self.color.height, self.color.width, 3), np.uint8)
        depth = np.zeros((frames, self.depth.height, self.depth.width), np.float32)
        return Capture(rgb, depth, np.zeros(3), np.eye(3), np.zeros(3), np.eye(3))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.closed = True
        return False


@pytest.fixture
def robot(monkeypatch):
    monkeypatch.setenv("ARMEAR_KORTEX_USER", "admin")
    monkeypatch.setenv("ARMEAR_KORTEX_PASSWORD", "admin")
    sound = np.random.default_rng(0).standard_normal((48_000, 16)) * 0.05
    monkeypatch.setitem(sys.modules, "sounddevice", FakeSoundDevice(sound))
    return FakeRobot().install(monkeypatch)


@pytest.fixture
def camera(monkeypatch):
    camera = BlankCamera()
    monkeypatch.setattr(run_cli, "open_camera", lambda args, arm: camera)
    return camera


REAL = ["--backend", "real", "--seconds", "1", "--no-asr"]


def test_real_dry_run_records_and_localises_and_sends_nothing(robot, monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(run_cli, "open_camera", lambda args, arm: pytest.fail("a dry run opens no camera"))
    assert _run([*REAL, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "plan:" in out and out.index("plan:") < out.index("record at the current pose")
    assert "the arm is at [0.0, 15.0, -180.0, -130.0, 0.0, 55.0, 90.0] deg" in out
    assert "start pose: already there" in out and "dry run: nothing was sent to the arm" in out
    assert robot.motion_calls() == [] and robot.actions == [] and not robot.session_open
    summary = json.loads((tmp_path / "summary.json").read_text())
    summary_from_dict(summary)
    assert summary["status"] == "dry_run" and summary["backend"] == "real" and summary["enhanced_at"] == "current"
    assert summary["scene"] is None and summary["si_sdr_db"] is None and summary["hardware"]["camera"] is None
    assert 0.0 <= summary["doa"]["estimate_deg"] < 360.0 and len(summary["hardware"]["would_look"]) == 5
    assert summary["hardware"]["recordings"]["takes"] == ["takes/take_000.wav"]
    assert (tmp_path / "takes" / "take_000.json").exists()
    assert (tmp_path / "enhanced.wav").stat().st_size > 0 and (tmp_path / "report.md").exists()


def test_real_execute_without_a_face_ends_in_no_face_with_a_report(robot, camera, tmp_path, capsys, monkeypatch):
    from armear_jax.arm.safety import Environment, Margins
    from hardware.kortex_arm import KortexArm

    checks, move = [], KortexArm.move
    monkeypatch.setattr(KortexArm, "move", lambda arm, times, waypoints, environment=None, margins=None: (
        checks.append((environment, margins)), move(arm, times, waypoints, environment, margins)))
    assert _run([*REAL, "--execute", "--yes", "--out", str(tmp_path)]) == 1
    assert checks == [(Environment(), Margins())] * 5  # each look move: the pipeline's environment and margins
    out = capsys.readouterr().out
    summary = json.loads((tmp_path / "summary.json").read_text())
    summary_from_dict(summary)
    assert summary["status"] == "no_face" and summary["enhanced_at"] == "start" and "no face seen" in summary["message"]
    assert summary["hardware"]["camera"]["intrinsics_source"] == "given" and summary["hardware"]["would_look"] is None
    assert len(summary["face"]["looked_at_deg"]) == 5 and summary["listening"] is None
    assert robot.executed() == 5  # the five look poses, no listening move
    assert len(camera.captured) == 6 and camera.closed  # one check before moving, one per look pose
    assert "status: no_face" in out and "**no_face**" in (tmp_path / "report.md").read_text()
    assert not robot.session_open


def test_real_execute_asks_for_the_typed_word(robot, camera, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr("builtins.input", lambda prompt: "yes")
    assert _run([*REAL, "--execute", "--out", str(tmp_path)]) == 1
    assert "not confirmed; nothing sent." in capsys.readouterr().out
    assert robot.motion_calls() == [] and not robot.session_open


# ------------------------------------------------------------------------------------------ arguments


@pytest.mark.parametrize("argv, message", [
    (["--execute"], "--execute is for --backend real"),
    (["--backend", "real", "--snr", "5"], "--snr sets up the simulated room"),
    (["--backend", "real", "--masks", "oracle"], "only the simulation has"),
    (["--backend", "real", "--yes"], "--yes confirms a move; it needs --execute"),
    (["--reference", "17"], "--reference must be 1..16, 'auto' or 'auto-sdr'"),
    (["--speed-fraction", "0"], "--speed-fraction must be in (0, 1]"),
])
def test_misused_options_are_explained(argv, message, capsys):
    assert _run(argv) == 2
    assert message in capsys.readouterr().out


@pytest.mark.parametrize("content, message", [
    ({"room-min": [0, 0, 0]}, "unknown key 'room-min'"),
    ({"room_min": [-1, -1]}, "'room_min' must be 3 finite numbers"),
    ({"table_z": "low"}, "'table_z' must be a finite number"),
    ({"room_min": [0.5, -1, -0.75]}, "the arm's base (x = y = 0) must be inside the room"),
    ({"floor_z": 0.2}, "floor_z <= table_z"),
    ([1, 2], "must hold a JSON object"),
])
def test_bad_environment_files_are_explained(tmp_path, content, message):
    path = tmp_path / "cell.json"
    path.write_text(json.dumps(content))
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_environment(path)


def test_environment_file_and_registration(tmp_path):
    from armear_jax.cli import SUBCOMMANDS
    from armear_jax.room import NOISE_TYPES

    path = tmp_path / "cell.json"
    path.write_text(json.dumps({"table_z": 0.0, "floor_z": -0.72, "room_min": [-1.2, -1.5, -0.72],
                                "room_max": [2.0, 1.5, 1.6], "workspace_radius": 0.9}))
    environment = load_environment(path)
    assert environment.room_min == (-1.2, -1.5, -0.72) and environment.workspace_radius == 0.9
    assert environment.talker is None and load_environment(None).room_max == (2.5, 2.5, 2.0)
    parser = argparse.ArgumentParser()
    run_cli.add_arguments(parser)
    noise = next(action for action in parser._actions if action.dest == "noise")
    assert SUBCOMMANDS["run"][0] == "hardware.cli.run" and tuple(noise.choices) == NOISE_TYPES
