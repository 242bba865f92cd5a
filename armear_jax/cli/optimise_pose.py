"""`armear optimise-pose`: search for the arm pose that the MVDR at mic 16 serves best, then check the
candidates by rendering, and write the winner; safe or nothing.

By default the search maximises the expected SDR (``--objective expected``, `pose_optimisation.expected_sdr`)
by multi-start gradient ascent through MJX kinematics and the room model, and ``--select N`` (default 24)
then renders the paper's IK pose, every start's end and N random safe neighbours of the paper's pose and the
optimum on the rendered SI-SDR (`pose_optimisation.select_pose`: 1.5 s of validation speech, a noise
realisation the scene does not name, ``--realisations`` late-reverberation draws) and keeps the best. No
closed-form objective ranks held-out poses as the rendered SI-SDR does; the rendered check does
(`studies/pose_optimisation/README.md`), and since the paper's pose is a candidate the written pose loses to
it only by the check's own sampling error. ``--objective sinr|sdr`` searches on a fast proxy instead;
``--select 0`` writes the search's pose unchecked. ``--refine N`` then takes the paper's pose and the chosen
one N Adam steps further on the rendered objective (1 s of a shipped training sentence) and keeps the best.

Writes a pose file (``{"q_deg", "q_rad", "score_db", "talker_face_m", ...}``, the one format of
`armear_jax.arm.poses`) that `armear deploy`, `score-pose`, `enhance --pose`, `localize --pose` and
`show-pose --pose` read, and a picture of the optimisation traces next to it.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from armear_jax.cli._scene import add_scene_arguments, expected_scene, paper_pose, scene_from_arguments

PROG = "armear optimise-pose"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scene_arguments(parser)
    parser.add_argument("--starts", type=int, default=None,
                        help="parallel starts, the paper's pose first (default 8 for expected, 16 for the proxies)")
    parser.add_argument("--steps", type=int, default=None, help="Adam steps (default 60 for expected, 200 for the "
                        "proxies)")
    parser.add_argument("--face-in-view", type=float, default=None, metavar="DEG",
                        help="keep the face within DEG of the wrist camera's axis")
    parser.add_argument("--objective", choices=("sinr", "sdr", "expected"), default="expected",
                        help="what the search maximises: expected (default): the MVDR's expected SDR at mic 16 with "
                             "the renderer's images and tail and the STFT window (about 40 s on a 2-core CPU); sinr: "
                             "narrow-band output SINR (fast); sdr: distortion-aware SDR proxy at mic 16")
    parser.add_argument("--select", type=int, default=None, metavar="N",
                        help="then choose among the paper's pose, every start's end and N random safe neighbours by "
                             "the rendered SI-SDR (default 24, about 1 s a candidate on a 2-core CPU; 0: off)")
    parser.add_argument("--refine", type=int, default=0, metavar="N",
                        help="then N Adam steps on the rendered SI-SDR from the paper's and the proxy's pose "
                             "(about 1.5 s a step on a 2-core CPU; default 0: off)")
    parser.add_argument("--realisations", type=int, default=None, metavar="R",
                        help="late-reverberation realisations the rendered SI-SDR averages (default 4)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("armear_out/pose.json"),
                        help='pose file to write (JSON {"q_deg", "q_rad", ...}; default armear_out/pose.json)')


def run(args: argparse.Namespace) -> int:
    import jax.numpy as jnp

    from armear_jax import arm as A
    from armear_jax import pose_optimisation as O

    defaults = O.EXPECTED_CONFIG if args.objective == "expected" else O.OptimiseConfig()
    args.starts = defaults.starts if args.starts is None else args.starts
    args.steps = defaults.steps if args.steps is None else args.steps
    args.select = O.SEARCH_PERTURBATIONS if args.select is None else args.select
    args.realisations = O.SELECTION_DRAWS if args.realisations is None else args.realisations
    if args.starts < 1 or args.steps < 1 or args.refine < 0 or args.select < 0 or args.realisations < 1:
        print(f"{PROG}: --starts, --steps and --realisations must be at least 1, --refine and --select at least 0; "
              f"got {args.starts}, {args.steps}, {args.realisations}, {args.refine} and {args.select}.")
        return 2
    try:
        world, scene, model, environment = scene_from_arguments(args)
        if args.objective == "expected":
            scene = expected_scene(world, args)
    except ValueError as error:
        print(f"{PROG}: {error}")
        return 2
    plan = paper_pose(model, world.face, environment)
    initial = None if plan.q is None else plan.q[None]
    paper_score = None if plan.q is None else float(O.score_pose(model, jnp.asarray(plan.q, jnp.float32), scene,
                                                                 objective=args.objective))
    print(f"paper's IK pose: {plan.status}" + (f", predicted {paper_score:.2f} dB" if paper_score is not None
                                                 else f" ({plan.reason})"), flush=True)
    config = dataclasses.replace(defaults, starts=args.starts, steps=args.steps, face_in_view_deg=args.face_in_view,
                                 seed=args.seed, objective=args.objective)
    print(f"optimising {args.starts} starts x {args.steps} steps ...", flush=True)
    start = time.perf_counter()
    if args.select:
        result, chosen = _search_and_select(args, world, model, environment, scene, initial, config)
    else:
        result, chosen = O.optimise_pose(model, scene, environment, initial, config=config), None
    seconds = time.perf_counter() - start
    _plot(args.out.with_suffix(".png"), result, paper_score)
    print(f"done in {seconds:.1f} s (with compilation); {int(result.safe.sum())} of {args.starts} starts ended safe")
    objective = args.objective
    if chosen is not None:
        paper = None if initial is None or not chosen.safe[0] else float(chosen.scores[0])
        versus = "" if paper is None else f", the paper's pose {paper:.2f} dB"
        print(f"selected the {chosen.labels[chosen.index]} pose among {int(chosen.safe.sum())} safe candidates: "
              f"rendered SI-SDR {chosen.score:.2f} dB{versus}")
        result, paper_score = result._replace(q=chosen.q, score=chosen.score, report=chosen.report), paper
        objective = f"{args.objective}+selected"
    if result.q is None:
        print(f"{PROG}: no start ended in a safe pose; nothing written. Try more --starts or check the scene.")
        return 1
    refined = _refine(args, world, model, environment, plan, result) if args.refine else None
    if refined is not None:
        result, paper_score = refined
        objective = f"{objective}+rendered"
    A.save_pose_file(args.out, result.q, score_db=result.score, paper_pose_score_db=paper_score,
                     chosen_by="armear optimise-pose", objective=objective, talker_face_m=list(world.face),
                     noises=[{"position_m": list(n.position), "kind": n.kind} for n in world.scene.noises],
                     snr_db=args.snr, room_m=list(args.room), rt60_s=args.rt60, safety=result.report.minimum)
    gain = "" if paper_score is None else f" ({result.score - paper_score:+.2f} dB on the paper's pose)"
    print(f"optimised pose (deg) {np.rad2deg(result.q).round(2).tolist()}: predicted {result.score:.2f} dB{gain}")
    print(f"wrote {args.out} and {args.out.with_suffix('.png')}")
    return 0


def _search_and_select(args, world, model, environment, scene, initial, config):
    """`search_pose`: the search's `OptimisedPose` and the `SelectedPose` (None when no candidate is safe)."""
    from armear_jax import pose_optimisation as O
    from armear_jax.room.realism import realism_preset

    rendered = O.pose_scene(world.scene, directivity=True, realism=realism_preset(args.realism))
    objective = O.selection_objective(world.scene, rendered, realisations=args.realisations, seed=args.seed)
    chosen, search = O.search_pose(model, scene, objective, environment, initial, config=config,
                                   perturbations=args.select, seed=args.seed)
    return search, None if chosen.q is None else chosen


def _refine(args, world, model, environment, plan, proxy):
    """`args.refine` Adam steps on `rendered_si_sdr` from the paper's pose and the proxy's: the refined result
    and the paper pose's rendered SI-SDR (dB), or None when no refined pose passes the safety checks."""
    import jax
    import jax.numpy as jnp

    from armear_jax import datasets as D
    from armear_jax import pose_optimisation as O

    speech = np.concatenate([u.load() for u in D.embedded_speech("train")[:2]])
    from armear_jax.room.realism import realism_preset

    realism = realism_preset(args.realism)
    rendered = O.rendered_objective(world.scene, O.pose_scene(world.scene, directivity=True, realism=realism),
                                    speech, seconds=1.0,
                                    order=world.scene.order, seed=args.seed + 10_000, realisations=args.realisations)
    starts = np.stack([proxy.q] if plan.q is None else [plan.q, proxy.q])
    print(f"refining {len(starts)} poses x {args.refine} steps on the rendered SI-SDR "
          f"({args.realisations} realisations) ...", flush=True)
    start = time.perf_counter()
    config = O.OptimiseConfig(starts=len(starts), steps=args.refine, learning_rate=0.02, objective="rendered",
                              face_in_view_deg=args.face_in_view)
    result = O.optimise_pose(model, rendered, environment, starts, config=config)
    paper = None if plan.q is None else float(jax.jit(lambda q: O.rendered_si_sdr(model, q, rendered))(
        jnp.asarray(plan.q, jnp.float32)))
    print(f"done in {time.perf_counter() - start:.1f} s; rendered SI-SDR {result.score:.2f} dB"
          + ("" if paper is None else f", the paper's pose {paper:.2f} dB"))
    if result.q is None:
        print("no refined pose passed the safety checks; keeping the proxy's pose")
        return None
    return result, paper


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
    ax.set(xlabel="Adam step", ylabel="objective (dB)",
           title="pose optimisation: each start (blue ended safe, red not; bold the chosen one)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
