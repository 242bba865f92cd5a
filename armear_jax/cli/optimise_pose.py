"""`armear optimise-pose`: the arm pose that maximises the predicted MVDR output SINR (or, with
``--objective sdr``, the distortion-aware SDR at mic 16) for a talker and noise sources, by multi-start
gradient ascent through MJX kinematics and the room model; safe or nothing.

Writes a pose file (``{"q_deg", "q_rad", "score_db", ...}``) that `armear deploy` accepts, and a
picture of the optimisation traces next to it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from armear_jax.cli._scene import add_scene_arguments, paper_pose, scene_from_arguments

PROG = "armear optimise-pose"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scene_arguments(parser)
    parser.add_argument("--starts", type=int, default=16, help="parallel starts (default 16; the paper's pose first)")
    parser.add_argument("--steps", type=int, default=200, help="Adam steps (default 200)")
    parser.add_argument("--face-in-view", type=float, default=None, metavar="DEG",
                        help="keep the face within DEG of the wrist camera's axis")
    parser.add_argument("--objective", choices=("sinr", "sdr"), default="sinr",
                        help="sinr: narrow-band output SINR (fast); sdr: distortion-aware SDR at mic 16 "
                             "(models the late reverberant speech)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("armear_out/pose.json"), help="pose file to write")


def run(args: argparse.Namespace) -> int:
    import jax.numpy as jnp

    from armear_jax import arm as A
    from armear_jax import pose_optimisation as O

    if args.starts < 1 or args.steps < 1:
        print(f"{PROG}: --starts and --steps must be at least 1; got {args.starts} and {args.steps}.")
        return 2
    try:
        world, scene, model, environment = scene_from_arguments(args)
    except ValueError as error:
        print(f"{PROG}: {error}")
        return 2
    plan = paper_pose(model, world.face, environment)
    initial = None if plan.q is None else plan.q[None]
    paper_score = None if plan.q is None else float(O.score_pose(model, jnp.asarray(plan.q, jnp.float32), scene,
                                                                 objective=args.objective))
    print(f"paper's IK pose: {plan.status}" + (f", predicted {paper_score:.2f} dB" if paper_score is not None
                                                 else f" ({plan.reason})"), flush=True)
    config = O.OptimiseConfig(starts=args.starts, steps=args.steps, face_in_view_deg=args.face_in_view, seed=args.seed,
                              objective=args.objective)
    print(f"optimising {args.starts} starts x {args.steps} steps ...", flush=True)
    start = time.perf_counter()
    result = O.optimise_pose(model, scene, environment, initial, config=config)
    seconds = time.perf_counter() - start
    print(f"done in {seconds:.1f} s (with compilation); {int(result.safe.sum())} of {args.starts} starts ended safe")
    _plot(args.out.with_suffix(".png"), result, paper_score)
    if result.q is None:
        print(f"{PROG}: no start ended in a safe pose; nothing written. Try more --starts or check the scene.")
        return 1
    A.save_pose_file(args.out, result.q, score_db=result.score, paper_pose_score_db=paper_score,
                     chosen_by="armear optimise-pose", objective=args.objective, talker_face_m=list(world.face),
                     noises=[{"position_m": list(n.position), "kind": n.kind} for n in world.scene.noises],
                     snr_db=args.snr, room_m=list(args.room), rt60_s=args.rt60, safety=result.report.minimum)
    gain = "" if paper_score is None else f" ({result.score - paper_score:+.2f} dB on the paper's pose)"
    print(f"optimised pose (deg) {np.rad2deg(result.q).round(2).tolist()}: predicted {result.score:.2f} dB{gain}")
    print(f"wrote {args.out} and {args.out.with_suffix('.png')}")
    return 0


def _plot(path: Path, result, paper_score) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 4))
    for s in range(result.trace.shape[1]):
        ax.plot(result.trace[:, s], lw=1.5 if s == result.start else 0.8, alpha=1.0 if s == result.start else 0.5,
                color="tab:blue" if result.safe[s] else "tab:red")
    if paper_score is not None:
        ax.axhline(paper_score, color="k", ls="--", lw=1, label="paper's IK pose")
        ax.legend(fontsize=8)
    ax.set(xlabel="Adam step", ylabel="predicted MVDR output SINR (dB)",
           title="pose optimisation: each start (blue ended safe, red not; bold the chosen one)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
