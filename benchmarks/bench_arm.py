"""Benchmark arm kinematics and IK against their peers in one run.

    python -m benchmarks.bench_arm [--json benchmarks/results/arm_cpu.json]   # rows as `benchmarks.record`

Forward kinematics of 256 poses (mic positions and tool frames): our chain backend and our
MJX backend (jitted, vmapped), C MuJoCo's `mj_kinematics` in a Python loop, and
pytorch-kinematics on the official URDF (batched). IK: `solve_ik` on random reachable
targets (8 starts, 80 LM steps), median time and success rate. Compile time excluded, reported.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from benchmarks.bench_core import machine, timed

URDF = os.path.join(os.path.dirname(__file__), "..", "tests", "data", "gen3", "GEN3-7DOF-VISION_ARM_URDF_V12.urdf")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None, help="write the results to this JSON file")
    args = parser.parse_args()

    import jax
    import jax.numpy as jnp
    import mujoco

    from armear_jax import arm as A

    print(f"machine: {machine()}", flush=True)
    model = A.build_arm()
    rng = np.random.default_rng(0)
    lower, upper = A.joint_limits()
    lower, upper = np.where(np.isfinite(lower), lower, -np.pi), np.where(np.isfinite(upper), upper, np.pi)
    qs = rng.uniform(lower, upper, (256, 7))
    rows = []
    for backend in ("chain", "mjx"):
        fk = jax.jit(jax.vmap(lambda q, b=backend: A.forward_kinematics(model, q, b).mic_positions))
        compile_s, t = timed(lambda fk=fk: fk(jnp.asarray(qs, jnp.float32)), 5)
        rows.append((f"ours, {backend} backend (jit + vmap)", t, compile_s))
    data = mujoco.MjData(model.mj_model)

    def c_loop():
        for q in qs:
            data.qpos[:] = q
            mujoco.mj_kinematics(model.mj_model, data)
        return data.site_xpos

    _, t_c = timed(c_loop, 5)
    rows.append(("C MuJoCo mj_kinematics, Python loop", t_c, 0.0))
    try:
        import pytorch_kinematics as pk
        import torch

        with open(URDF, "rb") as f:
            chain = pk.build_chain_from_urdf(f.read())
        q_torch = torch.as_tensor(qs, dtype=torch.float32)
        _, t_pk = timed(lambda: chain.forward_kinematics(q_torch), 5)
        rows.append(("pytorch-kinematics on the official URDF (batched)", t_pk, 0.0))
    except ImportError as error:
        print(f"  pytorch-kinematics skipped: {error}")
    base = rows[0][1]
    print("\n| forward kinematics, 256 poses | time | vs ours (chain) | compile |\n|---|---|---|---|")
    for name, t, c in rows:
        print(f"| {name} | {t * 1e3:.2f} ms | {t / base:.1f}x | {c:.1f} s |")

    solve = jax.jit(lambda target, starts: A.solve_ik(model, target, starts, iterations=80))
    times, successes = [], 0
    for q_true in qs[:50]:
        frames = A.forward_kinematics(model, jnp.asarray(q_true, jnp.float32))
        target = A.IkTarget(frames.end_effector_position, frames.end_effector_rotation)
        starts = jnp.asarray(np.concatenate([(q_true + rng.normal(0, 0.3, 7))[None], rng.uniform(lower, upper, (7, 7))]),
                             jnp.float32)
        jax.block_until_ready(solve(target, starts))
        start = time.perf_counter()
        result = jax.block_until_ready(solve(target, starts))
        times.append(time.perf_counter() - start)
        successes += int(result.status) == A.IkStatus.SUCCESS
    print(f"\n| IK, 50 random reachable targets, 8 starts x 80 LM steps | median {np.median(times) * 1e3:.1f} ms | "
          f"max {np.max(times) * 1e3:.1f} ms | success {successes}/50 (< 1 mm, < 1 deg) |")
    if args.json:
        from benchmarks.record import row, write_results

        measured = "256 random joint vectors [256, 7] -> mic positions [256, 16, 3] (float32)"
        json_rows = [row(name, measured, base, t, name, table="fk", ours_compile_s=rows[0][2], peer_compile_s=c)
                     for name, t, c in rows[1:]]
        json_rows.append(row("IK, 50 random reachable targets, 8 starts x 80 LM steps", "targets: end-effector "
                             "position [3] and rotation [3, 3]; starts [8, 7]", float(np.median(times)), table="ik",
                             max_s=float(np.max(times)), successes=successes, targets=50,
                             success="< 1 mm and < 1 deg"))
        write_results(args.json, "arm", json_rows, ours="ours, chain backend (jit + vmap)")


if __name__ == "__main__":
    main()
