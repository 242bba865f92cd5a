"""Benchmark the room model against pyroomacoustics' ShoeBox in one run.

    python -m benchmarks.bench_room               # this CPU
    python -m benchmarks.bench_room --batch 256   # adds a vmapped batch of scenes (the GPU figure)

Scene: 6 x 5 x 3 m, RT60 0.4 s (uniform absorption from our `shoebox`, given to both), 16
mics (the example array in the room), 2 sources. Equal work at equal image-source order:
RIRs of the length pyroomacoustics produces at that order. pyroomacoustics is timed as a
user runs it (build the room, image sources, RIRs); ours is jitted and vmapped over the two
sources, compile time reported apart. Also: our default (order 6 plus the stochastic tail,
0.45 s) against pyroomacoustics' full ISM for the same RT60 (its `inverse_sabine` order),
transfer functions at the STFT's 257 bins, and gradients with respect to mic positions.
"""

from __future__ import annotations

import argparse

import numpy as np

from benchmarks.bench_core import machine, timed
from benchmarks.record import row, write_results

SIZE = (6.0, 5.0, 3.0)
RT60 = 0.4
FS = 16000


def _scene():
    from armear_jax.synthetic import example_array

    mics = np.asarray(example_array(), float) + np.array([3.1, 2.4, 1.2])
    sources = np.array([[1.2, 3.9, 1.5], [4.8, 0.9, 1.1]])
    return mics, sources


def _pra(alpha, order, mics, sources):
    import pyroomacoustics as pra

    room = pra.ShoeBox(SIZE, fs=FS, materials=pra.Material(alpha), max_order=order, air_absorption=False)
    for s in sources:
        room.add_source(s)
    room.add_microphone_array(mics.T)
    room.compute_rir()
    return room.rir


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--batch", type=int, default=0, help="also time a vmapped batch of this many scenes")
    parser.add_argument("--json", default=None, help="write the results to this JSON file")
    args = parser.parse_args()

    import jax
    import jax.numpy as jnp
    import pyroomacoustics as pra

    from armear_jax import room as R

    print(f"machine: {machine()}", flush=True)
    mics_np, sources_np = _scene()
    room = R.shoebox(SIZE, rt60=RT60, corner=(0.0, 0.0, 0.0))
    alpha = float(room.absorption[0])
    mics, sources = jnp.asarray(mics_np, jnp.float32), jnp.asarray(sources_np, jnp.float32)
    json_rows = []

    def rir_fn(order, length, tail):
        def one(source, key):
            return R.room_impulse_response(room, source, mics, length, order, tail=tail, key=key)
        return jax.jit(jax.vmap(one))

    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    rows = []
    for order in (3, 6, 10, 17):
        _, t_pra = timed(lambda o=order: _pra(alpha, o, mics_np, sources_np), 3)
        length = max(len(r) for per_mic in _pra(alpha, order, mics_np, sources_np) for r in per_mic)
        fn = rir_fn(order, length, False)
        compile_s, t_ours = timed(lambda: fn(sources, keys), 5)
        rows.append((f"RIRs 16 mics x 2 sources, ISM order {order} ({length} samples)", t_pra, t_ours, compile_s))
        print(rows[-1], flush=True)

    _, full_order = pra.inverse_sabine(RT60, SIZE)
    _, t_full = timed(lambda: _pra(alpha, full_order, mics_np, sources_np), 1)
    default_length = int((0.05 + RT60) * FS)
    fn = rir_fn(6, default_length, True)
    compile_s, t_default = timed(lambda: fn(sources, keys), 5)
    rows.append((f"RIRs for RT60 {RT60} s: pyroomacoustics full ISM (order {full_order}) vs ours default "
                 f"(order 6 + tail, {default_length} samples)", t_full, t_default, compile_s))
    print(rows[-1], flush=True)

    freqs = jnp.asarray(np.fft.rfftfreq(512, 1.0 / FS)[1:], jnp.float32)

    def atf(m):
        return jax.vmap(lambda s: R.transfer_function(room, s, m, freqs, order=6))(sources)

    def atf_loss(m):
        h = atf(m)
        return jnp.sum(h.real**2 + h.imag**2)

    forward = jax.jit(atf)
    gradient = jax.jit(jax.grad(atf_loss))
    c_fwd, t_fwd = timed(lambda: forward(mics), 10)
    c_grad, t_grad = timed(lambda: gradient(mics), 10)
    length6 = max(len(r) for per_mic in _pra(alpha, 6, mics_np, sources_np) for r in per_mic)

    def pra_atf():
        rirs = _pra(alpha, 6, mics_np, sources_np)
        return [[np.fft.rfft(r, 512 * int(np.ceil(len(r) / 512))) for r in per_mic] for per_mic in rirs]

    _, t_pra_atf = timed(pra_atf, 3)
    rows.append(("transfer functions [F=256, C=16] x 2 sources, order 6 (pyroomacoustics: RIR + FFT)",
                 t_pra_atf, t_fwd, c_fwd))
    rir_loss = jax.jit(jax.grad(lambda m: jnp.sum(jax.vmap(
        lambda s: R.room_impulse_response(room, s, m, length6, 6))(sources) ** 2)))
    rir_fwd = rir_fn(6, length6, False)
    _, t_rir_fwd = timed(lambda: rir_fwd(sources, keys), 5)
    c_rgrad, t_rgrad = timed(lambda: rir_loss(mics), 5)
    grads = [("transfer functions, order 6", t_fwd, t_grad, c_grad),
             (f"RIRs, order 6 ({length6} samples)", t_rir_fwd, t_rgrad, c_rgrad)]

    batch_row = None
    if args.batch:
        rng = np.random.default_rng(0)
        batch_sources = jnp.asarray(rng.uniform([0.5, 0.5, 0.5], [5.5, 4.5, 2.5], (args.batch, 3)), jnp.float32)
        batch_keys = jax.random.split(jax.random.PRNGKey(1), args.batch)
        fn = rir_fn(6, default_length, True)
        compile_s, t_batch = timed(lambda: fn(batch_sources, batch_keys), 5)
        batch_row = (args.batch, t_batch, compile_s)

    print()
    print(f"**Machine: {machine()}**")
    print()
    print("| task | pyroomacoustics | ours | ratio | compile |")
    print("|---|---|---|---|---|")
    for name, theirs, ours, compile_s in rows:
        print(f"| {name} | {theirs * 1e3:.1f} ms | {ours * 1e3:.2f} ms | **{theirs / ours:.1f}x** | {compile_s:.1f} s |")
        measured = ("transfer functions [2, 256, 16] (2 sources, 256 non-DC bins, 16 mics)"
                    if name.startswith("transfer") else "RIRs [2, 16, L] (2 sources, 16 mics; L in the task)")
        json_rows.append(row(name, f"{measured}, room {SIZE} m, RT60 {RT60} s", ours, theirs,
                             "pyroomacoustics ShoeBox (room, image sources, RIRs)", table="room", compile_s=compile_s))
    print()
    print("| gradient w.r.t. the 16 mic positions | forward | gradient | gradient / forward | compile |")
    print("|---|---|---|---|---|")
    for name, fwd, grad, compile_s in grads:
        print(f"| {name} | {fwd * 1e3:.2f} ms | {grad * 1e3:.2f} ms | **{grad / fwd:.2f}x** | {compile_s:.1f} s |")
        json_rows.append(row(name, "gradient of the summed power w.r.t. the mic positions [16, 3] (ours) against "
                             "the forward pass (peer)", grad, fwd, "the forward pass", table="gradient",
                             compile_s=compile_s))
    if batch_row:
        b, t, c = batch_row
        print()
        print(f"batch of {b} scenes (16 mics, order 6 + tail, {default_length} samples): {t * 1e3:.1f} ms, "
              f"{b / t:.0f} scenes/s (compile {c:.1f} s)")
        json_rows.append(row(f"batch of {b} scenes", f"RIRs [{b}, 16, {default_length}] (16 mics, order 6 + tail), "
                             "vmapped", t, table="batch", scenes=b, scenes_per_s=b / t, compile_s=c))
    if args.json:
        write_results(args.json, "room", json_rows)


if __name__ == "__main__":
    main()
