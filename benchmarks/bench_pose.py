"""Benchmark pose optimisation: gradient (ours) against a gradient-free user's peer, in one run.

    python -m benchmarks.bench_pose [--json benchmarks/results/pose_cpu.json]   # rows as `benchmarks.record`

Scene: the paper's overall setting (talker 1.5 m at 60°, drill noise 2 m at 250°, 0 dB on sub-array A).
Ours: `optimise_pose`, 16 starts x 200 Adam steps through MJX kinematics and the room model with
`jax.grad`, vmapped (compile time apart). Peer: SciPy's L-BFGS-B on the same jitted score with
finite-difference gradients and the same penalties, one start at a time (what a user without
autodiff would run), from the same 16 starts. Prints time, best safe score, and the ratio, for the
expected-SDR objective (the default; its own search, `EXPECTED_CONFIG`: 8 starts x 60 steps), the SINR proxy
and the distortion-aware SDR proxy (`objective="sdr"`), each with its time per pose scored. For the rendered objective
(`rendered_si_sdr`), one `jax.grad` gradient against central finite differences, and the study's refinement.
For the default search (`search_pose`: the expected-SDR search, then the rendered check of every candidate),
its two stages, the check batched (`select_pose`, 8 poses per call) against the same jitted SI-SDR called
one candidate at a time.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks.bench_core import machine
from benchmarks.record import row, write_results


def _setting():
    """The benchmark's world, arm model, safety environment and the paper's IK pose ``[7]``."""
    from armear_jax import arm as A
    from armear_jax import simulation as S

    world = S.make_world(60.0, 250.0, "drill", 0.0)
    model = A.build_arm()
    environment = A.Environment(talker=world.face, room_min=world.environment.room_min,
                                room_max=world.environment.room_max)
    look = A.named_pose("face_detection").copy()
    look[0] = -np.deg2rad(60.0)
    return world, model, environment, A.listening_pose(model, np.asarray(world.face), look, environment).q


def bench(objective: str) -> list[dict]:
    import jax
    import jax.numpy as jnp
    from scipy.optimize import minimize

    from armear_jax import arm as A
    from armear_jax import pose_optimisation as O

    world, model, environment, paper = _setting()
    if objective == "expected":  # the default objective: its scene (the renderer's order, the whole band) and search
        scene = O.pose_scene(world.scene, directivity=True, order=O.EXPECTED_ORDER, freqs=O.EXPECTED_BINS)
        config = O.EXPECTED_CONFIG
    else:
        scene = O.pose_scene(world.scene)
        config = O.OptimiseConfig(starts=16, steps=200, objective=objective)
    starts_n, steps_n = config.starts, config.steps
    start = time.perf_counter()
    O.optimise_pose(model, scene, environment, paper[None], config=config)
    compile_s = time.perf_counter() - start
    runs = []
    for _ in range(3):
        start = time.perf_counter()
        result = O.optimise_pose(model, scene, environment, paper[None], config=config)
        runs.append(time.perf_counter() - start)
    ours = float(np.median(runs))
    paper_score = float(O.score_pose(model, jnp.asarray(paper, jnp.float32), scene, objective=objective))

    margins = A.Margins()
    penalty = jax.jit(lambda q: O._penalty(model, q, environment, margins, config.slack, None))
    score = jax.jit(lambda q: O.score_pose(model, q, scene, objective=objective))
    lower, upper = A.joint_limits()
    bounds = [(lo + 0.04, hi - 0.04) if np.isfinite(lo) else (None, None) for lo, hi in zip(lower, upper)]
    loss = lambda q: float(-score(jnp.asarray(q, jnp.float32)) + config.penalty_weight  # noqa: E731
                           * penalty(jnp.asarray(q, jnp.float32)))
    rng = np.random.default_rng(config.seed)
    starts = np.concatenate([paper[None], rng.uniform(np.where(np.isfinite(lower), lower, -np.pi),
                                                      np.where(np.isfinite(upper), upper, np.pi), (starts_n - 1, 7))])
    loss(starts[0])
    start = time.perf_counter()
    best = -np.inf
    evaluations = 0
    for q0 in starts:
        q0 = np.clip(q0, [b[0] if b[0] is not None else -np.inf for b in bounds],
                     [b[1] if b[1] is not None else np.inf for b in bounds])
        found = minimize(loss, q0, method="L-BFGS-B", bounds=bounds, options={"maxiter": steps_n})
        evaluations += found.nfev
        if A.check_pose(model, found.x, environment).ok:
            best = max(best, float(score(jnp.asarray(found.x, jnp.float32))))
    peer = time.perf_counter() - start
    print(f"\nobjective: {objective}")
    print("| method | time | best safe score | function evaluations |")
    print("|---|---|---|---|")
    print(f"| the paper's IK pose (heuristic) | - | {paper_score:.2f} dB | - |")
    print(f"| ours: optimise_pose, {starts_n} starts x {steps_n} Adam steps, jax.grad + vmap | {ours:.2f} s (compile "
          f"{compile_s - ours:.1f} s) | {result.score:.2f} dB | {starts_n * steps_n} gradients |")
    print(f"| peer: SciPy L-BFGS-B, finite differences, {starts_n} starts in a loop | {peer:.2f} s | {best:.2f} dB | "
          f"{evaluations} |")
    print(f"\nratio (peer time / ours): {peer / ours:.1f}x; target: ours within 5 s on the 2-core CPU after compilation")
    measured = (f"objective {objective}, the paper's overall setting; {starts_n} starts [{starts_n}, 7], best safe pose; "
                f"ours {steps_n} Adam steps per start (median of 3 runs), the peer L-BFGS-B (maxiter {steps_n}) one "
                "start after another")
    return [row(f"optimise one pose, {objective}", measured, ours, peer, "SciPy L-BFGS-B, finite differences",
                table="pose", objective=objective, compile_s=compile_s - ours, paper_score_db=paper_score,
                ours_score_db=float(result.score), peer_score_db=best, ours_gradients=16 * 200,
                peer_evaluations=int(evaluations), ours_starts=starts_n, ours_steps=steps_n,
                score_ms_per_pose=_score_time(model, scene, objective))]


def _score_time(model, scene, objective: str, poses: int = 16) -> float:
    """Milliseconds per pose of the objective's value, `poses` poses in one jitted batch (median of 5)."""
    import jax

    from armear_jax import arm as A
    from armear_jax import pose_optimisation as O

    lower, upper = A.joint_limits()
    qs = np.random.default_rng(1).uniform(np.where(np.isfinite(lower), lower, -np.pi),
                                          np.where(np.isfinite(upper), upper, np.pi), (poses, 7))
    jax.block_until_ready(O.score_poses(model, qs, scene, objective))
    runs = []
    for _ in range(5):
        start = time.perf_counter()
        jax.block_until_ready(O.score_poses(model, qs, scene, objective))
        runs.append(time.perf_counter() - start)
    return float(np.median(runs)) / poses * 1e3


def bench_rendered(realisations: int = 2, steps: int = 12) -> list[dict]:
    """The rendered objective: one gradient by `jax.grad` against central finite differences (14 more
    evaluations of the same jitted objective, what a user without autodiff needs), and the refinement the
    study runs (the paper's pose and two more starts x `steps` Adam steps)."""
    import jax
    import jax.numpy as jnp

    from armear_jax import arm as A
    from armear_jax import datasets as D
    from armear_jax import pose_optimisation as O

    world, model, environment, paper = _setting()
    speech = np.concatenate([u.load() for u in D.embedded_speech("train")[:2]])
    objective = O.rendered_objective(world.scene, O.pose_scene(world.scene, directivity=True), speech, seconds=1.0,
                                     realisations=realisations, seed=10_000)
    value = jax.jit(lambda q: O.rendered_si_sdr(model, q, objective))
    grad = jax.jit(jax.grad(lambda q: O.rendered_si_sdr(model, q, objective)))
    q = jnp.asarray(paper, jnp.float32)
    jax.block_until_ready((value(q), grad(q)))

    def timed(f, repeats=3):
        runs = []
        for _ in range(repeats):
            start = time.perf_counter()
            f()
            runs.append(time.perf_counter() - start)
        return float(np.median(runs))

    ours = timed(lambda: jax.block_until_ready(grad(q)))
    steps_fd = [jnp.zeros(7).at[i].set(h) for i in range(7) for h in (1e-3, -1e-3)]
    peer = timed(lambda: [jax.block_until_ready(value(q + e)) for e in steps_fd])
    starts = np.stack([paper, A.named_pose("stat_1"), A.named_pose("stat_3")])
    config = O.OptimiseConfig(starts=3, steps=steps, learning_rate=0.02, objective="rendered")
    start = time.perf_counter()
    O.optimise_pose(model, objective, environment, starts, config=config)
    first = time.perf_counter() - start
    start = time.perf_counter()
    result = O.optimise_pose(model, objective, environment, starts, config=config)
    refine = time.perf_counter() - start
    held_out = O.rendered_objective(world.scene, objective.scene, speech, seconds=1.0, realisations=realisations,
                                    seed=20_000)  # other draws of the tail: does the refinement's gain carry over?
    on_held_out = jax.jit(jax.vmap(lambda q: O.rendered_si_sdr(model, q, held_out)))
    before, after = np.asarray(on_held_out(jnp.asarray(np.stack([starts[result.start], result.q]), jnp.float32)))
    print(f"\nobjective: rendered SI-SDR (1 s of speech, order 6 + the diffuse tail, {realisations} realisations)")
    print("| method | time |\n|---|---|")
    print(f"| ours: one gradient, jax.grad | {ours:.2f} s |")
    print(f"| peer: one gradient by central finite differences (14 evaluations) | {peer:.2f} s |")
    print(f"| ours: refinement, 3 starts x {steps} Adam steps (the study's) | {refine:.1f} s (compile "
          f"{first - refine:.1f} s); its objective {result.trace[0, result.start]:.2f} dB at the best start -> "
          f"{result.score:.2f} dB; on {realisations} held-out draws {before:.2f} -> {after:.2f} dB |")
    print(f"\nratio (finite differences / jax.grad): {peer / ours:.1f}x")
    measured = f"rendered SI-SDR of 1 s of speech, order 6 + the diffuse tail, {realisations} realisations; q [7]"
    return [row("one gradient of the rendered SI-SDR", measured, ours, peer,
                "central finite differences (14 evaluations of the same jitted objective)", table="rendered"),
            row(f"refinement, 3 starts x {steps} Adam steps (the study's)", measured, refine, table="rendered",
                compile_s=first - refine, objective_start_db=float(result.trace[0, result.start]),
                objective_end_db=float(result.score), held_out_start_db=float(before),
                held_out_end_db=float(after))]


def bench_search() -> list[dict]:
    """`search_pose` as `armear optimise-pose` runs it: the search, then the rendered check of its candidates
    (`SELECTION_DRAWS` draws, `SELECTION_SECONDS` s), batched, against a loop over the candidates."""
    import dataclasses

    import jax
    import jax.numpy as jnp

    from armear_jax import pose_optimisation as O

    world, model, environment, paper = _setting()
    scene = O.pose_scene(world.scene, directivity=True, order=O.EXPECTED_ORDER, freqs=O.EXPECTED_BINS)
    objective = O.selection_objective(world.scene, O.pose_scene(world.scene, directivity=True))
    O.search_pose(model, scene, objective, environment, paper[None])  # compile both stages
    start = time.perf_counter()
    chosen, search = O.search_pose(model, scene, objective, environment, paper[None])
    total = time.perf_counter() - start
    safe = chosen.candidates[chosen.safe]
    start = time.perf_counter()
    O.select_pose(model, safe, objective, environment)
    ours = time.perf_counter() - start
    single = jax.jit(lambda q: O.rendered_si_sdr(model, q, objective))
    jax.block_until_ready(single(jnp.asarray(safe[0], jnp.float32)))
    start = time.perf_counter()
    for q in safe:
        jax.block_until_ready(single(jnp.asarray(q, jnp.float32)))
    peer = time.perf_counter() - start
    draws = int(objective.keys.shape[0])
    print(f"\nsearch_pose (the default): {len(safe)} safe candidates x {draws} draws of {O.SELECTION_SECONDS} s")
    print("| stage | time |\n|---|---|")
    print(f"| whole search_pose (search + check), compiled | {total:.1f} s |")
    print(f"| ours: the rendered check, select_pose, 8 poses per call | {ours:.1f} s "
          f"({ours / len(safe) / draws * 1e3:.0f} ms per pose and draw) |")
    print(f"| peer: the same jitted SI-SDR, one candidate at a time | {peer:.1f} s |")
    print(f"\nratio (loop / batched): {peer / ours:.2f}x; the chosen pose ({chosen.labels[chosen.index]}) "
          f"{chosen.score:.2f} dB, the paper's {chosen.scores[0]:.2f} dB")
    measured = (f"the paper's overall setting; {len(safe)} candidates [{len(safe)}, 7], rendered SI-SDR of "
                f"{O.SELECTION_SECONDS} s over {draws} draws")
    return [row("check the candidates by rendering (select_pose)", measured, ours, peer,
                "the same jitted SI-SDR, one candidate at a time", table="search", search_pose_s=total,
                candidates=len(safe), draws=draws, ms_per_pose_draw=ours / len(safe) / draws * 1e3,
                chosen=chosen.labels[chosen.index], chosen_db=chosen.score, paper_db=float(chosen.scores[0]),
                config=str(dataclasses.asdict(O.EXPECTED_CONFIG)))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None, help="write the results to this JSON file")
    parser.add_argument("--objectives", nargs="+", default=["expected", "sinr", "sdr"],
                        help="objectives to time (default all three)")
    parser.add_argument("--no-rendered", action="store_true", help="skip the rendered objective's rows")
    parser.add_argument("--no-search", action="store_true", help="skip the default search's rows (search_pose)")
    args = parser.parse_args()
    print(f"machine: {machine()}", flush=True)
    rows = [r for objective in args.objectives for r in bench(objective)]
    if not args.no_search:
        rows += bench_search()
    if not args.no_rendered:
        rows += bench_rendered()
    if args.json:
        write_results(args.json, "pose", rows)


if __name__ == "__main__":
    main()
