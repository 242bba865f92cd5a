"""Benchmark the cost of the `lab` realism preset against `ideal` in the simulator, in one run.

    python -m benchmarks.bench_realism              # this machine, median of 5 runs per row
    python -m benchmarks.bench_realism --repeat 10 --json benchmarks/results/realism_cpu.json

Scene: the paper's 5 x 5 x 2.75 m room, RT60 0.4 s, the arm's base at its centre; the arm in pose Stat. 1 with
its 16 mics; a loudspeaker talker 1.5 m away at 135°, 0.8 m high, facing the base (the same pattern on both
sides: what `lab` adds here is the links' scattering, `room.scattering`, first-order images as in the preset).
Rows, each jitted, one warm-up call (its time, compile included, is reported as "first call"), then the
median of `--repeat` calls, all with `block_until_ready`:

1. RIRs, 16 mics x 0.45 s, image order 6 plus the stochastic tail: no scatterers vs the links' `Scatterers`.
2. Transfer functions at the STFT's 257 bins (`np.fft.rfftfreq(512, 1/16000)`), order 6: the same two.
3. The pose objective `score_pose(objective="sinr")` and its `jax.grad` over q ``[7]``: the scene of
   `pose_scene(world.scene)` against `pose_scene(world.scene, realism=LAB)` (`simulation.make_world(135, 300,
   "drill", 0)`).
4. `realism.capture` of a 3 s, 16-channel recording: IDEAL (the identity) against LAB (room tone, mic
   responses, self-noise, the converter). A ratio to an identity means nothing, so this row gives LAB's time
   against one lab RIR of row 1 instead.

Prints a Markdown table (row, ideal, lab, lab / ideal, first-call times) with the machine and the git commit;
`--json` writes the same figures.
"""

from __future__ import annotations

import argparse
import os
import subprocess

import numpy as np

from benchmarks.bench_core import machine, timed
from benchmarks.record import row as record_row
from benchmarks.record import write_results

FS = 16000
RIR_SECONDS = 0.45
ORDER = 6
CAPTURE_SECONDS = 3.0


def git_commit() -> str:
    """The checkout's commit, with "+dirty" when tracked files differ from it (read-only git calls)."""
    here = os.path.dirname(os.path.abspath(__file__))
    env = dict(os.environ, GIT_OPTIONAL_LOCKS="0")  # never take the index lock or rewrite the index
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, capture_output=True, text=True,
                                check=True, env=env).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, check=True, env=env).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", "--repeats", dest="repeat", type=int, default=5,
                        help="timed calls per row after the warm-up (the median is reported)")
    parser.add_argument("--json", default=None, help="write the results to this JSON file")
    args = parser.parse_args()

    import jax
    import jax.numpy as jnp

    from armear_jax import arm as A
    from armear_jax import pose_optimisation as O
    from armear_jax import room as R
    from armear_jax import simulation as S
    from armear_jax.room import realism as RL

    info = dict(machine=machine(), commit=git_commit(), repeat=args.repeat)
    print(f"machine: {info['machine']}\ncommit: {info['commit']}", flush=True)

    model = A.build_arm()
    q = jnp.asarray(A.named_pose("stat_1"), jnp.float32)
    frames = A.forward_kinematics(model, q)
    mics = jnp.asarray(frames.mic_positions, jnp.float32)  # [16, 3]
    links = R.arm_scatterers(model, frames, order=RL.LAB.scattering_order)
    room = R.shoebox((5.0, 5.0, 2.75), rt60=0.4)
    source_np = R.position_from_doa(135.0, 1.5, 0.8)
    source = jnp.asarray(source_np, jnp.float32)
    axis_np = -np.array([source_np[0], source_np[1], 0.0])
    axis = jnp.asarray(axis_np / np.linalg.norm(axis_np), jnp.float32)  # facing the base, as `scenes`
    key = jax.random.PRNGKey(0)
    rows = []  # (name, ideal_s, lab_s, first_ideal_s, first_lab_s, note)

    def row(name, ideal, lab, note=""):
        (first_i, t_i), (first_l, t_l) = ideal, lab
        rows.append((name, t_i, t_l, first_i, first_l, note))
        print(f"{name}: ideal {t_i * 1e3:.2f} ms, lab {t_l * 1e3:.2f} ms (first calls {first_i:.1f} s, "
              f"{first_l:.1f} s)", flush=True)

    # 1. RIRs, order 6 + tail.
    length = int(RIR_SECONDS * FS)

    @jax.jit
    def rir(room, source, mics, key, links):
        return R.room_impulse_response(room, source, mics, length, ORDER, tail=True, key=key, scattering=links,
                                       source_pattern=R.LOUDSPEAKER, source_axis=axis)

    rir_ideal = timed(lambda: rir(room, source, mics, key, None), args.repeat)
    rir_lab = timed(lambda: rir(room, source, mics, key, links), args.repeat)
    row(f"RIRs 16 mics x {RIR_SECONDS} s ({length} samples), order {ORDER} + tail", rir_ideal, rir_lab)

    # 2. Transfer functions at the STFT bins (concrete, so the factored path), order 6.
    freqs = np.fft.rfftfreq(512, 1.0 / FS)  # [257], DC included

    @jax.jit
    def atf(room, source, mics, links):
        return R.transfer_function(room, source, mics, freqs, ORDER, scattering=links,
                                   source_pattern=R.LOUDSPEAKER, source_axis=axis)

    atf_ideal = timed(lambda: atf(room, source, mics, None), args.repeat)
    atf_lab = timed(lambda: atf(room, source, mics, links), args.repeat)
    row(f"transfer functions [F={len(freqs)}, C=16], order {ORDER}", atf_ideal, atf_lab)

    # 3. The pose objective (SINR) and its gradient over q [7]; the scene is a jit argument, as in the studies.
    world = S.make_world(135.0, 300.0, "drill", 0.0)
    scene_ideal = O.pose_scene(world.scene)
    scene_lab = O.pose_scene(world.scene, realism=RL.LAB)
    score = jax.jit(lambda q, scene: O.score_pose(model, q, scene, objective="sinr"))
    grad = jax.jit(jax.grad(lambda q, scene: O.score_pose(model, q, scene, objective="sinr")))
    row("pose score (SINR), one pose", timed(lambda: score(q, scene_ideal), args.repeat),
        timed(lambda: score(q, scene_lab), args.repeat))
    row("pose score (SINR), jax.grad over q [7]", timed(lambda: grad(q, scene_ideal), args.repeat),
        timed(lambda: grad(q, scene_lab), args.repeat))

    # 4. The capture chain on a 3 s, 16-channel recording (pressure in Pa, about 60 dB SPL).
    n = int(CAPTURE_SECONDS * FS)
    k_s, k_n, k_c = jax.random.split(jax.random.PRNGKey(1), 3)
    speech = 0.02 * jax.random.normal(k_s, (16, n), jnp.float32)
    noise = 0.02 * jax.random.normal(k_n, (16, n), jnp.float32)
    device = R.ArmDevice(tuple(float(v) for v in A.named_pose("stat_1")))

    def capture_fn(realism):
        unit = R.device_unit(device, realism)
        return jax.jit(lambda key, speech, noise, mics: RL.capture(realism, unit, key, speech, noise, mics))

    cap_ideal, cap_lab = capture_fn(RL.IDEAL), capture_fn(RL.LAB)
    t_cap_ideal = timed(lambda: cap_ideal(k_c, speech, noise, mics), args.repeat)
    t_cap_lab = timed(lambda: cap_lab(k_c, speech, noise, mics), args.repeat)
    row(f"capture, 16 ch x {CAPTURE_SECONDS:g} s (IDEAL: the identity)", t_cap_ideal, t_cap_lab,
        note=f"LAB capture / one lab RIR of row 1: {t_cap_lab[1] / rir_lab[1]:.2f}x")

    print()
    print(f"**Machine: {info['machine']}**; commit {info['commit']}; median of {args.repeat} after a warm-up")
    print()
    print("| row | ideal | lab | lab / ideal | first call, ideal | first call, lab |")
    print("|---|---|---|---|---|---|")
    json_rows = []
    for name, t_i, t_l, first_i, first_l, note in rows:
        ratio = f"**{t_l / t_i:.2f}x**" if not note else f"- ({note})"
        print(f"| {name} | {t_i * 1e3:.2f} ms | {t_l * 1e3:.2f} ms | {ratio} | {first_i:.1f} s | {first_l:.1f} s |")
        entry = record_row(name, f"{name}; the paper's room, arm in Stat. 1, talker 1.5 m at 135 deg", t_l,
                           None if note else t_i, None if note else "the `ideal` preset", table="realism",
                           ideal_s=t_i, lab_s=t_l, first_call_ideal_s=first_i, first_call_lab_s=first_l)
        if note:
            entry.update(note=note, lab_rir_s=rir_lab[1], lab_over_lab_rir=t_l / rir_lab[1])
        json_rows.append(entry)
    print()
    print("First call: compile plus one run (the ideal and lab sides of rows 1-2 share one jitted function, "
          "recompiled for the scatterers; row 3's scenes differ in a static field, so each compiles its own).")
    if args.json:
        write_results(args.json, "realism", json_rows, repeat=args.repeat)


if __name__ == "__main__":
    main()
