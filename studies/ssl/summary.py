"""The SSL table (share of mixtures localised within ±15°, the paper's "ER₁₅") and plots, from ``results.csv``."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

PAPER = {"oracle": {-5.0: 89.45, 0.0: 93.78, 5.0: 96.81, 10.0: 98.41},
         "dnn": {-5.0: 79.89, 0.0: 90.43, 5.0: 95.42, 10.0: 98.20}}


def load(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _pct(value: float, digits: int = 1) -> str:
    return "–" if np.isnan(value) else f"{value:.{digits}f} %"


def _rate(rows, column: str) -> tuple[float, int]:
    errors = np.array([float(r[column]) for r in rows if r[column] != ""])
    return (float(np.mean(errors <= 15.0) * 100) if errors.size else float("nan")), int(errors.size)


def table(rows) -> str:
    snrs = sorted({float(r["snr_db"]) for r in rows})
    lines = ["| SNR (dB) | ours, oracle masks | paper, oracle | ours, DNN masks | paper, DNN | plain SRP-PHAT | "
             "pyroomacoustics SRP | mixtures |", "|---|---|---|---|---|---|---|---|"]
    for snr in snrs:
        at = [r for r in rows if float(r["snr_db"]) == snr]
        oracle, n = _rate([r for r in at if r["masks"] == "oracle"], "whitened_error_deg")
        dnn, _ = _rate([r for r in at if r["masks"] == "dnn"], "whitened_error_deg")
        plain, _ = _rate([r for r in at if r["masks"] == "oracle"], "plain_error_deg")
        pra, n_pra = _rate([r for r in at if r["masks"] == "oracle"], "pra_error_deg")
        lines.append(f"| {snr:g} | {_pct(oracle)} | {PAPER['oracle'].get(snr, float('nan')):.2f} % | {_pct(dnn)} | "
                     f"{PAPER['dnn'].get(snr, float('nan')):.2f} % | {_pct(plain)} | {_pct(pra)} ({n_pra}) | {n} |")
    return "\n".join(lines)


def by_direction(rows) -> str:
    """Success rate per speech DoA (oracle and DNN masks, all SNRs): where it fails."""
    doas = sorted({float(r["speech_doa"]) for r in rows})
    head = "| speech DoA | " + " | ".join(f"{d:g}°" for d in doas) + " |"
    lines = [head, "|---|" + "---|" * len(doas)]
    for masks in ("oracle", "dnn"):
        cells = [_rate([r for r in rows if float(r["speech_doa"]) == d and r["masks"] == masks],
                       "whitened_error_deg")[0] for d in doas]
        lines.append(f"| {masks} | " + " | ".join(_pct(c, 0) for c in cells) + " |")
    return "\n".join(lines)


def by_noise(rows) -> str:
    """Success rate per noise type (all SNRs and directions), for every method."""
    kinds = sorted({r["noise"] for r in rows})
    lines = ["| noise | ours, oracle | ours, DNN | plain SRP-PHAT | pyroomacoustics SRP |", "|---|---|---|---|---|"]
    for kind in kinds:
        at = [r for r in rows if r["noise"] == kind]
        cells = [_rate([r for r in at if r["masks"] == "oracle"], "whitened_error_deg")[0],
                 _rate([r for r in at if r["masks"] == "dnn"], "whitened_error_deg")[0],
                 _rate([r for r in at if r["masks"] == "oracle"], "plain_error_deg")[0],
                 _rate([r for r in at if r["masks"] == "oracle"], "pra_error_deg")[0]]
        lines.append(f"| {kind} | " + " | ".join(_pct(c) for c in cells) + " |")
    return "\n".join(lines)


def summarise(path, out: Path) -> str:
    rows = load(path)
    out.mkdir(parents=True, exist_ok=True)
    text = f"""## Localised within ±15° (the paper's ER₁₅), arm in Stat. 1, sub-arrays A+B

{table(rows)}

## By noise type (all SNRs and directions)

{by_noise(rows)}

## By speech direction (all SNRs and noises)

{by_direction(rows)}
"""
    (out / "summary.md").write_text(text)
    _plot(rows, out)
    return text


def _plot(rows, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    snrs = sorted({float(r["snr_db"]) for r in rows})
    fig, ax = plt.subplots(figsize=(6, 4))
    for masks, column, label, style in [("oracle", "whitened_error_deg", "ours, oracle masks", "o-"),
                                        ("dnn", "whitened_error_deg", "ours, DNN masks", "s-"),
                                        ("oracle", "plain_error_deg", "plain SRP-PHAT", "^--"),
                                        ("oracle", "pra_error_deg", "pyroomacoustics SRP", "v--")]:
        values = [_rate([r for r in rows if float(r["snr_db"]) == s and r["masks"] == masks], column)[0] for s in snrs]
        ax.plot(snrs, values, style, label=label)
    for masks, style in (("oracle", "k:"), ("dnn", "k-.")):
        ax.plot(snrs, [PAPER[masks].get(s, np.nan) for s in snrs], style, lw=1, label=f"paper, {masks}")
    ax.set(xlabel="SNR on sub-array A (dB)", ylabel="within ±15° (%)", ylim=(0, 101), title="SSL, arm in Stat. 1")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "ssl_vs_snr.png", dpi=110)
    plt.close(fig)
