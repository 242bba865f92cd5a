"""The minimum-WER table (per device, mask kind and SNR, beside the paper's) and the reference-strategy
comparison (fixed mic 16, the estimated-output-SNR pick, the best reference), from ``results.csv``.

Every WER carries its 95 % cluster-bootstrap interval over the cell's segments (mixtures), every share its
Wilson interval (`studies.stats`)."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from armear_jax.metrics import weighted_mean
from studies import provenance
from studies.enhancement.summary import NAMES, SNRS, load, save_figure
from studies.stats import NAN3, bootstrap_ratio, format_interval, overlap, scale, wilson

ARRAYS = ("optim", "stat_1", "stat_2", "stat_3", "stat_4")
PAPER = {"oracle": {"optim": (7.06, 5.69, 5.34, 5.23), "stat_1": (14.70, 9.85, 7.89, 7.29),
                    "stat_2": (13.59, 9.11, 7.49, 6.95), "stat_3": (13.99, 9.27, 7.68, 7.15),
                    "stat_4": (11.81, 7.64, 6.27, 5.83)},
         "dnn": {"optim": (13.16, 7.47, 5.62, 5.16), "stat_1": (25.58, 14.74, 9.33, 7.03),
                 "stat_2": (23.37, 12.97, 8.25, 6.40), "stat_3": (25.53, 13.74, 8.76, 6.88),
                 "stat_4": (24.40, 11.83, 7.04, 5.74)}}
STRATEGIES = ("mic 16", "estimated SNR", "best (minimum WER)")


def per_mixture(rows) -> dict[tuple, dict]:
    """``{(mixture..., device, masks): {strategy: wer, "words": n, "best_reference": r}}`` over the 16 references.
    Rows without a WER are left out (`skipped` counts them); a mixture is complete with all 16 references."""
    groups = defaultdict(list)
    for r in rows:
        groups[tuple(r[k] for k in ("speech_doa", "segment", "noise_doa", "noise", "snr_db", "device", "masks"))].append(r)
    out = {}
    for key, refs in groups.items():
        refs = [r for r in refs if r["wer"] != ""]
        if not refs:
            continue
        wer = np.array([float(r["wer"]) for r in refs])
        by_ref = {int(r["reference"]): float(r["wer"]) for r in refs}
        picked = [int(r["reference"]) for r in refs if r["estimated_pick"] == "1"]
        out[key] = {"mic 16": by_ref.get(16, np.nan), "estimated SNR": by_ref[picked[0]] if picked else np.nan,
                    "best (minimum WER)": float(wer.min()), "words": float(refs[0]["words"]),
                    "best_reference": int(refs[int(np.argmin(wer))]["reference"]), "complete": len(refs) == 16}
    return out


def skipped(rows) -> int:
    """Rows without a WER (left out of every cell)."""
    return sum(r["wer"] == "" for r in rows)


def _cells(summary: dict, device: str, masks: str, snr: float, strategy: str) -> list[dict]:
    return [v for k, v in summary.items() if k[5] == device and k[6] == masks and float(k[4]) == snr
            and v["complete"] and not np.isnan(v[strategy])]


def mean(summary: dict, device: str, masks: str, snr: float, strategy: str) -> float:
    cells = _cells(summary, device, masks, snr, strategy)
    if not cells:
        return float("nan")
    return 100 * weighted_mean([c[strategy] for c in cells], [c["words"] for c in cells])


def interval(summary: dict, device: str, masks: str, snr: float, strategy: str) -> tuple[float, float, float]:
    """``(WER, low, high)`` in %: the word-weighted WER of `strategy` over the cell's complete mixtures and its
    95 % cluster-bootstrap interval over the mixtures (segments)."""
    cells = _cells(summary, device, masks, snr, strategy)
    if not cells:
        return NAN3
    words = np.array([c["words"] for c in cells])
    return scale(bootstrap_ratio(np.array([c[strategy] for c in cells]) * words, words), 100)


def words_per_cell(summary: dict, masks_kinds=("oracle", "dnn"), strategy: str = STRATEGIES[2]) -> list[float]:
    """The words of each (device, masks, SNR) cell that has mixtures."""
    out = []
    for masks in masks_kinds:
        for d in ARRAYS:
            for snr in SNRS:
                cells = _cells(summary, d, masks, snr, strategy)
                if cells:
                    out.append(sum(c["words"] for c in cells))
    return out


def _counts(summary: dict, masks_kinds, strategy: str, dropped: int) -> str:
    words = words_per_cell(summary, masks_kinds, strategy)
    counted = f"{min(words):.0f} to {max(words):.0f} words per cell (min and max over the cells)" if words else \
        "no cell has a WER"
    return f"WER intervals: cluster bootstrap over segments; {counted}; {dropped} rows without a WER skipped."


def table(summary: dict) -> str:
    lines = ["| masks | SNR (dB) | " + " | ".join(NAMES[d] for d in ARRAYS) + " |", "|---|---|" + "---|" * len(ARRAYS)]
    for masks in ("oracle", "dnn"):
        if not any(k[6] == masks for k in summary):
            continue
        for i, snr in enumerate(SNRS):
            cells = [f"{format_interval(*interval(summary, d, masks, snr, STRATEGIES[2]))} ({PAPER[masks][d][i]:.1f})"
                     for d in ARRAYS]
            lines.append(f"| {masks} | {snr:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def strategies(summary: dict, masks: str = "dnn") -> str:
    lines = ["| device | SNR (dB) | " + " | ".join(STRATEGIES) + " | mic 16 is the best reference |",
             "|---|---|---|---|---|---|"]
    for d in ARRAYS:
        for snr in SNRS:
            cells = [interval(summary, d, masks, snr, s) for s in STRATEGIES]
            at = [v for k, v in summary.items() if k[5] == d and k[6] == masks and float(k[4]) == snr and v["complete"]]
            share = scale(wilson(sum(v["mic 16"] <= v["best (minimum WER)"] for v in at), len(at)), 100)
            lines.append(f"| {NAMES[d]} | {snr:g} | " + " | ".join(f"{format_interval(*c)} %" for c in cells)
                         + f" | {format_interval(*share, digits=0)} % |")
    return "\n".join(lines)


def _versus(a, b) -> str:
    """The pairs of WERs with their intervals, and at how many of them the intervals overlap."""
    flags = [None if np.isnan(x[0]) or np.isnan(y[0]) else overlap(x, y) for x, y in zip(a, b)]
    pairs = ", ".join(f"{format_interval(*x)} vs {format_interval(*y)} %" for x, y in zip(a, b))
    words = ", ".join("–" if f is None else "overlap" if f else "apart" for f in flags)
    known = sum(f is not None for f in flags)
    return f"{pairs}; intervals overlap at {sum(f is True for f in flags)} of {known} ({words})"


def claims(summary: dict, stale: str | None = None) -> list[str]:
    """The paper's minimum-WER findings on our rows, with whether the 95 % intervals of the compared WERs
    overlap; with `stale` (the reason the results are stale) one line saying they are not checked."""
    if stale:
        return [provenance.not_checked(stale)]
    out = []
    for masks in ("oracle", "dnn"):
        if not any(k[6] == masks for k in summary):
            continue
        minima = {d: [interval(summary, d, masks, snr, STRATEGIES[2]) for snr in SNRS] for d in ARRAYS}
        statics = [min((minima[f"stat_{k}"][i] for k in (1, 2, 3, 4)), key=lambda c: c[0]) for i in range(len(SNRS))]
        lowest = [minima["optim"][i][0] <= statics[i][0] for i in range(len(SNRS))]
        fixed = [interval(summary, "optim", masks, snr, "mic 16") for snr in SNRS]
        beats = [f[0] <= s[0] for f, s in zip(fixed, statics)]
        pairs = ", ".join(f"{o[0]:.1f} vs {s[0]:.1f} %" for o, s in zip(minima["optim"], statics))
        out.append(f"- {masks} masks: Optim.'s minimum WER is the lowest (or tied) at {sum(lowest)} of 4 SNRs "
                   f"(Optim. vs the best static array: {pairs}; with intervals {_versus(minima['optim'], statics)}); "
                   f"Optim. with mic 16 fixed is at or below the best static array's minimum at {sum(beats)} of 4 SNRs "
                   f"({', '.join(f'{f[0]:.1f} vs {s[0]:.1f} %' for f, s in zip(fixed, statics))}; with intervals "
                   f"{_versus(fixed, statics)}).")
    return out


def plot(summary: dict, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    masks_present = [m for m in ("oracle", "dnn") if any(k[6] == m for k in summary)]
    fig, axes = plt.subplots(1, len(masks_present), figsize=(6 * len(masks_present), 4.2), squeeze=False)
    for ax, masks in zip(axes[0], masks_present):
        for d in ARRAYS:
            ax.plot(SNRS, [mean(summary, d, masks, s, STRATEGIES[2]) for s in SNRS], "o-", label=f"{NAMES[d]}, min",
                    lw=2.5 if d == "optim" else 1.2)
        ax.plot(SNRS, [mean(summary, "optim", masks, s, "mic 16") for s in SNRS], "k:", label="Optim., mic 16")
        ax.plot(SNRS, PAPER[masks]["optim"], "k--", lw=1, label="paper, Optim., min")
        ax.set_xlabel("input SNR (dB)")
        ax.set_ylabel("WER (%)")
        ax.set_title(f"minimum WER over the 16 references, {masks} masks", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return save_figure(fig, out / "min_wer_vs_snr.png")


def summarise(path, out: Path, allow_stale: bool = False) -> str:
    """Write ``summary.md`` and the plot into `out`; return the Markdown (`provenance.summary_target`: stale
    results get the stale header and no claim checks, unless `allow_stale`)."""
    rows = load(path)
    out, reason = provenance.summary_target(path, out, "min_wer")
    summary, dropped = per_mixture(rows), skipped(rows)
    mixtures = len({k[:5] for k in summary})
    masks_kinds = [m for m in ("oracle", "dnn") if any(k[6] == m for k in summary)]
    text = "\n\n".join([part for part in [
        provenance.stale_header(reason),
        f"# Minimum WER over the reference channels: {mixtures} mixtures x 5 arrays x 16 references",
        "Word-weighted WER in %, each cell ours [95 % cluster-bootstrap interval over the cell's segments] "
        "(the paper's):", table(summary), _counts(summary, masks_kinds, STRATEGIES[2], dropped),
        "Reference strategies (DNN masks): fixed mic 16, the estimated-output-SNR pick, the best of the 16 "
        "(WER with its 95 % interval; the share with its Wilson interval):",
        strategies(summary), _counts(summary, ("dnn",), STRATEGIES[0], dropped),
        "Claim checks:\n" + "\n".join(claims(summary, None if allow_stale else reason)),
        f"![minimum WER]({plot(summary, out).name})"] if part])
    (out / "summary.md").write_text(text + "\n")
    return text
