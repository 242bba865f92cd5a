"""One pose-file format: what `armear optimise-pose` writes, every command that takes a pose reads.

The reader (`armear_jax.arm.poses`) on its own, then one cheap `armear optimise-pose` run whose file is
fed to `armear enhance --pose`, `localize --pose`, `score-pose`, `show-pose --pose` and `deploy` (over the
fake Kortex).
"""

import argparse
import json
import os
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.xdist_group("user_data")  # shares the session fixtures with one worker

from armear_jax.arm import poses
from tests.conftest import OPTIMISE_SCENE as SCENE

ENV = dict(os.environ, JAX_PLATFORMS="cpu", MUJOCO_GL="egl")


def _write(tmp_path, content, name="pose.json"):
    path = tmp_path / name
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    return path


def _error(path) -> str:
    with pytest.raises(ValueError) as info:
        poses.load_pose_file(path)
    return str(info.value)


# ----------------------------------------------------------------------------------------- the reader


def test_q_deg_is_canonical_and_q_rad_must_agree_modulo_360(tmp_path):
    q_deg = [350.0, 20.0, -170.0, -130.0, 5.0, 55.0, 90.0]
    q_rad = np.deg2rad([-10.0, 20.0, 190.0, -130.0, 5.0, 55.0, 90.0 + 0.5 * poses.POSE_TOLERANCE_DEG])
    both = _write(tmp_path, {"q_deg": q_deg, "q_rad": q_rad.tolist(), "score_db": 3.0})
    np.testing.assert_array_equal(poses.load_pose_file(both), np.deg2rad(q_deg))  # q_deg's angles, as written
    deg_only = _write(tmp_path, {"q_deg": q_deg}, "deg.json")
    np.testing.assert_array_equal(poses.load_pose_file(deg_only), np.deg2rad(q_deg))
    rad_only = _write(tmp_path, {"q_rad": q_rad.tolist()}, "rad.json")
    np.testing.assert_array_equal(poses.load_pose_file(rad_only), q_rad)


def test_disagreeing_q_deg_and_q_rad_are_refused_naming_both(tmp_path):
    off = 2 * poses.POSE_TOLERANCE_DEG
    path = _write(tmp_path, {"q_deg": [0, 15, 180, -130, 0, 55, 90],
                             "q_rad": np.deg2rad([0, 15, 180, -130, 0, 55 + off, 90]).tolist()})
    message = _error(path)
    assert f"q_deg and q_rad disagree by {off:.3f} deg at joint 6" in message
    assert '"q_deg" 55 deg' in message and '"q_rad" 0.960' in message and "within 0.01 deg" in message


@pytest.mark.parametrize("content, message", [
    ({"q_deg": [0, 15, 180, -130, 0, 55]}, '"q_deg" has 6 numbers; expected 7 finite numbers (joints 1-7, in degrees)'),
    ({"q_rad": [0] * 8}, '"q_rad" has 8 numbers; expected 7 finite numbers (joints 1-7, in radians)'),
    ({"q_deg": [0] * 7, "q_rad": [0] * 6}, '"q_rad" has 6 numbers'),
    ('{"q_deg": [0, 15, NaN, 0, 0, 0, 0]}', '"q_deg" holds non-finite values [0.0, 15.0, nan'),
    ({"q_deg": "0,15,180,-130,0,55,90"}, '"q_deg" must be a list of 7 numbers; got "0,15,180,-130,0,55,90"'),
    ({"q_deg": [0, 15, "180", -130, 0, 55, 90]}, '"q_deg" must be a list of 7 numbers'),
    ({"angles": [0] * 7}, 'has keys "angles" but no "q_deg"; it must be a JSON object with "q_deg"'),
    ({}, 'is an empty object; it must be a JSON object with "q_deg"'),
    ([0, 15, 180, -130, 0, 55, 90], 'holds a JSON array; expected an object like {"q_deg": [0, 15, 180'),
    ("q_deg: [0, 15]", "is not valid JSON (Expecting value"),
])
def test_bad_pose_files_name_what_came_and_what_was_expected(tmp_path, content, message):
    path = _write(tmp_path, content)
    text = _error(path)
    assert text.startswith(f"pose file {str(path)!r}") and message in text, text


def test_a_missing_file_is_named(tmp_path):
    assert "does not exist; expected a JSON pose file like" in _error(tmp_path / "nowhere.json")


def test_the_writer_and_the_embedded_pose_objects_are_the_format(tmp_path):
    from hardware.recorder import pose_metadata

    q = np.deg2rad([-60.86, 50.61, -177.2, -44.17, 0.27, 25.4, 90.0])
    path = poses.save_pose_file(tmp_path / "p.json", q, score_db=1.5)
    written = json.loads(path.read_text())
    assert written["score_db"] == 1.5 and written["q_deg"] == pytest.approx(np.rad2deg(q), abs=1e-6)
    assert written["q_rad"] == pytest.approx(q, abs=1e-12)
    np.testing.assert_allclose(poses.load_pose_file(path), q, atol=1e-8)
    np.testing.assert_allclose(poses.pose_from_json(pose_metadata(q), "sidecar"), q, atol=1e-8)  # record's sidecar
    assert pose_metadata(q) == poses.pose_json(q)
    with pytest.raises(ValueError, match="would overwrite the pose"):
        poses.save_pose_file(tmp_path / "clash.json", q, q_deg=[0] * 7)


def test_every_pose_argument_reads_files_with_the_one_reader(tmp_path):
    from armear_jax.cli.arguments import parse_pose
    from hardware.cli import resolve_pose

    q_deg = [350.0, 15.0, 180.0, -130.0, 0.0, 55.0, 90.0]
    agree = _write(tmp_path, {"q_deg": q_deg, "q_rad": np.deg2rad([-10, 15, -180, -130, 0, 55, 90]).tolist()})
    clash = _write(tmp_path, {"q_deg": q_deg, "q_rad": np.deg2rad(q_deg[:6] + [91]).tolist()}, "clash.json")
    for parse in (parse_pose, resolve_pose):  # enhance/localize --pose; deploy --start, record --pose, run --start-pose
        np.testing.assert_array_equal(parse(str(agree)), np.deg2rad(q_deg))
        with pytest.raises(ValueError, match="q_deg and q_rad disagree by 1.000 deg at joint 7"):
            parse(str(clash))
        np.testing.assert_allclose(parse("0,15,180,-130,0,55,90"), poses.named_pose("home"), atol=1e-12)
        np.testing.assert_array_equal(parse("stat_1"), poses.named_pose("stat_1"))


# -------------------------------------------------------------- `armear optimise-pose` -> every reader


@pytest.fixture(scope="module")
def optimised(optimised_pose):
    """The shared `armear optimise-pose` run (tests/conftest.py): the pose file it wrote, its contents and its
    joint angles ``[7]`` rad as written in "q_deg"."""
    _, out, written = optimised_pose
    assert {"q_deg", "q_rad", "talker_face_m"} <= set(written)  # both keys: what the readers used to refuse
    return out, written, np.deg2rad(written["q_deg"])


def test_enhance_localize_score_and_show_pose_read_the_optimised_pose(optimised, recording, tmp_path):
    """The four commands' real argument parsing and `run`, in one interpreter (saves three JAX start-ups and
    the mask network's compilation); each reports the pose it read."""
    from armear_jax.cli.arguments import format_q

    path, written, q = optimised
    wav = recording[0] / "in16.wav"
    commands = {"enhance": ["enhance", wav, "--pose", path, "--out", tmp_path / "enhanced.wav"],
                "localize": ["localize", wav, "--pose", path, "--out", tmp_path / "localize"],
                "score-pose": ["score-pose", path, *SCENE],
                "show-pose": ["show-pose", "--pose", path, "--out", tmp_path / "show"]}
    script = ("import sys, json\nfrom armear_jax.cli import main\n"
              "for name, argv in json.loads(sys.argv[1]).items():\n"
              "    print(f'=== {name}', flush=True)\n"
              "    print(f'=== rc {main(argv)}', flush=True)\n")
    argv = json.dumps({name: list(map(str, command)) for name, command in commands.items()})
    run = subprocess.run([sys.executable, "-c", script, argv], capture_output=True, text=True, env=ENV, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    outputs = dict(part.split("\n", 1) for part in run.stdout.split("=== ")[1:] if not part.startswith("rc"))
    codes = [int(line.split()[-1]) for line in run.stdout.splitlines() if line.startswith("=== rc")]
    assert codes == [0, 0, 0, 0], run.stdout + run.stderr
    for name in ("enhance", "localize"):
        assert f"pose {format_q(q)} deg" in outputs[name], outputs[name]
    assert (tmp_path / "enhanced.wav").stat().st_size > 0
    report = json.loads((tmp_path / "localize" / "localize.json").read_text())
    assert report["pose"]["given"] == str(path)
    assert report["pose"]["q_deg"] == pytest.approx(written["q_deg"], abs=1e-9)
    np.testing.assert_allclose(poses.pose_from_json(report["pose"], "localize.json"), q, atol=1e-12)
    assert f"{path}: joint angles {np.rad2deg(q).round(2).tolist()} deg" in outputs["score-pose"]
    row = next(line for line in outputs["score-pose"].splitlines() if line.startswith(f"| {path} |"))
    assert np.isfinite(float(row.split("|")[2].split()[0])), row  # scored (the file's score_db is the refined,
    # rendered one, which score-pose does not compute; the angles line above shows it read the file's angles)
    assert row.endswith("| OK |"), row
    score = outputs["score-pose"]  # the comparison table: the paper's pose and the static arrays on both proxies
    assert "paper's IK pose" in score and "stat_3" in score and "distortion-aware" in score
    assert f"pose pose.json (q = {format_q(q)} deg): end effector at" in outputs["show-pose"], outputs["show-pose"]


def test_deploy_moves_the_fake_arm_to_the_optimised_pose(optimised, monkeypatch, tmp_path, capsys):
    from hardware.cli import deploy
    from tests.fake_kortex import FakeRobot

    path, written, q = optimised
    monkeypatch.setenv("ARMEAR_KORTEX_USER", "admin")
    monkeypatch.setenv("ARMEAR_KORTEX_PASSWORD", "admin")
    robot = FakeRobot().install(monkeypatch)
    parser = argparse.ArgumentParser()
    deploy.add_arguments(parser)
    assert deploy.run(parser.parse_args([str(path), "--out", str(tmp_path), "--execute", "--yes"])) == 0
    out = capsys.readouterr().out
    assert f"stand-off kept from the talker's face at {written['talker_face_m']} m" in out
    assert json.loads((tmp_path / "plan.json").read_text())["goal_deg"] == pytest.approx(written["q_deg"], abs=0.005)
    assert robot.executed() == 1  # one trajectory sent
    wrapped = (robot.q_deg - np.asarray(written["q_deg"]) + 180.0) % 360.0 - 180.0
    np.testing.assert_allclose(wrapped, 0.0, atol=1e-6)  # the fake arm ends at the file's angles
