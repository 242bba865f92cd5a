"""Write the benchmark tables of the READMEs from the JSON results kept in `benchmarks/results/`.

Over 350 lines because it holds one small renderer per benchmark table (eight), each beside its
columns; the shared parts (markers, provenance line, ratio) come first.

    python -m benchmarks.tables            # rewrites the <!-- bench:NAME --> blocks of both READMEs
    python -m benchmarks.tables --check    # rewrites nothing; exits 1 and names the blocks that differ

Each block in `BLOCKS` is rendered from its results files (written by the benchmarks with `--json`, see
`benchmarks.record`) and says the commit, device and versions they were measured with, and the command. Figures
measured once but never kept as JSON are not in any block: a block lists them under "to be measured", with the
command that measures them. Nothing here times anything; `tests/test_benchmark_tables.py` compares text only.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from armear_jax import _blocks

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"
BENCH_README = HERE / "README.md"
README = ROOT / "README.md"


# ---------------------------------------------------------------------------------------------------- formats


def seconds(s: float | None) -> str:
    """A time: seconds from 10 s up, milliseconds below, three significant digits or two decimals."""
    if s is None:
        return "-"
    if s >= 10:
        return f"{s:.1f} s"
    if s >= 1:
        return f"{s:.2f} s"
    ms = s * 1e3
    return f"{ms:.0f} ms" if ms >= 100 else f"{ms:.1f} ms" if ms >= 10 else f"{ms:.2f} ms"


def times(x: float | None, bold: bool = True) -> str:
    """A ratio as "12x", "3.40x" or "0.28x"."""
    if x is None:
        return "-"
    text = f"{x:.0f}x" if x >= 10 else f"{x:.2f}x"
    return f"**{text}**" if bold else text


def compile_time(s: float | None) -> str:
    return "" if s is None else f"{s:.1f} s"


def speedup(r: dict) -> float | None:
    """How many times faster ours is: the peer's time over ours, from the two times (not the stored ratio)."""
    if r.get("ours_s") is None or r.get("peer_s") is None:
        return None
    return r["peer_s"] / r["ours_s"]


def cost(r: dict) -> float | None:
    """Ours over the peer (a cost factor: gradient / forward, lab / ideal)."""
    x = speedup(r)
    return None if x is None else 1.0 / x


def short_commit(results: dict) -> str:
    commit = results.get("commit")
    if not commit:
        return "commit not recorded"
    base, _, dirty = commit.partition("+")
    return base[:7] + ("+" + dirty if dirty else "")


def device(results: dict) -> str:
    d = results["device"]
    text = f"{d['cpu']}, {d['cores']} cores"
    return f"{d['accelerator']} (host: {text})" if d.get("accelerator") else f"{text} ({d['backend']})"


def provenance_line(results: dict, name: str) -> str:
    """Where, when and with what one results file was measured, as the first line of its block."""
    versions = ", ".join(f"{k} {v}" for k, v in results["versions"].items() if v and k != "python")
    if results.get("torch"):
        versions += f", torch {results['torch']}"
    commit = results.get("commit")
    if commit:
        dirty = results.get("dirty_files") or []
        where = f"commit `{short_commit(results)}`"
        if dirty:
            folders = sorted({f.split("/", 1)[0] + ("/" if "/" in f else "") for f in dirty})
            where += f" (uncommitted changes in {', '.join(f'`{x}`' for x in folders)})"
    else:
        where = f"commit {results.get('commit_note', 'not recorded')}"
    load = results.get("load_average")
    load = f"; 15-min load average {load[2]:.1f} when it ended" if load else ""
    return (f"Measured on **{device(results)}**{load}; {versions}; {where}; {results['date']}; "
            f"`{results['command']}` (`benchmarks/results/{name}`).")


def table(header: list[str], lines: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(line) + " |" for line in lines]
    return "\n".join(out)


def rows_of(results: dict, kind: str) -> list[dict]:
    return [r for r in results["rows"] if r.get("table") == kind]


# -------------------------------------------------------------------------------------------------- renderers


def core(results: dict) -> str:
    parts = []
    srp = rows_of(results, "srp")
    if srp:
        tasks = list(dict.fromkeys(r["task"] for r in srp))
        by = {(r["task"], r["variant"]): r for r in srp}
        lines = []
        for task in tasks:
            i, m, w = by[task, "integrated"], by[task, "per-frame map"], by[task, "whitened per-frame"]
            lines.append([task, seconds(i["peer_s"]), seconds(i["ours_s"]), times(speedup(i)), seconds(m["peer_s"]),
                          seconds(m["ours_s"]), times(speedup(m)), seconds(w["ours_s"]),
                          compile_time(i.get("compile_s"))])
        parts.append(table(["task", "pyroomacoustics, integrated", "ours, integrated", "ratio",
                            "pyroomacoustics, per-frame map [T, G] (16 frames measured, scaled to T)",
                            "ours, per-frame map", "ratio", "ours, whitened per-frame (paper SSL)", "compile (all)"],
                           lines))
    mvdr = rows_of(results, "mvdr")
    if mvdr:
        lines = [[r["task"], r["peer"], seconds(r["peer_s"]), seconds(r["ours_s"]), times(speedup(r)),
                  compile_time(r.get("compile_s")),
                  f"{r['output_correlation']:.6f}" if r.get("output_correlation") is not None else ""]
                 for r in mvdr]
        parts.append(table(["task", "peer", "peer's time", "ours", "ratio", "compile", "output correlation"], lines))
    for r in rows_of(results, "batch"):
        parts.append(f"**{r['task']}** ({r['measured']}): {seconds(r['ours_s'])}, "
                     f"**{r['mixtures_per_s']:.0f} mixtures/s** (compile {compile_time(r['compile_s'])}).")
    return "\n\n".join(parts)


def arm(results: dict) -> str:
    fk = rows_of(results, "fk")
    lines = [[results.get("ours", "ours"), seconds(fk[0]["ours_s"]), times(1.0, bold=False),
              compile_time(fk[0]["ours_compile_s"])]]
    lines += [[r["peer"], seconds(r["peer_s"]), times(speedup(r), bold=False), compile_time(r["peer_compile_s"])]
              for r in fk]
    parts = [f"What: {fk[0]['measured']}.", table(["forward kinematics, 256 poses", "time", "vs ours (chain)",
                                                   "compile"], lines)]
    for r in rows_of(results, "ik"):
        parts.append(table(["IK", "median", "max", "success"],
                           [[r["task"], seconds(r["ours_s"]), seconds(r["max_s"]),
                             f"{r['successes']}/{r['targets']} ({r['success']})"]]))
    return "\n\n".join(parts)


def room(results: dict) -> str:
    parts = [table(["task", "pyroomacoustics", "ours", "ratio", "compile"],
                   [[r["task"], seconds(r["peer_s"]), seconds(r["ours_s"]), times(speedup(r)),
                     compile_time(r.get("compile_s"))] for r in rows_of(results, "room")])]
    grads = rows_of(results, "gradient")
    if grads:
        parts.append(table(["gradient w.r.t. the 16 mic positions", "forward", "gradient", "gradient / forward"],
                           [[r["task"], seconds(r["peer_s"]), seconds(r["ours_s"]), times(cost(r))] for r in grads]))
    for r in rows_of(results, "batch"):
        parts.append(f"Batch of {r['scenes']} scenes ({r['measured']}): {seconds(r['ours_s'])}, "
                     f"**{r['scenes_per_s']:,.0f} scenes/s** (compile {compile_time(r['compile_s'])}).")
    return "\n\n".join(parts)


MASKER_NAMES = {"jax-cudnn": "ours, cuDNN backend (`jax.experimental.rnn`)", "jax-scan": "ours, scan, float32",
                "jax-scan-bf16": "ours, scan, bf16 matmuls"}


def masker(results: dict) -> str:
    gpu = results["device"].get("accelerator") is not None
    lines = []
    for r in rows_of(results, "masker"):
        if r.get("ours_s") is None:
            if "error" in r:
                lines.append([r["task"], "failed", "", ""] + ([""] if gpu else []))
            continue
        name = ("PyTorch (`nn.LSTM`, cuDNN)" if gpu else "PyTorch (CPU LSTM)") if r["task"] == "torch" \
            else MASKER_NAMES.get(r["task"], r["task"])
        line = [name, f"{r['ours_s'] * 1e3:.1f}", f"{r['frames_per_step'] / r['ours_s']:,.0f}"]
        if gpu:
            line.append(f"{r['peak_bytes'] / 2**30:.2f} GiB" if r.get("peak_bytes") else "n/a")
        lines.append(line + [times(speedup(r))])
    header = ["variant", "ms/step", "frames/s"] + (["peak GPU memory"] if gpu else []) + ["vs PyTorch"]
    return f"What: {rows_of(results, 'masker')[0]['measured']}.\n\n" + table(header, lines)


def vision(results: dict) -> str:
    return table(["task", "median", "speed vs Haar"],
                 [[r["task"], seconds(r["ours_s"]), "" if r.get("peer_s") is None else times(speedup(r))]
                  for r in results["rows"]])


def pose(results: dict) -> str:
    lines = []
    for r in rows_of(results, "pose"):
        objective = {"expected": "expected SDR (default)", "sinr": "SINR proxy",
                     "sdr": "SDR proxy (distortion-aware)"}.get(r["objective"], r["objective"])
        starts, steps = r.get("ours_starts", 16), r.get("ours_steps", 200)
        per_pose = "" if r.get("score_ms_per_pose") is None else f"; {r['score_ms_per_pose']:.1f} ms per pose scored"
        lines += [[objective, "the paper's IK pose (heuristic)", "-", f"{r['paper_score_db']:.2f} dB", "-"],
                  [objective, f"ours: {starts} starts x {steps} Adam steps, jax.grad + vmap",
                   f"**{seconds(r['ours_s'])}** (compile {compile_time(r['compile_s'])}{per_pose})",
                   f"**{r['ours_score_db']:.2f} dB**",
                   f"{r['ours_gradients']} gradients"],
                  [objective, f"SciPy L-BFGS-B, finite differences, {starts} starts", seconds(r["peer_s"]),
                   f"{r['peer_score_db']:.2f} dB", str(r["peer_evaluations"])],
                  [objective, "ratio (peer time / ours)", times(speedup(r)), "", ""]]
    parts = [table(["objective", "method", "time", "best safe score", "function evaluations"], lines)]
    rendered = rows_of(results, "rendered")
    if rendered:
        grad, refine = rendered[0], rendered[1]
        parts.append(table(["rendered objective", "time"], [
            ["ours: one gradient, `jax.grad`", f"**{seconds(grad['ours_s'])}**"],
            [f"peer: one gradient by {grad['peer']}", seconds(grad["peer_s"])],
            ["ratio (finite differences / `jax.grad`)", times(speedup(grad))],
            [f"ours: {refine['task']}; its objective {refine['objective_start_db']:.2f} -> "
             f"{refine['objective_end_db']:.2f} dB at the best start, on two held-out draws of the tail "
             f"{refine['held_out_start_db']:.2f} -> {refine['held_out_end_db']:.2f} dB",
             f"{seconds(refine['ours_s'])} (compile {compile_time(refine['compile_s'])})"]]))
        parts[-1] = f"What: {grad['measured']}.\n\n" + parts[-1]
    for r in rows_of(results, "search"):  # the default search: the expected-SDR search, then the rendered check
        parts.append(f"What: {r['measured']}.\n\n" + table(["search_pose (`armear optimise-pose`'s default)", "time"], [
            ["the whole search_pose: the expected-SDR search, then the rendered check (compiled)",
             seconds(r["search_pose_s"])],
            [f"ours: {r['task']}, 8 poses per call", f"**{seconds(r['ours_s'])}** "
             f"({r['ms_per_pose_draw']:.0f} ms per pose and draw)"],
            [f"peer: {r['peer']}", seconds(r["peer_s"])],
            ["ratio (loop / batched)", times(speedup(r))],
            [f"chosen: the {r['chosen']} pose, {r['chosen_db']:.2f} dB rendered; the paper's pose "
             f"{r['paper_db']:.2f} dB", ""]]))
    return "\n\n".join(parts)


def realism(results: dict) -> str:
    lines = []
    for r in rows_of(results, "realism"):
        ratio = (times(r["lab_s"] / r["ideal_s"]) if r.get("peer_s") is not None
                 else f"- (LAB capture / one lab RIR: {times(r['lab_s'] / r['lab_rir_s'], bold=False)})")
        lines.append([r["task"], seconds(r["ideal_s"]), seconds(r["lab_s"]), ratio,
                      compile_time(r["first_call_ideal_s"]), compile_time(r["first_call_lab_s"])])
    return table(["row", "ideal", "lab", "lab / ideal", "first call, ideal", "first call, lab"], lines)


STREAM_CHAINS = {  # `bench_streaming`'s chains: name -> label
    "whole": "whole chain (causal masker, SSL, tracker, MVDR)", "masks": "supplied masks (no masker)",
    "no-map": "supplied masks, SSL map off", "no-map-no-refresh": "supplied masks, SSL map and refresh off"}


def share(part: float, whole: float) -> str:
    return f"{seconds(part)} ({100.0 * part / whole:.0f}%)"


def streaming(results: dict) -> str:
    """The stream's real-time factor against the offline pass, the split of its cost, the batch (`bench_streaming`)."""
    stream, parts = rows_of(results, "stream"), []
    if stream:
        first = stream[0]
        parts.append(f"What: {first['audio_s']:.2f} s of 16-channel audio ({first['hops']} hops of 8 ms), "
                     f"{results.get('scene', 'the bench scene')}; masker weights: "
                     f"{results.get('masker_weights', 'not recorded')}. Real-time factor: wall time / audio time "
                     "(target <= 0.25 on the 2-core CPU).")
        lines = []
        for r in stream:
            rtf = f"{r['real_time_factor']:.3f}"
            lines.append([STREAM_CHAINS.get(r["chain"], r["task"]), r["arm"], str(r["chunk_hops"]),
                          seconds(r["ours_s"]), seconds(r["per_hop_s"]), f"**{rtf}**" if r["chain"] == "whole" else rtf,
                          seconds(r.get("peer_s")), times(cost(r), bold=False) if r.get("peer_s") else "",
                          compile_time(r.get("compile_s"))])
        parts.append(table(["stream", "arm", "hops a call", "wall time", "per hop", "real-time factor",
                            "offline pass", "streaming / offline", "first call"], lines))
        per_hop = {(r["chain"], r["arm"], r["chunk_hops"]): r["per_hop_s"] for r in stream}
        split = any(r["chain"] == "no-map-no-refresh" for r in stream)
        lines = []
        for (chain, arm_case, chunk), whole in per_hop.items():
            supplied = per_hop.get(("masks", arm_case, chunk))
            if chain != "whole" or supplied is None:
                continue
            line = [arm_case, str(chunk), seconds(whole), share(whole - supplied, whole)]
            if split:
                no_map, bare = per_hop.get(("no-map", arm_case, chunk)), per_hop.get(("no-map-no-refresh", arm_case,
                                                                                         chunk))
                line += ([share(supplied - no_map, whole), share(no_map - bare, whole), share(bare, whole)]
                         if no_map is not None and bare is not None else ["-", "-", "-"])
            else:
                line.append(share(supplied, whole))
            lines.append(line)
        if lines:
            header = ["arm", "hops a call", "whole chain, per hop", "masker (whole - supplied masks)"]
            header += (["SSL map (supplied - map off)", "weight refresh (map off - both off)",
                        "the rest (analysis, SCMs, tracker, filter, calls)"] if split else
                       ["the rest (SSL, tracker, MVDR, calls)"])
            parts.append(table(header, lines))
    offline = rows_of(results, "offline")
    if offline:
        lines = [[r["task"], seconds(r["ours_s"]), compile_time(r.get("compile_s"))] for r in offline]
        lines.append(["total", f"**{seconds(sum(r['ours_s'] for r in offline))}**", ""])
        parts.append(table(["offline pass of the same recording (the peer)", "time", "first call"], lines))
    batch = rows_of(results, "batch")
    if batch:
        def count(x: float) -> str:
            return f"{x:,.0f}" if x >= 100 else f"{x:.3g}"

        lines = [[str(r["streams"]), str(r["chunk_hops"]), seconds(r["ours_s"]),
                  f"{r['ours_s'] / (r['streams'] * r['audio_s']):.3g}", f"**{count(r['real_time_streams'])}**",
                  times(speedup(r), bold=False),
                  "" if r.get("unbatched_s") is None else times(r["unbatched_s"] / r["ours_s"], bold=False),
                  compile_time(r.get("compile_s"))] for r in batch]
        parts.append(f"What: {batch[0]['measured']}; `jax.vmap` of `streaming.process` (its conds run both "
                     "branches every frame).\n\n"
                     + table(["streams (vmapped)", "hops a call", "wall time", "per-stream real-time factor",
                              "real-time streams sustained", "throughput vs batch 1",
                              "throughput vs one stream unvmapped", "first call"], lines))
    return "\n\n".join(parts)


def summary(loaded: dict[str, dict]) -> str:
    """README.md's headline rows, one per benchmark, each with its own commit and device."""
    picks = [  # (file, predicate, what)
        ("arm_cpu.json", lambda r: r.get("table") == "fk" and "mjx" in r["peer"], "forward kinematics, 256 poses"),
        ("core_cpu.json", lambda r: r["task"].startswith("SRP-PHAT 16 mics, ring") and r.get("variant") ==
         "per-frame map", "SRP-PHAT per-frame map [T, G]"),
        ("core_cpu.json", lambda r: r["task"].startswith("MVDR 16 ch"), "MVDR chain"),
        ("room_cpu.json", lambda r: r["task"].startswith("RIRs for RT60"), "RIRs, default against full ISM"),
        ("room_gpu_h100.json", lambda r: r["task"].startswith("RIRs for RT60"), "RIRs, default against full ISM"),
        ("masker_gpu_h100.json", lambda r: r["task"] == "jax-scan", "mask-network training step (paper config)"),
        ("pose_cpu.json", lambda r: r.get("objective") == "sinr", "pose optimisation (SINR), one pose"),
    ]
    lines = []
    for name, pick, what in picks:
        results = loaded.get(name)
        r = next((r for r in results["rows"] if pick(r)), None) if results else None
        if r is None:
            continue
        ours = {"arm_cpu.json": "chain backend", "masker_gpu_h100.json": "scan backend, float32"}.get(name, "ours")
        lines.append([what, f"{ours} {seconds(r['ours_s'])}", f"{r['peer']} {seconds(r['peer_s'])}",
                      times(speedup(r)), f"{short_commit(results)}, {device(results)}"])
    return ("Headline figures, written by `python -m benchmarks.tables` from `benchmarks/results/` (ratio: the "
            "peer's time over\nours); the full tables, their commands and versions are in `benchmarks/README.md`.\n\n"
            + table(["benchmark", "ours", "peer", "ratio", "commit, device"], lines))


# ------------------------------------------------------------------------------------------------------ blocks


@dataclass(frozen=True)
class Block:
    readme: Path
    files: tuple[str, ...]
    render: Callable
    to_measure: tuple[tuple[str, str], ...] = field(default=())  # (what, command): figures with no JSON yet
    where: str = "the GPU"  # where `to_measure` is to be run
    pending: bool = False  # no results file kept yet: the block says so and lists `to_measure` (set False with it)


STREAMING_CPU = "python -m benchmarks.bench_streaming --split --json benchmarks/results/streaming_cpu.json"
STREAMING_GPU = ("python -m benchmarks.bench_streaming --repeats 3 --batch 1 16 64 256 "
                 "--json benchmarks/results/streaming_gpu_h100.json")
GPU_CORE = "python -m benchmarks.bench_core --repeats 10 --batch 256 --json benchmarks/results/core_gpu_h100.json"
BLOCKS = {
    "core-cpu": Block(BENCH_README, ("core_cpu.json",), core),
    "core-gpu": Block(BENCH_README, ("core_gpu_h100.json",), core, (
        ("the MVDR rows for the SCMs alone and for SCMs, weights and apply, and the GEV, MWF and GEVD-MUSIC rows, "
         "which this GPU run predates; and the run's commit, which it did not record", GPU_CORE),
        ("the batch of 64 mixtures quoted before as 371 mixtures/s, never kept",
         "python -m benchmarks.bench_core --repeats 10 --batch 64 --json "
         "benchmarks/results/core_gpu_h100_batch64.json"),
    )),
    "arm-cpu": Block(BENCH_README, ("arm_cpu.json",), arm),
    "room-cpu": Block(BENCH_README, ("room_cpu.json",), room, (
        ("the batch of 256 scenes (quoted before as 58 scenes/s, before the RIR high-pass), and these tables with "
         "the run's commit", "python -m benchmarks.bench_room --batch 256 --json benchmarks/results/room_cpu.json"),),
        where="this CPU"),
    "room-gpu": Block(BENCH_README, ("room_gpu_h100.json",), room, (
        ("the same tables with the run's commit (not recorded) and after the RIR high-pass (this run predates it)",
         "python -m benchmarks.bench_room --batch 256 --json benchmarks/results/room_gpu_h100.json"),)),
    "masker-cpu": Block(BENCH_README, ("masker_cpu.json",), masker, (
        ("the same table with the run's commit (not recorded)", "python -m benchmarks.bench_masker --hidden 256 "
         "--batch 8 --frames 188 --repeats 3 --json benchmarks/results/masker_cpu.json"),), where="this CPU"),
    "masker-gpu": Block(BENCH_README, ("masker_gpu_h100.json",), masker, (
        ("the same table with the run's commit (not recorded)",
         "python -m benchmarks.bench_masker --json benchmarks/results/masker_gpu_h100.json"),
        ("the cuDNN-against-scan agreement (an accuracy check, no table)",
         "python -m benchmarks.masker_backends --json benchmarks/results/masker_backends_gpu_h100.json"),
    )),
    "vision-cpu": Block(BENCH_README, ("vision_cpu.json",), vision),
    "pose-cpu": Block(BENCH_README, ("pose_cpu.json",), pose),
    "realism-cpu": Block(BENCH_README, ("realism_cpu.json",), realism),
    "streaming-cpu": Block(BENCH_README, ("streaming_cpu.json",), streaming, (
        ("the stream's real-time factor (16 channels, 8 and 32 hops a call, arm still and moving), the split of its "
         "cost and the offline pass", STREAMING_CPU),), where="this CPU"),
    "streaming-gpu": Block(BENCH_README, ("streaming_gpu_h100.json",), streaming, (
        ("one stream on the GPU and real-time streams per GPU for batches of 1, 16, 64 and 256 (`PART=streaming "
         "bash benchmarks/gpu_run.sh`)", STREAMING_GPU),), pending=True),
    "summary": Block(README, ("arm_cpu.json", "core_cpu.json", "room_cpu.json", "room_gpu_h100.json",
                              "masker_gpu_h100.json", "pose_cpu.json"), summary),
}


def markers(name: str) -> tuple[str, str]:
    return f"<!-- bench:{name} -->", f"<!-- /bench:{name} -->"


def load(name: str, results_dir: Path = RESULTS) -> dict | None:
    path = results_dir / name
    return json.loads(path.read_text()) if path.is_file() else None


def render(name: str, results_dir: Path = RESULTS) -> str:
    """The Markdown between the markers of block `name` (without the markers)."""
    spec = BLOCKS[name]
    loaded = {f: load(f, results_dir) for f in spec.files}
    parts = []
    if spec.render is summary:
        parts.append(summary({k: v for k, v in loaded.items() if v is not None}))
    else:
        results = loaded[spec.files[0]]
        if results is None:
            parts.append(f"No results yet (`benchmarks/results/{spec.files[0]}`).")
        else:
            parts += [provenance_line(results, spec.files[0]), spec.render(results)]
    if spec.to_measure:
        parts.append(f"To be measured on {spec.where} (no JSON of it is kept, so no figure of it is given here):\n"
                     + "\n".join(f"- {what}: `{command}`" for what, command in spec.to_measure))
    return "\n\n".join(parts)


def replace_block(text: str, name: str, body: str) -> str:
    """`text` with block `name`'s contents replaced by `body`; ValueError when its markers are missing."""
    start, end = markers(name)
    replaced = _blocks.replace_block(text, start, end, body)
    if replaced is None:
        raise ValueError(f"block {name}: expected one {start} before one {end}")
    return replaced


def current(text: str, name: str) -> str | None:
    """What stands between block `name`'s markers in `text` now, or None without markers."""
    start, end = markers(name)
    if start not in text or end not in text:
        return None
    return text.split(start, 1)[1].split(end, 1)[0].strip("\n")


def stale(results_dir: Path = RESULTS) -> list[str]:
    """Blocks whose README text differs from what their JSON renders (or whose markers are missing)."""
    texts = {}
    out = []
    for name, spec in BLOCKS.items():
        text = texts.setdefault(spec.readme, spec.readme.read_text())
        if current(text, name) != render(name, results_dir):
            out.append(f"{spec.readme.relative_to(ROOT)}: {name}")
    return out


def write_readmes(results_dir: Path = RESULTS) -> list[Path]:
    changed = []
    for readme in dict.fromkeys(spec.readme for spec in BLOCKS.values()):
        text = original = readme.read_text()
        for name, spec in BLOCKS.items():
            if spec.readme == readme:
                text = replace_block(text, name, render(name, results_dir))
        if text != original and _blocks.write_atomic(readme, text):
            changed.append(readme)
    return changed


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="rewrite nothing; exit 1 when a block differs")
    args = parser.parse_args(argv)
    if args.check:
        differ = stale()
        for line in differ:
            print("differs:", line)
        return 1 if differ else 0
    for path in write_readmes():
        print("rewrote", path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
