"""What realism changes: the SSL and enhancement quick grids under `ideal`, `lab` and each effect alone.

    python -m studies.realism_tables [--out studies/realism_summary.md] [--readmes]

Reads ``studies/ssl/results/quick*/results.csv`` and ``studies/enhancement/results/quick*/results.csv`` (the folders
`studies.folders.results_dir` names: ``quick`` = ideal, ``quick-lab``, ``quick-ideal-plus-EFFECT``) and writes
the ideal / lab / paper tables, the sensitivity tables (each effect alone on top of ideal) and the claim checks.
A folder that does not exist yet shows as "not run".
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from armear_jax._blocks import replace_block, write_atomic
from armear_jax.room.realism import EFFECTS
from studies.folders import results_dir
from studies.enhancement import summary as E
from studies.ssl import summary as S

HERE = Path(__file__).parent
RUNS = ("ideal", "lab") + tuple(f"ideal+{effect}" for effect in EFFECTS)
STATIC = ("stat_1", "stat_2", "stat_3", "stat_4")


def _rows(study: str, realism: str) -> list[dict] | None:
    path = results_dir(HERE / study, "quick", realism) / "results.csv"
    return S.load(path) if path.exists() else None


def _commit(study: str, realism: str) -> str:
    marker = results_dir(HERE / study, "quick", realism) / "realism.json"
    return json.loads(marker.read_text()).get("commit", "") if marker.exists() else ""


def _errors(rows, masks: str, snr: float | None = None) -> np.ndarray:
    return np.array([float(r["whitened_error_deg"]) for r in rows if r["masks"] == masks
                     and (snr is None or float(r["snr_db"]) == snr)])


def _er15(rows, masks: str, snr: float | None = None) -> float:
    e = _errors(rows, masks, snr)
    return float(np.mean(e <= 15.0) * 100) if e.size else float("nan")


def ssl_table(runs: dict) -> str:
    """ER₁₅ (%) per SNR: ideal, lab and the paper, oracle and DNN masks; with the median and 95th-percentile error."""
    ideal, lab = runs.get("ideal"), runs.get("lab")
    lines = ["| SNR (dB) | oracle: ideal | oracle: lab | oracle: paper | DNN: ideal | DNN: lab | DNN: paper | "
             "oracle error, median / 95th pct (deg): ideal | lab |", "|---|---|---|---|---|---|---|---|---|"]
    for snr in S.PAPER["oracle"]:
        cells = []
        for masks in ("oracle", "dnn"):
            cells += [_pct(_er15(ideal, masks, snr)) if ideal else "not run",
                      _pct(_er15(lab, masks, snr)) if lab else "not run", f"{S.PAPER[masks][snr]:.2f} %"]
        for rows in (ideal, lab):
            e = _errors(rows, "oracle", snr) if rows else np.array([])
            cells.append(f"{np.median(e):.1f} / {np.percentile(e, 95):.1f}" if e.size else "not run")
        lines.append(f"| {snr:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def ssl_sensitivity(runs: dict, snr: float = -5.0) -> str:
    """At one SNR (every run has it; the sensitivity runs have only -5 dB): ER₁₅ and the oracle-mask errors."""
    lines = [f"| realism | ER₁₅ oracle | ER₁₅ DNN | oracle error median / 95th pct / max (deg) | "
             f"DNN error median / 95th pct (deg) | mixtures |", "|---|---|---|---|---|---|"]
    for name in RUNS:
        rows = runs.get(name)
        e, d = (_errors(rows, m, snr) if rows else np.array([]) for m in ("oracle", "dnn"))
        if not e.size:
            lines.append(f"| {name} | not run | | | | |")
            continue
        lines.append(f"| {name} | {_pct(_er15(rows, 'oracle', snr))} | {_pct(_er15(rows, 'dnn', snr))} | "
                     f"{np.median(e):.1f} / {np.percentile(e, 95):.1f} / {e.max():.1f} | "
                     f"{np.median(d):.1f} / {np.percentile(d, 95):.1f} | {e.size} |")
    return "\n".join(lines)


def enhancement_table(runs: dict, metric: str) -> str:
    """Optim., the best static array and the shotgun per SNR: ideal / lab / paper (paper only for the image)."""
    ideal, lab = runs.get("ideal"), runs.get("lab")
    lines = [f"| masks | SNR (dB) | Optim.: ideal | lab | paper | best static: ideal | lab | paper | "
             f"Shot.: ideal | lab | paper |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for masks in ("oracle", "dnn"):
        got = {name: E.means(rows, metric, masks) for name, rows in (("ideal", ideal), ("lab", lab)) if rows}
        paper = E.PAPER.get(("si_sdr", masks), {})  # the paper's one SI-SDR table, beside both references
        for i, snr in enumerate(E.SNRS):
            cells = []
            for device in ("optim", "best_static", "shotgun"):
                for name in ("ideal", "lab"):
                    if name not in got or (device == "shotgun" and masks != "dnn"):
                        cells.append("–" if name in got else "not run")
                        continue
                    means = got[name]
                    value = max(means[d][i] for d in STATIC) if device == "best_static" else means[device][i]
                    cells.append(f"{value:.1f}")
                if device == "best_static":
                    values = [paper[d][i] for d in STATIC if d in paper]
                    cells.append(f"{max(values):.1f}" if values else "–")
                else:
                    cells.append(f"{paper[device][i]:.1f}" if device in paper else "–")
            lines.append(f"| {masks} | {snr:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def enhancement_sensitivity(runs: dict, snr: float = -5.0, groups: int = 3) -> str:
    """At one SNR, on the first `groups` groups of the quick grid (the sensitivity runs' `--limit 3`): Optim.'s
    SI-SDR (image and filtered), its lead over the best static array, the shotgun."""
    from studies.enhancement.run import QUICK

    i = E.SNRS.index(snr)
    chosen = {(float(s), float(d), k) for s, d, k in QUICK[:groups]}
    runs = {name: [r for r in rows if (float(r["speech_doa"]), float(r["noise_doa"]), r["noise"]) in chosen]
            for name, rows in runs.items()}
    lines = ["| realism | Optim. oracle: image / filtered (dB) | Optim. DNN: image / filtered | Optim. minus best "
             "static array: oracle / DNN (image) | Shot. (image) | mixtures |", "|---|---|---|---|---|---|"]
    for name in RUNS:
        rows = runs.get(name)
        if not rows or np.isnan(E.means(rows, "si_sdr", "oracle")["optim"][i]):
            lines.append(f"| {name} | not run | | | | |")
            continue
        count = sum(1 for r in rows if r["device"] == "optim" and r["masks"] == "oracle" and float(r["snr_db"]) == snr)
        cells, gaps = [], []
        for masks in ("oracle", "dnn"):
            image, filtered = (E.means(rows, m, masks) for m in ("si_sdr", "si_sdr_filtered"))
            cells.append(f"{image['optim'][i]:.1f} / {filtered['optim'][i]:.1f}")
            gaps.append(f"{image['optim'][i] - max(image[d][i] for d in STATIC):+.1f}")
        shotgun = E.means(rows, "si_sdr", "dnn")["shotgun"][i]
        lines.append(f"| {name} | {cells[0]} | {cells[1]} | {' / '.join(gaps)} | {shotgun:.1f} | {count} |")
    return "\n".join(lines)


def _pct(value: float) -> str:
    return "–" if np.isnan(value) else f"{value:.1f} %"


def summarise() -> str:
    ssl = {name: rows for name in RUNS if (rows := _rows("ssl", name)) is not None}
    enh = {name: rows for name in RUNS if (rows := _rows("enhancement", name)) is not None}
    made = "; ".join(f"{study} {name}: {_commit(study, name) or 'before the marker'}"
                     for study, runs in (("ssl", ssl), ("enhancement", enh)) for name in runs)
    return f"""# What realism changes (quick grids)

Made by `python -m studies.realism_tables` from the results folders of `studies/ssl` and `studies/enhancement`
(`quick` = ideal, `quick-lab`, `quick-ideal-plus-EFFECT`: one effect alone on top of ideal; docs/realism.md).
Commits that started each run: {made}.

## SSL: share localised within ±15° (ER₁₅), arm in Stat. 1, sub-arrays A+B, broadband noises

{ssl_table(ssl)}

Sensitivity at -5 dB, each effect alone on top of `ideal` (the runs `--realism ideal+EFFECT --snrs -5`):

{ssl_sensitivity(ssl)}

## Enhancement: SI-SDR (dB) against the speech image at mic 16

{enhancement_table(enh, "si_sdr")}

## Enhancement: SI-SDR (dB) against the beamformed (filtered) speech image

{enhancement_table(enh, "si_sdr_filtered")}

Sensitivity at -5 dB on the quick grid's first three groups (drill, engine, electric noise), each effect alone on
top of `ideal` (`--realism ideal+EFFECT --snrs -5 --no-asr --limit 3`):

{enhancement_sensitivity(enh)}
"""


def blocks() -> dict[str, str]:
    """The tables the study READMEs carry, by block name."""
    ssl = {name: rows for name in RUNS if (rows := _rows("ssl", name)) is not None}
    enh = {name: rows for name in RUNS if (rows := _rows("enhancement", name)) is not None}
    return {"ssl_table": ssl_table(ssl), "ssl_sensitivity": ssl_sensitivity(ssl),
            "enhancement_tables": "SI-SDR (dB) against the speech image at mic 16 (the paper's one SI-SDR table beside "
                                  "both references):\n\n" + enhancement_table(enh, "si_sdr")
                                  + "\n\nSI-SDR (dB) against the beamformed (filtered) speech image:\n\n"
                                  + enhancement_table(enh, "si_sdr_filtered"),
            "enhancement_sensitivity": enhancement_sensitivity(enh)}


def update_readmes() -> list[Path]:
    """Rewrite each ``<!-- realism:NAME -->`` ... ``<!-- /realism:NAME -->`` block of the SSL and enhancement
    READMEs with the table of that name (atomically); returns the files changed."""
    tables, changed = blocks(), []
    for readme in (HERE / "ssl" / "README.md", HERE / "enhancement" / "README.md"):
        text = original = readme.read_text()
        for name, table in tables.items():
            start, end = f"<!-- realism:{name} -->", f"<!-- /realism:{name} -->"
            text = replace_block(text, start, end, table) or text
        if text != original and write_atomic(readme, text):
            changed.append(readme)
    return changed


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=HERE / "realism_summary.md")
    parser.add_argument("--readmes", action="store_true", help="also rewrite the tables in the study READMEs")
    args = parser.parse_args(argv)
    text = summarise()
    write_atomic(args.out, text)
    print(text)
    if args.readmes:
        print("updated " + ", ".join(str(p) for p in update_readmes()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
