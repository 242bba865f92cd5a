"""Benchmark the streaming chain (issue 27): its real-time factor on this CPU, streams per GPU, in one run.

Over 350 lines because it times four things in one command (the stream in chunks, its offline peer, the split of
the stream's cost, and a vmapped batch of streams), each with its own set-up.

    python -m benchmarks.bench_streaming                        # CPU: 10 s, 8 and 32 hops a call, median of 5
    python -m benchmarks.bench_streaming --split                # adds rows with the SSL map / weight refresh off
    python -m benchmarks.bench_streaming --batch 1 16 64 256    # adds a vmapped batch (the default on a GPU)

Scene: the arm in Stat. 1 with its 16 mics (FK), a speech-like talker 1.5 m away at 60 deg and a white-noise
point source 2 m away at 250 deg (free field, 0 dB), `--seconds` of audio rounded down to whole calls.

The stream (`streaming.process`, the settings `armear listen` uses: `StreamConfig()` with the causal masker) runs
chunk after chunk from `stream_init`, `--chunk-hops` hops a call (8 = 64 ms is `armear listen`'s default), each
call's output fetched to the host as `armear listen` does; one warm-up call per program first (its time, compile
included, is the "compile" column). Real-time factor = wall time / audio seconds, the median of `--repeats`
passes. Rows:

- the whole chain (causal masker on all 16 channels, online SCMs and the map on A+B every 8 frames on icosphere(2)
  plus a 5 x 5 local grid, tracker, recursive masked SCMs and the MVDR weights every 16 frames), arm still
  (joints [7]) and arm moving (joint 1 turning 90 deg over the recording, a new q every hop);
- the same with caller-supplied masks (random; `StreamConfig(masker=None)`): the masker's share is the difference;
- with `--split`, supplied masks and the SSL map off (`ssl_every` beyond the recording), then the weight refresh
  off too (`refresh` beyond it): the map's and the refresh's shares, by difference, arm still.

The peer, on the same recording: the offline pipeline, jitted, after a warm-up: the STFT, the offline causal
masker pass (`mask_net.predict_masks`, same config and weights), `pipeline.localise` (whitened SRP-PHAT on
icosphere(4), 2,562 directions, every frame, the 8 SSL channels) and `pipeline.enhance` (MVDR, full-utterance
SCMs, iSTFT) with those masks. The work differs both ways: the stream recomputes its steering at every map (the
array may move), refreshes the weights every 16 frames and runs the masker one frame at a time, where the offline
pass does each once; but the offline map is on 2,562 directions every frame, the stream's on 187 every 8th. So
"streaming / offline" (a cost: above 1, the stream costs more) is no like-for-like speed ratio; the target is the
real-time factor (<= 0.25 on this 2-core CPU).

The batch (`--batch B ...`; on a GPU by default 1, 16, 64, 256): `jax.vmap` of `process` over B streams (each its
own audio and moving arm), `--batch-chunk-hops` hops a call; real-time streams sustained = B x audio seconds /
wall time. Under `vmap` the two `lax.cond`s of `stream_update` (the weight refresh every 16 frames, the map every
4) become selects, so every stream computes both branches every frame: the batch pays the map and the MVDR
weights on every hop, and batch 1 is slower than the same stream unvmapped (the last column).

Prints the tables `benchmarks.tables` renders and writes the JSON (`benchmarks.record`) to
benchmarks/results/streaming_cpu.json (a GPU: streaming_gpu_<card>.json) unless `--json` says otherwise.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import math
import os
import re
import statistics
import time
from importlib import resources
from pathlib import Path

import numpy as np

from benchmarks.bench_core import timed
from benchmarks.record import RESULTS, provenance, row, write_results
from benchmarks.tables import STREAM_CHAINS as CHAINS

TALKER = (60.0, 1.5, 0.6)  # azimuth deg, distance m, height m (base frame)
NOISE = (250.0, 2.0, 0.9)
TURN_DEG = 90.0  # the moving arm: joint 1 turns this much over the recording
CAUSAL_WEIGHTS = Path(str(resources.files("armear_jax") / "data" / "mask_net_causal.msgpack"))


def masker_variables():
    """(causal config, variables, what they are): the shipped causal weights when present, else random ones (the
    cost does not depend on the values)."""
    import jax

    from armear_jax.mask_net import MASK_NET_CONFIGS, init_mask_net, load_mask_net

    if CAUSAL_WEIGHTS.is_file():
        config, variables = load_mask_net(CAUSAL_WEIGHTS)
        digest = hashlib.sha256(CAUSAL_WEIGHTS.read_bytes()).hexdigest()[:12]
        return config, variables, f"armear_jax/data/mask_net_causal.msgpack (sha256 {digest})"
    config = MASK_NET_CONFIGS["causal"]
    return config, init_mask_net(config, jax.random.PRNGKey(0)), "random (init_mask_net; the file is not shipped)"


def source(azimuth_deg: float, distance: float, height: float) -> np.ndarray:
    a = math.radians(azimuth_deg)
    return np.array([distance * math.cos(a), distance * math.sin(a), height], np.float32)


def scene(arm, q0: np.ndarray, samples: int, seed: int = 0) -> np.ndarray:
    """The 16-channel recording ``[16, samples]`` (float32) at pose `q0`."""
    import jax
    import jax.numpy as jnp

    import armear_jax as aj
    from armear_jax.arm.kinematics import mic_positions

    mics = mic_positions(arm, jnp.asarray(q0, jnp.float32))
    k_s, k_n, k_w = jax.random.split(jax.random.PRNGKey(seed), 3)
    speech = aj.point_source(aj.speech_like(k_s, samples), mics, jnp.asarray(source(*TALKER)))
    noise = aj.point_source(jax.random.normal(k_n, (samples,)), mics, jnp.asarray(source(*NOISE)))
    noise = noise * jnp.sqrt(jnp.mean(speech**2) / jnp.mean(noise**2))
    audio = 0.05 * (speech + noise + 0.01 * jax.random.normal(k_w, speech.shape))
    return np.asarray(audio, np.float32)


def trajectory(q0: np.ndarray, hops: int, offset_deg: float = 0.0) -> np.ndarray:
    """The moving arm: ``[hops, 7]``, joint 1 turning `TURN_DEG` from Stat. 1 (plus `offset_deg`)."""
    q = np.repeat(np.asarray(q0, np.float32)[None], hops, axis=0)
    q[:, 0] += np.deg2rad(offset_deg + np.linspace(0.0, TURN_DEG, hops, dtype=np.float32))
    return q


def chunked(x: np.ndarray, size: int, axis: int) -> list[np.ndarray]:
    return [np.ascontiguousarray(c) for c in np.split(x, x.shape[axis] // size, axis=axis)]


def time_stream(config, params, audio, joints, masks, chunk_hops: int, repeats: int) -> tuple[float, float]:
    """(first call s, median wall s of the whole recording): `process` chunk after chunk from `stream_init`, each
    call's output fetched to the host. `joints` ``[7]`` or ``[H, 7]``; `masks` ``[C, F, H]`` or None."""
    import jax

    from armear_jax import streaming as S

    hop = config.stft.hop
    audio_chunks = chunked(audio, chunk_hops * hop, axis=1)
    joint_chunks = [joints] * len(audio_chunks) if joints.ndim == 1 else chunked(joints, chunk_hops, axis=0)
    mask_chunks = [None] * len(audio_chunks) if masks is None else chunked(masks, chunk_hops, axis=2)
    start = S.stream_init(config, audio.shape[0])

    t0 = time.perf_counter()
    jax.device_get(S.process(config, params, start, audio_chunks[0], joint_chunks[0], mask_chunks[0]))
    first = time.perf_counter() - t0
    walls = []
    for _ in range(repeats):
        state = start
        t0 = time.perf_counter()
        for x, q, m in zip(audio_chunks, joint_chunks, mask_chunks):
            state, out = S.process(config, params, state, x, q, m)
            jax.device_get(out)
        jax.block_until_ready(state)
        walls.append(time.perf_counter() - t0)
    return first, statistics.median(walls)


def bench_stream(arm, q0, audio, masker, variables, chunk_sizes, repeats: int, split: bool) -> list[dict]:
    from armear_jax import streaming as S

    hops = audio.shape[1] // S.StreamConfig().stft.hop
    seconds = audio.shape[1] / S.StreamConfig().sample_rate
    whole = S.StreamConfig(masker=masker)
    supplied = S.StreamConfig()
    configs = {"whole": (whole, S.stream_params(arm, masker_variables=variables), False),
               "masks": (supplied, S.stream_params(arm), True)}
    if split:
        never = hops + 1  # a period beyond the recording: the cond's branch is never taken
        configs["no-map"] = (dataclasses.replace(supplied, ssl_every=never), S.stream_params(arm), True)
        configs["no-map-no-refresh"] = (dataclasses.replace(supplied, ssl_every=never, refresh=never),
                                        S.stream_params(arm), True)
    rng = np.random.default_rng(1)
    masks = rng.uniform(size=(audio.shape[0], supplied.stft.num_bins, hops)).astype(np.float32)
    arms = {"still": np.asarray(q0, np.float32), "moving": trajectory(q0, hops)}
    rows = []
    for chain, (config, params, with_masks) in configs.items():
        for arm_case, joints in arms.items():
            if chain in ("no-map", "no-map-no-refresh") and arm_case != "still":
                continue
            for chunk in chunk_sizes:
                first, wall = time_stream(config, params, audio, joints, masks if with_masks else None, chunk,
                                          repeats)
                r = {"chain": chain, "arm": arm_case, "chunk_hops": chunk, "hops": hops, "audio_s": seconds,
                     "wall_s": wall, "first_s": first}
                print(f"  {CHAINS[chain]}, arm {arm_case}, {chunk} hops a call: {wall:.3f} s for {seconds:.2f} s, "
                      f"RTF {wall / seconds:.3f}, {1e3 * wall / hops:.3f} ms/hop (first call {first:.1f} s)",
                      flush=True)
                rows.append(r)
    return rows


def bench_offline(arm, q0, audio, masker, variables, repeats: int) -> list[dict]:
    """The offline pass of the same recording: STFT, causal masker, `pipeline.localise`, `pipeline.enhance`."""
    import functools

    import jax
    import jax.numpy as jnp

    from armear_jax.arm.kinematics import mic_positions
    from armear_jax.grids import icosphere
    from armear_jax.mask_net import predict_masks
    from armear_jax.pipeline import enhance, localise
    from armear_jax.stft import stft
    from armear_jax.synthetic import SUBARRAYS

    x = jnp.asarray(audio)
    channels = np.concatenate([np.arange(16)[SUBARRAYS[s]] for s in ("A", "B")])
    mics = mic_positions(arm, jnp.asarray(q0, arm.chain.body_pos.dtype))[channels]
    grid = icosphere(4)
    spectrum_fn = jax.jit(stft)
    predict = jax.jit(functools.partial(predict_masks, masker))
    spectrum = spectrum_fn(x)
    masks = predict(variables, spectrum)
    parts = [
        ("stft", "STFT, 16 channels", lambda: spectrum_fn(x)),
        ("masker", "causal masker over the recording (`mask_net.predict_masks`, 16 channels)",
         lambda: predict(variables, spectrum)),
        ("ssl", f"SSL: `pipeline.localise`, whitened SRP-PHAT, icosphere(4) ({grid.shape[0]:,} directions), every "
                "frame, 8 channels", lambda: localise(spectrum[channels], masks[channels], mics, grid).power_map),
        ("mvdr", "MVDR: `pipeline.enhance` (full-utterance SCMs, weights, apply, iSTFT), 16 channels",
         lambda: enhance(spectrum, masks, length=audio.shape[1])[0]),
    ]
    rows = []
    for part, label, fn in parts:
        first, t = timed(fn, repeats)
        print(f"  offline {label}: {t * 1e3:.2f} ms (first call {first:.1f} s)", flush=True)
        rows.append({"part": part, "label": label, "wall_s": t, "first_s": first})
    return rows


def bench_batch(arm, q0, audio, masker, variables, batches, chunk_hops: int, repeats: int) -> list[dict]:
    """Real-time streams per device: `jax.vmap` of `process` over B streams, each its own audio and moving arm."""
    import jax
    import jax.numpy as jnp

    from armear_jax import streaming as S

    config = S.StreamConfig(masker=masker)
    params = S.stream_params(arm, masker_variables=variables)
    hop = config.stft.hop
    hops = audio.shape[1] // hop
    seconds = audio.shape[1] / config.sample_rate
    calls = hops // chunk_hops
    one = S.stream_init(config, audio.shape[0])
    fn = jax.jit(jax.vmap(lambda p, s, x, q: S.process(config, p, s, x, q), in_axes=(None, 0, 0, 0)))
    rows = []
    for b in batches:
        gains = jnp.asarray(1.0 + np.arange(b) / max(b, 1), jnp.float32)[:, None, None]
        joints = np.stack([trajectory(q0, hops, offset_deg=5.0 * k) for k in range(b)])  # [B, H, 7]
        base = jnp.asarray(audio)
        xs = [base[None, :, k * chunk_hops * hop:(k + 1) * chunk_hops * hop] * gains for k in range(calls)]
        qs = [jnp.asarray(joints[:, k * chunk_hops:(k + 1) * chunk_hops]) for k in range(calls)]
        start = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (b, *a.shape)), one)
        jax.block_until_ready((xs, qs, start))
        t0 = time.perf_counter()
        jax.device_get(fn(params, start, xs[0], qs[0]))
        first = time.perf_counter() - t0
        walls = []
        for _ in range(repeats):
            state = start
            t0 = time.perf_counter()
            for x, q in zip(xs, qs):
                state, out = fn(params, state, x, q)
                jax.device_get(out)
            jax.block_until_ready(state)
            walls.append(time.perf_counter() - t0)
        wall = statistics.median(walls)
        print(f"  batch {b}: {wall:.3f} s for {b} x {seconds:.2f} s, {b * seconds / wall:,.0f} real-time streams "
              f"(first call {first:.1f} s)", flush=True)
        rows.append({"streams": b, "chunk_hops": chunk_hops, "hops": calls * chunk_hops, "audio_s": seconds,
                     "wall_s": wall, "first_s": first})
        del xs, qs, start
    return rows


def json_rows(stream: list[dict], offline: list[dict], batch: list[dict], fs: float) -> list[dict]:
    off = {r["part"]: r["wall_s"] for r in offline}
    peers = {"whole": (sum(off.values()), "offline pass: STFT, causal masker, localise, enhance"),
             "masks": (off["stft"] + off["ssl"] + off["mvdr"], "offline pass, masks given: STFT, localise, enhance")}
    rows = []
    for r in stream:
        peer_s, peer = peers.get(r["chain"], (None, None))
        measured = (f"{CHAINS[r['chain']]}, 16 channels, {r['audio_s']:.2f} s ({r['hops']} hops of "
                    f"{1e3 * 128 / fs:.0f} ms), arm {r['arm']}, {r['chunk_hops']} hops a call")
        rows.append(row(CHAINS[r["chain"]], measured, r["wall_s"], peer_s, peer, table="stream", chain=r["chain"],
                        arm=r["arm"], chunk_hops=r["chunk_hops"], hops=r["hops"], audio_s=r["audio_s"],
                        real_time_factor=r["wall_s"] / r["audio_s"], per_hop_s=r["wall_s"] / r["hops"],
                        compile_s=r["first_s"]))
    for r in offline:
        rows.append(row(r["label"], f"offline, the same recording, {stream[0]['audio_s']:.2f} s" if stream else
                        "offline", r["wall_s"], table="offline", part=r["part"], compile_s=r["first_s"]))
    base = next((r["wall_s"] for r in batch if r["streams"] == 1), None)
    for r in batch:
        b = r["streams"]
        unbatched = next((s["wall_s"] for s in stream if (s["chain"], s["arm"], s["chunk_hops"], s["hops"]) ==
                          ("whole", "moving", r["chunk_hops"], r["hops"])), None)
        rows.append(row(f"{b} streams, vmapped", f"whole chain, 16 channels, moving arm, {r['audio_s']:.2f} s per "
                        f"stream, {r['chunk_hops']} hops a call", r["wall_s"], None if base is None else b * base,
                        None if base is None else f"batch 1, {b} streams one after another (scaled)", table="batch",
                        streams=b, chunk_hops=r["chunk_hops"], hops=r["hops"], audio_s=r["audio_s"],
                        real_time_streams=b * r["audio_s"] / r["wall_s"], compile_s=r["first_s"],
                        unbatched_s=None if unbatched is None else b * unbatched))
    return rows


def default_json() -> str:
    import jax

    if jax.default_backend() == "cpu":
        return os.path.join(RESULTS, "streaming_cpu.json")
    kind = jax.devices()[0].device_kind
    card = re.search(r"([A-Z]\d{2,4})", kind)
    return os.path.join(RESULTS, f"streaming_gpu_{card.group(1).lower() if card else 'gpu'}.json")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="audio per pass (rounded down to whole calls)")
    parser.add_argument("--chunk-hops", type=int, nargs="+", default=[8, 32],
                        help="hops per `process` call (default 8 = 64 ms, `armear listen`'s, and 32)")
    parser.add_argument("--repeats", type=int, default=5, help="timed passes after the warm-up (median)")
    parser.add_argument("--split", action="store_true", help="add rows with the SSL map, then the refresh, off")
    parser.add_argument("--batch", type=int, nargs="+", default=None,
                        help="vmapped batch sizes (default: 1 16 64 256 on a GPU, none on the CPU; 0: none)")
    parser.add_argument("--batch-chunk-hops", type=int, default=32, help="hops per call in the batch")
    parser.add_argument("--json", default=None, help="the results file (default benchmarks/results/streaming_*.json)")
    args = parser.parse_args()

    import jax

    from armear_jax.arm.kinematics import build_arm
    from armear_jax.arm.poses import named_pose
    from armear_jax.stft import DEFAULT, SAMPLE_RATE

    if min(args.chunk_hops) < 1 or args.batch_chunk_hops < 1:
        raise SystemExit("--chunk-hops and --batch-chunk-hops must be >= 1")
    batches = ([1, 16, 64, 256] if jax.default_backend() != "cpu" else []) if args.batch is None else \
        [b for b in args.batch if b > 0]
    sizes = list(args.chunk_hops) + ([args.batch_chunk_hops] if batches else [])
    unit = math.lcm(*sizes)
    hops = max(unit, int(args.seconds * SAMPLE_RATE / DEFAULT.hop) // unit * unit)
    path = args.json or default_json()
    info = provenance()
    print(f"device: {info['device']}; jax {jax.__version__}; commit {info['commit']}", flush=True)
    arm = build_arm()
    q0 = named_pose("stat_1")
    audio = scene(arm, q0, hops * DEFAULT.hop)
    masker, variables, weights = masker_variables()
    print(f"{hops} hops ({hops * DEFAULT.hop / SAMPLE_RATE:.3f} s), masker {masker} with {weights} weights",
          flush=True)
    stream = bench_stream(arm, q0, audio, masker, variables, args.chunk_hops, args.repeats, args.split)
    offline = bench_offline(arm, q0, audio, masker, variables, args.repeats)
    batch = bench_batch(arm, q0, audio, masker, variables, batches, args.batch_chunk_hops, args.repeats) \
        if batches else []
    rows = json_rows(stream, offline, batch, SAMPLE_RATE)
    extra = dict(config={k: v for k, v in vars(args).items() if k != "json"}, masker_weights=weights,
                 scene=f"arm in Stat. 1 (16 mics, FK), speech-like talker {TALKER[1]} m at {TALKER[0]:g} deg, white "
                       f"noise {NOISE[1]} m at {NOISE[0]:g} deg, free field, 0 dB; moving arm: joint 1 turning "
                       f"{TURN_DEG:g} deg over the recording")
    from benchmarks.tables import streaming

    print("\n" + streaming({"benchmark": "streaming", **info, **extra, "rows": rows}) + "\n", flush=True)
    write_results(path, "streaming", rows, **extra)


if __name__ == "__main__":
    main()
