"""`armear demo` over seeds: how often the whole system succeeds, and what it gains, with the shipped masker.

    python -m studies.demo_seeds --seeds 0-5 --masks dnn,oracle      # writes studies/demo_seeds/results/<realism>/

One row per (seed, masks) in ``results.csv`` (resumable: rows already there are kept), each the demo's own
``summary.json`` (`armear_jax.session_report`) flattened: status, SSL error, face error, SI-SDR at mic 16 and after
the MVDR, and the commit that made it. ``summary.md`` counts successes per mask kind (with a Wilson interval) and
lists the rows. The README's demo section quotes it.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
FIELDS = ("seed", "masks", "status", "ssl_error_deg", "face_error_cm", "mic16_start_db", "mvdr_start_db",
          "mvdr_final_db", "enhanced_at", "commit", "seconds")


def _seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def _row(seed: int, masks: str, summary: dict) -> dict:
    def num(value, scale=1.0):
        return "" if value is None else f"{value * scale:.3f}"

    sdr = summary["si_sdr_db"] or {}
    return dict(seed=seed, masks=masks, status=summary["status"], ssl_error_deg=num(summary["doa"]["error_deg"]),
                face_error_cm=num(summary["face"]["error_m"], 100.0), mic16_start_db=num(sdr.get("mic16_start")),
                mvdr_start_db=num(sdr.get("mvdr_start")), mvdr_final_db=num(sdr.get("mvdr_final")),
                enhanced_at=summary["enhanced_at"], commit=summary["source"]["commit"],
                seconds=num(summary["stage_seconds"].get("total")))


def run(seeds, masks, realism: str, out: Path) -> Path:
    from armear_jax._blocks import write_atomic
    from armear_jax.cli import main

    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.csv"
    rows = list(csv.DictReader(open(path, newline=""))) if path.is_file() else []
    done = {(int(r["seed"]), r["masks"]) for r in rows}
    for seed in seeds:
        for kind in masks:
            if (seed, kind) in done:
                continue
            with tempfile.TemporaryDirectory() as scratch:
                main(["demo", "--seed", str(seed), "--masks", kind, "--realism", realism, "--no-asr",
                      "--out", scratch])
                summary = json.loads((Path(scratch) / "summary.json").read_text())
            rows.append(_row(seed, kind, summary))
            text = io.StringIO()
            writer = csv.DictWriter(text, FIELDS, lineterminator="\n")
            writer.writeheader()
            writer.writerows(rows)
            write_atomic(path, text.getvalue())  # after every run: a kill loses at most the one running
            print(f"seed {seed}, {kind} masks: {rows[-1]['status']}", flush=True)
    write_atomic(out / "summary.md", summarise(rows, realism))
    return path


def summarise(rows, realism: str) -> str:
    from studies.stats import format_interval, scale, wilson

    lines = [f"# `armear demo` over seeds ({realism} realism, no ASR)", "",
             "| masks | ran to the end (`ok`) | seeds |", "|---|---|---|"]
    for kind in sorted({r["masks"] for r in rows}):
        mine = [r for r in rows if r["masks"] == kind]
        ok = sum(r["status"] == "ok" for r in mine)
        rate = scale(wilson(ok, len(mine)), 100)
        lines.append(f"| {kind} | {ok} of {len(mine)}: {format_interval(*rate)} % | {len(mine)} |")
    lines += ["", "| seed | masks | status | SSL error (°) | face error (cm) | mic 16 at start (dB) | MVDR at start (dB) "
              "| output (dB) | output made at | commit |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (int(r["seed"]), r["masks"])):
        cells = [str(r["seed"]), r["masks"], r["status"]] + [
            "–" if r[k] == "" else f"{float(r[k]):.1f}" for k in
            ("ssl_error_deg", "face_error_cm", "mic16_start_db", "mvdr_start_db", "mvdr_final_db")]
        lines.append("| " + " | ".join(cells + [r["enhanced_at"], f"`{r['commit']}`"]) + " |")
    finals = [float(r["mvdr_final_db"]) - float(r["mic16_start_db"]) for r in rows if r["mvdr_final_db"]]
    if finals:
        lines += ["", f"SI-SDR gain of the output over mic 16 at the start pose: median {np.median(finals):.1f} dB "
                      f"over {len(finals)} runs."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studies.demo_seeds", description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", default="0-5", help="seeds, e.g. 0-5 or 0,3,7 (default 0-5)")
    parser.add_argument("--masks", default="dnn,oracle", help="mask kinds, comma-separated (default dnn,oracle)")
    parser.add_argument("--realism", choices=("lab", "ideal"), default="lab")
    parser.add_argument("--out", type=Path, default=None, help="default studies/demo_seeds/results/<realism>")
    args = parser.parse_args(argv)
    masks = [m for m in args.masks.split(",") if m]
    if not set(masks) <= {"dnn", "oracle"}:
        parser.error(f"--masks: expected dnn and/or oracle; got {args.masks!r}")
    path = run(_seeds(args.seeds), masks, args.realism, args.out or HERE / "results" / args.realism)
    print((path.parent / "summary.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
