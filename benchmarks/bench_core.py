"""Benchmark the core array processing against its peers in one run.

Over 350 lines because each row runs ours and its peer in the same command (the rule for every
benchmark), and each peer needs its own set-up.

    python -m benchmarks.bench_core            # CPU table: SRP-PHAT vs pyroomacoustics, MVDR vs NumPy, GEV, MWF
                                               # and GEVD-MUSIC vs their SciPy loops
    python -m benchmarks.bench_core --batch 256  # adds mixtures/s for a vmapped batch (run on the GPU machine)

Compile time is excluded from the timed figures and reported separately. Each figure is
the median of `--repeats` runs after one warm-up; the peers run in the same process on the
same inputs and the same grids. Results print as a Markdown table and go to `--json`.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np


def machine() -> str:
    import jax

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    devices = ", ".join(sorted({d.device_kind for d in jax.devices()}))
    return f"{cpu}, {os.cpu_count()} cores; jax {jax.__version__} on {jax.default_backend()} ({devices})"


def write_json(path: str, results: dict) -> None:
    """`results` as JSON at `path`, atomically (a temporary file, then a rename)."""
    import json
    import os

    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(results, f, indent=2)
    os.replace(tmp, path)


def timed(fn, repeats: int) -> tuple[float, float]:
    """(compile-and-first-run seconds, median seconds of `repeats` later runs)."""
    import jax

    start = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - start
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - start)
    return first, statistics.median(times)


def scene(seconds: float = 3.0, seed: int = 0):
    import jax
    import jax.numpy as jnp

    import armear_jax as aj

    n = int(seconds * aj.SAMPLE_RATE)
    mics = aj.example_array()
    key_s, key_n, key_w = jax.random.split(jax.random.PRNGKey(seed), 3)
    speech = aj.point_source(aj.speech_like(key_s, n), mics, jnp.array([1.0, 1.1, 1.2]))
    noise = aj.point_source(jax.random.normal(key_n, (n,)), mics, jnp.array([-1.6, 0.9, 0.8]))
    noise = noise + 0.01 * jax.random.normal(key_w, (16, n))
    spec_x, spec_b = aj.stft(speech), aj.stft(noise)
    return mics, speech + noise, aj.ideal_ratio_mask(spec_x, spec_b)


def numpy_mvdr(mixture: np.ndarray, masks: np.ndarray, reference: int = 15, loading: float = 1e-4) -> np.ndarray:
    """The NumPy/SciPy peer: the same chain, vectorised (batched BLAS and LAPACK), no loops."""
    import scipy.signal

    window = scipy.signal.get_window("hann", 512) ** 0.5
    _, _, spec = scipy.signal.stft(mixture, nperseg=512, noverlap=384, window=window)  # [C, F, T]
    spec_f = np.swapaxes(spec, 0, 1)  # [F, C, T]
    m = np.swapaxes(masks, 0, 1)
    speech, noise = m * spec_f, (1 - m) * spec_f
    phi_xx = speech @ np.conj(np.swapaxes(speech, 1, 2))
    phi_bb = noise @ np.conj(np.swapaxes(noise, 1, 2))
    c = phi_bb.shape[-1]
    load = loading * np.trace(phi_bb, axis1=1, axis2=2).real / c + 1e-12
    numerator = np.linalg.solve(phi_bb + load[:, None, None] * np.eye(c), phi_xx)
    w = numerator[:, :, reference] / np.trace(numerator, axis1=1, axis2=2)[:, None]
    out = np.einsum("fc,fct->ft", np.conj(w), spec_f, optimize=True)
    _, z = scipy.signal.istft(out, nperseg=512, noverlap=384, window=window)
    return z[: mixture.shape[-1]]


def bench_srp(mics, mixture, masks, repeats: int) -> list[dict]:
    import jax
    import jax.numpy as jnp
    import pyroomacoustics as pra

    import armear_jax as aj

    spec = aj.stft(mixture)
    spec_np = np.asarray(spec)
    rows = []
    for label, channels in [("16 mics", slice(0, 16)), ("A+B (8 mics)", slice(0, 8))]:
        positions = np.asarray(mics[channels], np.float64)
        for grid_label in ["ring 360", "sphere"]:
            if grid_label == "ring 360":
                doa = pra.doa.algorithms["SRP"](positions.T, 16000, 512, c=343.0, num_src=1,
                                                azimuth=np.deg2rad(np.arange(360.0)))
                grid = aj.azimuth_ring(360)
            else:
                doa = pra.doa.algorithms["SRP"](positions.T, 16000, 512, c=343.0, num_src=1, dim=3, n_grid=2562)
                grid = jnp.asarray(doa.grid.cartesian.T, jnp.float32)
                grid_label = f"sphere {grid.shape[0]}"
            weights = aj.srp_weights(jnp.asarray(positions, jnp.float32), grid)
            sub = spec[channels]
            bins = np.arange(1, 257)
            _, t_pra = timed(lambda: doa.locate_sources(spec_np[channels], freq_bins=bins), max(1, repeats // 2))
            sample = 16  # pyroomacoustics' map of one frame = locate_sources on that frame alone

            def pra_frames():
                for t in range(sample):
                    doa.locate_sources(spec_np[channels][:, :, t : t + 1], freq_bins=bins)

            _, t_pra_frames = timed(pra_frames, 1)
            t_pra_map = t_pra_frames * spec_np.shape[-1] / sample
            integrated = jax.jit(aj.srp_phat_integrated)
            compile_int, t_int = timed(lambda: integrated(sub, weights), repeats)
            per_frame = jax.jit(aj.srp_phat_map)
            compile_map, t_map = timed(lambda: per_frame(sub, weights), max(1, repeats // 2))
            whitened = jax.jit(aj.whitened_srp_phat_map)
            pooled = aj.pool_masks(masks[channels])
            compile_w, t_w = timed(lambda: whitened(sub, pooled, weights), max(1, repeats // 2))
            rows.append({
                "task": f"SRP-PHAT {label}, {grid_label}", "pra_s": t_pra, "ours_integrated_s": t_int,
                "ratio_vs_pra": t_pra / t_int, "ours_per_frame_map_s": t_map, "ours_whitened_per_frame_s": t_w,
                "pra_per_frame_map_s": t_pra_map, "ratio_per_frame_vs_pra": t_pra_map / t_map,
                "compile_s": compile_int + compile_map + compile_w, "frames": int(spec.shape[-1]),
            })
            print(f"  {rows[-1]['task']}: pra {t_pra * 1e3:.1f} ms, ours {t_int * 1e3:.2f} ms "
                  f"({t_pra / t_int:.0f}x); per-frame map {t_map * 1e3:.0f} ms, whitened {t_w * 1e3:.0f} ms", flush=True)
    return rows


def bench_mvdr(mixture, masks, repeats: int) -> dict:
    import jax

    import armear_jax as aj

    n = mixture.shape[-1]

    @jax.jit
    def ours(y, m):
        spec = aj.stft(y)
        phi_xx, phi_bb = aj.masked_scms(spec, m)
        return aj.istft(aj.apply_weights(aj.mvdr_weights(phi_xx, phi_bb), spec)[None], n)[0]

    y_np, m_np = np.asarray(mixture, np.float32), np.asarray(masks, np.float32)
    _, t_np = timed(lambda: numpy_mvdr(y_np, m_np), repeats)
    compile_s, t_ours = timed(lambda: ours(mixture, masks), repeats)
    agree = np.corrcoef(np.asarray(ours(mixture, masks)), numpy_mvdr(y_np, m_np))[0, 1]
    row = {"task": "MVDR 16 ch, 3 s (STFT, SCMs, weights, apply, iSTFT)", "numpy_s": t_np, "ours_s": t_ours,
           "ratio_vs_numpy": t_np / t_ours, "compile_s": compile_s, "output_correlation": float(agree)}
    print(f"  {row['task']}: numpy {t_np * 1e3:.1f} ms, ours {t_ours * 1e3:.2f} ms ({t_np / t_ours:.1f}x)", flush=True)

    from tests import reference  # the plain loop reference the tests check against

    phi_xx, phi_bb = aj.masked_scms(aj.stft(mixture), masks)
    phi_np = (np.asarray(phi_xx, complex), np.asarray(phi_bb, complex))
    _, t_loop = timed(lambda: reference.mvdr(*phi_np, 15, aj.LOADING), max(1, repeats // 2))
    weights_fn = jax.jit(aj.mvdr_weights)
    _, t_weights = timed(lambda: weights_fn(phi_xx, phi_bb), repeats)
    row.update(loop_reference_weights_s=t_loop, ours_weights_s=t_weights, ratio_weights_vs_loop=t_loop / t_weights)
    print(f"  MVDR weights from SCMs: loop reference {t_loop * 1e3:.1f} ms, ours {t_weights * 1e3:.2f} ms "
          f"({t_loop / t_weights:.1f}x)", flush=True)

    spec = aj.stft(mixture)
    spec_np, masks_np = np.asarray(spec, complex), np.asarray(masks, float)

    def loop_stage():
        phi = reference.masked_scms(spec_np, masks_np)
        w = reference.mvdr(*phi, 15, aj.LOADING)
        return np.einsum("fc,cft->ft", np.conj(w), spec_np)

    @jax.jit
    def ours_stage(spec, m):
        return aj.apply_weights(aj.mvdr_weights(*aj.masked_scms(spec, m)), spec)

    spec_f = np.swapaxes(spec_np.astype(np.complex64), 0, 1)  # [F, C, T]
    masks_f = np.swapaxes(np.asarray(masks, np.float32), 0, 1)
    speech_f, noise_f = masks_f * spec_f, (1 - masks_f) * spec_f  # the peer's SCM inputs, as in numpy_mvdr
    _, t_np_scms = timed(lambda: [x @ np.conj(np.swapaxes(x, 1, 2)) for x in (speech_f, noise_f)], repeats)
    scms_fn = jax.jit(aj.masked_scms)
    _, t_scms = timed(lambda: scms_fn(spec, masks), repeats)
    row.update(numpy_scms_s=t_np_scms, ours_scms_s=t_scms)
    print(f"  SCMs alone (2 x per-bin Gram): NumPy/BLAS {t_np_scms * 1e3:.1f} ms, ours {t_scms * 1e3:.2f} ms",
          flush=True)

    _, t_loop_stage = timed(loop_stage, 1)
    _, t_stage = timed(lambda: ours_stage(spec, masks), repeats)
    row.update(loop_reference_stage_s=t_loop_stage, ours_stage_s=t_stage, ratio_stage_vs_loop=t_loop_stage / t_stage)
    print(f"  MVDR from STFT and masks (SCMs, weights, apply): loop reference {t_loop_stage:.2f} s, ours "
          f"{t_stage * 1e3:.2f} ms ({t_loop_stage / t_stage:.0f}x)", flush=True)
    return row


def bench_batch(mics, mixture, masks, batch: int) -> dict:
    """Mixtures/s for the paper's SSL (A+B, ring 360) plus MVDR over a vmapped batch."""
    import jax
    import jax.numpy as jnp

    import armear_jax as aj

    n = mixture.shape[-1]
    grid = aj.azimuth_ring(360)
    weights = aj.srp_weights(mics[:8], grid)

    def one(y, m, weights):
        spec = aj.stft(y)
        power = aj.whitened_srp_phat_map(spec[:8], aj.pool_masks(m[:8]), weights)
        doa = aj.median_azimuth(aj.frame_azimuths(power, grid))
        phi_xx, phi_bb = aj.masked_scms(spec, m)
        return doa, aj.istft(aj.apply_weights(aj.mvdr_weights(phi_xx, phi_bb), spec)[None], n)[0]

    ys = jnp.broadcast_to(mixture, (batch, *mixture.shape)) * (1 + jnp.arange(batch)[:, None, None] / batch)
    ms = jnp.broadcast_to(masks, (batch, *masks.shape))
    chunk = min(batch, 64)  # vmapped 64 at a time: 256 at once needs a single 56 GiB buffer (seen on an H100)
    fn = jax.jit(lambda ys, ms, w: jax.lax.map(lambda a: one(a[0], a[1], w), (ys, ms), batch_size=chunk))
    compile_s, t = timed(lambda: fn(ys, ms, weights), 3)
    row = {"task": f"SSL (A+B, ring 360, per-frame whitened) + MVDR, batch {batch} (vmapped in chunks of {chunk})",
           "seconds": t, "mixtures_per_s": batch / t, "compile_s": compile_s}
    print(f"  {row['task']}: {t:.3f} s, {batch / t:.1f} mixtures/s", flush=True)
    return row


def bench_registries(mics, mixture, masks, repeats: int) -> list[dict]:
    """GEV-BAN and MWF weights (16 ch, 257 bins) and the GEVD-MUSIC map (A+B, 2,562 directions) against the
    SciPy/NumPy loops of tests/reference.py (GEV: `scipy.linalg.eigh` per bin, as pb_bss computes it)."""
    import jax
    import jax.numpy as jnp

    import armear_jax as aj
    from tests import reference

    spec = aj.stft(mixture)
    phi_xx, phi_bb = aj.masked_scms(spec, masks)
    phi_np = (np.asarray(phi_xx, complex), np.asarray(phi_bb, complex))
    rows = []
    for name, loop in (("gev", reference.gev_ban), ("mwf", reference.mwf)):
        weights_fn = jax.jit(lambda xx, bb, name=name: aj.beamformer_weights(xx, bb, 15, name))
        compile_s, t_ours = timed(lambda: weights_fn(phi_xx, phi_bb), repeats)
        _, t_loop = timed(lambda loop=loop: loop(*phi_np, 15, aj.LOADING), max(1, repeats // 2))
        rows.append({"task": f"{name.upper()} weights from the SCMs (257 bins, 16 ch)", "loop_reference_s": t_loop,
                     "ours_s": t_ours, "ratio_vs_loop": t_loop / t_ours, "compile_s": compile_s})
        print(f"  {rows[-1]['task']}: loop {t_loop * 1e3:.1f} ms, ours {t_ours * 1e3:.2f} ms "
              f"({t_loop / t_ours:.1f}x)", flush=True)
    grid = aj.icosphere(4)
    weights = aj.srp_weights(mics[:8], grid)
    pooled = aj.pool_masks(masks[:8])
    music = jax.jit(aj.gevd_music_map)
    compile_s, t_ours = timed(lambda: music(spec[:8], pooled, weights), max(1, repeats // 2))
    lo, hi = weights.bins
    online = [np.asarray(a, complex) for a in aj.online_scms(spec[:8, lo:hi], pooled[lo:hi], 0.1)]
    steering = np.asarray(weights.steering, complex)
    sample = 4  # frames of the loop, scaled to T

    def loop_frames():
        for t in range(sample):
            reference.gevd_music(online[0][t], online[1][t], steering, 1e-3)

    _, t_loop = timed(loop_frames, 1)
    t_loop = t_loop * spec.shape[-1] / sample
    rows.append({"task": f"GEVD-MUSIC map [T, G], A+B, 2,562 directions, {spec.shape[-1]} frames",
                 "loop_reference_s": t_loop, "ours_s": t_ours, "ratio_vs_loop": t_loop / t_ours,
                 "compile_s": compile_s, "measured": f"online SCMs of STFT [8, {hi - lo}, {spec.shape[-1]}] (bins "
                 f"{lo}..{hi - 1}) -> map [{spec.shape[-1]}, {grid.shape[0]}]"})
    print(f"  {rows[-1]['task']}: loop {t_loop:.1f} s ({sample} frames measured), ours {t_ours * 1e3:.0f} ms "
          f"({t_loop / t_ours:.0f}x)", flush=True)
    return rows


def json_rows(results: dict) -> list[dict]:
    """The rows of `results` as `benchmarks.record` rows (one per comparison, with what was measured)."""
    from benchmarks.record import row

    rows = []
    for r in results["srp"]:
        channels = 16 if r["task"].startswith("SRP-PHAT 16") else 8
        grid = r["task"].rsplit(" ", 1)[-1]
        shape = f"STFT [{channels}, 257, {r['frames']}], 256 non-DC bins, {grid} directions"
        rows.append(row(r["task"], f"{shape}; frame-summed map [G]", r["ours_integrated_s"], r["pra_s"],
                        "pyroomacoustics SRP.locate_sources", table="srp", variant="integrated",
                        compile_s=r["compile_s"]))
        rows.append(row(r["task"], f"{shape}; per-frame map [T, G]", r["ours_per_frame_map_s"],
                        r["pra_per_frame_map_s"], "pyroomacoustics SRP.locate_sources, one frame at a time "
                        "(16 frames measured, scaled to T)", table="srp", variant="per-frame map"))
        rows.append(row(r["task"], f"{shape}; whitened per-frame map [T, G] (the paper's SSL)",
                        r["ours_whitened_per_frame_s"], table="srp", variant="whitened per-frame"))
    m = results["mvdr"]
    if m:
        rows.append(row("MVDR 16 ch, 3 s (STFT, SCMs, weights, apply, iSTFT)", "signal [16, 48000] and masks "
                        "[16, 257, 376] -> output [48000]", m["ours_s"], m["numpy_s"], "NumPy/SciPy, vectorised",
                        table="mvdr", compile_s=m["compile_s"], output_correlation=m["output_correlation"]))
        rows.append(row("MVDR weights from the SCMs (257 bins, 16 ch)", "SCMs [257, 16, 16] x 2 -> weights [257, 16]",
                        m["ours_weights_s"], m["loop_reference_weights_s"], "loop reference of tests/reference.py",
                        table="mvdr"))
        if "ours_stage_s" in m:
            rows.append(row("MVDR from the STFT and masks (SCMs, weights, apply)", "STFT [16, 257, 376] and masks "
                            "[16, 257, 376] -> output [257, 376]", m["ours_stage_s"], m["loop_reference_stage_s"],
                            "loop reference of tests/reference.py", table="mvdr"))
            rows.append(row("the two SCMs alone (per-bin Gram of [257, 16, T], twice)", "STFT [16, 257, 376] and "
                            "masks -> SCMs [257, 16, 16] x 2", m["ours_scms_s"], m["numpy_scms_s"],
                            "NumPy batched complex matmul (BLAS)", table="mvdr"))
    for r in results["registries"]:
        measured = r.get("measured", "SCMs [257, 16, 16] x 2 -> weights [257, 16]")
        peer = "loop reference of tests/reference.py" + (" (4 frames measured, scaled to T)"
                                                         if r["task"].startswith("GEVD") else "")
        rows.append(row(r["task"], measured, r["ours_s"], r["loop_reference_s"], peer, table="mvdr",
                        compile_s=r["compile_s"]))
    if results["batch"]:
        b = results["batch"]
        rows.append(row(b["task"], "per mixture: STFT of [16, 48000], whitened SRP on A+B, ring 360, median azimuth, "
                        "MVDR and iSTFT", b["seconds"], table="batch", mixtures_per_s=b["mixtures_per_s"],
                        compile_s=b["compile_s"]))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--batch", type=int, default=0, help="also time a vmapped batch of this many mixtures")
    parser.add_argument("--skip-srp", action="store_true")
    parser.add_argument("--json", default=None, help="write the results here")
    args = parser.parse_args()
    info = machine()
    print(f"machine: {info}", flush=True)
    mics, mixture, masks = scene()
    results = {"machine": info, "srp": [], "mvdr": None, "registries": [], "batch": None}
    if not args.skip_srp:
        results["srp"] = bench_srp(mics, mixture, masks, args.repeats)
    results["mvdr"] = bench_mvdr(mixture, masks, args.repeats)
    results["registries"] = bench_registries(mics, mixture, masks, args.repeats)
    if args.batch:
        results["batch"] = bench_batch(mics, mixture, masks, args.batch)
    print()
    print(f"Machine: {info}\n")
    if results["srp"]:
        print("| task | pyroomacoustics, integrated | ours, integrated | ratio | pyroomacoustics, per-frame map [T, G] "
              "(16 frames measured, scaled to T) | ours, per-frame map | ratio | ours, whitened per-frame (paper SSL) "
              "| compile (all) |")
        print("|---|---|---|---|---|---|---|---|---|")
        for r in results["srp"]:
            print(f"| {r['task']} | {r['pra_s'] * 1e3:.1f} ms | {r['ours_integrated_s'] * 1e3:.2f} ms | "
                  f"**{r['ratio_vs_pra']:.0f}x** | {r['pra_per_frame_map_s']:.1f} s | "
                  f"{r['ours_per_frame_map_s'] * 1e3:.0f} ms | **{r['ratio_per_frame_vs_pra']:.0f}x** | "
                  f"{r['ours_whitened_per_frame_s'] * 1e3:.0f} ms | {r['compile_s']:.1f} s |")
        print()
    r = results["mvdr"]
    print("| task | NumPy/SciPy | ours | ratio | compile | output correlation |")
    print("|---|---|---|---|---|---|")
    print(f"| {r['task']} | {r['numpy_s'] * 1e3:.1f} ms | {r['ours_s'] * 1e3:.2f} ms | **{r['ratio_vs_numpy']:.1f}x** | "
          f"{r['compile_s']:.1f} s | {r['output_correlation']:.6f} |")
    print(f"| MVDR weights from the SCMs (257 bins, 16 ch) vs the loop reference of tests/reference.py | "
          f"{r['loop_reference_weights_s'] * 1e3:.1f} ms | {r['ours_weights_s'] * 1e3:.2f} ms | "
          f"**{r['ratio_weights_vs_loop']:.1f}x** | | |")
    print(f"| MVDR from the STFT and masks (SCMs, weights, apply) vs the loop reference of tests/reference.py | "
          f"{r['loop_reference_stage_s'] * 1e3:.0f} ms | {r['ours_stage_s'] * 1e3:.2f} ms | "
          f"**{r['ratio_stage_vs_loop']:.0f}x** | | |")
    print("| the two SCMs alone (per-bin Gram of [257, 16, T], twice) vs NumPy's batched complex matmul (BLAS) | "
          f"{r['numpy_scms_s'] * 1e3:.1f} ms | {r['ours_scms_s'] * 1e3:.2f} ms | "
          f"**{r['numpy_scms_s'] / r['ours_scms_s']:.1f}x** | | |")
    for r in results["registries"]:
        print(f"| {r['task']} vs the loop reference of tests/reference.py | {r['loop_reference_s'] * 1e3:.1f} ms | "
              f"{r['ours_s'] * 1e3:.2f} ms | **{r['ratio_vs_loop']:.1f}x** | {r['compile_s']:.1f} s | |")
    if results["batch"]:
        b = results["batch"]
        print(f"\n| {b['task']} | {b['seconds']:.3f} s | **{b['mixtures_per_s']:.0f} mixtures/s** | compile "
              f"{b['compile_s']:.1f} s |")
    if args.json:
        from benchmarks.record import write_results

        write_results(args.json, "core", json_rows(results), repeats=args.repeats)


if __name__ == "__main__":
    main()
