"""`armear score-pose`: the expected SDR (the default objective), the predicted MVDR output SINR and the
distortion-aware SDR proxy (at mic 16) of a pose file for a talker and noise sources, beside the paper's IK pose
and the static poses, with the safety report."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from armear_jax.cli._scene import add_scene_arguments, expected_scene, paper_pose, scene_from_arguments

PROG = "armear score-pose"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("pose", type=Path,
                        help='a pose file: JSON {"q_deg": [7 angles in degrees]}, optionally with "q_rad" (which must '
                             "agree), e.g. from armear optimise-pose")
    add_scene_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from armear_jax import arm as A
    from armear_jax import pose_optimisation as O

    try:
        q = A.load_pose_file(args.pose)
        world, scene, model, environment = scene_from_arguments(args)
    except ValueError as error:
        print(f"{PROG}: {error}")
        return 2
    print(f"{args.pose}: joint angles {np.rad2deg(q).round(2).tolist()} deg", flush=True)
    rows = {str(args.pose): q}
    plan = paper_pose(model, world.face, environment)
    if plan.q is not None:
        rows["paper's IK pose"] = plan.q
    for name in ("stat_1", "stat_2", "stat_3"):
        rows[name] = A.named_pose(name)
    poses = np.stack(list(rows.values()))
    sinr, sdr = (np.asarray(O.score_poses(model, poses, scene, objective)) for objective in ("sinr", "sdr"))
    expected = np.asarray(O.score_poses(model, poses, expected_scene(world, args), "expected"))
    print("| pose | expected SDR at mic 16 | predicted MVDR output SINR | distortion-aware SDR proxy at mic 16 | safety |")
    print("|---|---|---|---|---|")
    for (name, pose), e, a, b in zip(rows.items(), expected, sinr, sdr, strict=True):
        report = A.check_pose(model, pose, environment)
        print(f"| {name} | {e:.2f} dB | {a:.2f} dB | {b:.2f} dB | "
              f"{'OK' if report.ok else '; '.join(report.violations[:2])} |")
    return 0
