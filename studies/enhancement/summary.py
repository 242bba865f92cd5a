"""The enhancement tables (SI-SDR and WER per device, mask kind and SNR, beside the paper's), the claim
checks computed from the rows, and the plots, from ``results.csv``.

Every cell carries its 95 % interval: SI-SDR a bootstrap of the duration-weighted mean over the cell's mixtures,
WER a cluster bootstrap of the word-weighted WER over its segments (`studies.stats`)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from armear_jax.metrics import weighted_mean
from studies import provenance
from studies.stats import NAN3, bootstrap_mean, bootstrap_ratio, format_interval, overlap, scale

NAMES = {"optim": "Optim.", "stat_1": "Stat. 1", "stat_2": "Stat. 2", "stat_3": "Stat. 3", "stat_4": "Stat. 4",
         "shotgun": "Shot."}
SNRS = (-5.0, 0.0, 5.0, 10.0)
# The paper's Tables (SI-SDR in dB, WER in %), per mask kind and device, at SNR -5, 0, 5, 10 dB.
PAPER = {
    ("si_sdr", "oracle"): {"optim": (19.31, 23.22, 27.07, 30.90), "stat_1": (16.58, 20.41, 24.13, 27.86),
                           "stat_2": (16.65, 20.47, 24.24, 28.02), "stat_3": (16.93, 20.89, 24.81, 28.78),
                           "stat_4": (17.12, 21.08, 24.96, 28.86)},
    ("si_sdr", "dnn"): {"optim": (18.51, 22.95, 27.09, 31.00), "stat_1": (15.56, 20.44, 24.78, 28.81),
                        "stat_2": (15.56, 20.31, 24.68, 28.83), "stat_3": (16.05, 20.71, 25.09, 29.36),
                        "stat_4": (16.32, 20.94, 25.25, 29.43), "shotgun": (0.11, 3.67, 7.72, 12.13)},
    ("wer", "oracle"): {"optim": (10.01, 8.32, 7.84, 7.62), "stat_1": (22.70, 16.53, 13.66, 12.73),
                        "stat_2": (22.17, 15.69, 12.81, 11.87), "stat_3": (24.46, 17.68, 14.57, 13.35),
                        "stat_4": (19.77, 13.16, 11.23, 10.68)},
    ("wer", "dnn"): {"optim": (17.34, 10.46, 8.04, 7.35), "stat_1": (36.79, 22.78, 15.60, 11.99),
                     "stat_2": (34.68, 21.98, 15.00, 11.59), "stat_3": (39.11, 24.78, 16.74, 12.99),
                     "stat_4": (36.13, 19.20, 12.44, 10.50), "shotgun": (40.35, 25.24, 16.21, 11.39)},
}
COLUMNS = {"si_sdr": "si_sdr_db", "si_sdr_filtered": "si_sdr_filtered_db", "wer": "wer"}
LABELS = {"si_sdr": "SI-SDR", "si_sdr_filtered": "SI-SDR against the beamformed speech", "wer": "WER"}


def load(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _rows_of(rows, device: str, masks: str, snr: float) -> list[dict]:
    kind = "none" if device == "shotgun" else masks
    return [r for r in rows if r["device"] == device and r["masks"] == kind and float(r["snr_db"]) == snr]


def mean(rows, metric: str) -> float:
    """Duration-weighted SI-SDR (dB) or word-weighted WER (%) of `rows`, the paper's averages; nan if none."""
    column = COLUMNS[metric]
    rows = [r for r in rows if r[column] != ""]
    if not rows:
        return float("nan")
    weight = "words" if metric == "wer" else "seconds"
    value = weighted_mean([float(r[column]) for r in rows], [float(r[weight]) for r in rows])
    return value * 100 if metric == "wer" else value


def means(rows, metric: str, masks: str) -> dict[str, list[float]]:
    """``{device: [mean at each SNR]}`` (the shotgun only with the DNN rows, as the paper)."""
    devices = [d for d in NAMES if d != "shotgun" or masks == "dnn"]
    return {d: [mean(_rows_of(rows, d, masks, snr), metric) for snr in SNRS] for d in devices}


def interval(rows, metric: str) -> tuple[float, float, float]:
    """``(mean, low, high)``: `mean` of `rows` with its 95 % interval, a bootstrap over the rows (mixtures) of
    the duration-weighted SI-SDR, or a cluster bootstrap over segments of the word-weighted WER (%). Rows
    without a value are skipped; none left gives NaNs."""
    column = COLUMNS[metric]
    rows = [r for r in rows if r[column] != ""]
    if not rows:
        return NAN3
    values = np.array([float(r[column]) for r in rows])
    strata = noise_strata(rows)
    if metric == "wer":
        words = np.array([float(r["words"]) for r in rows])
        return scale(bootstrap_ratio(values * words, words, strata=strata), 100)
    return bootstrap_mean(values, weights=[float(r["seconds"]) for r in rows], strata=strata)


def noise_strata(rows) -> list[str] | None:
    """The rows' noise types as bootstrap strata when the cell holds each of them at least twice (the stratified
    "wer" grid: resampled within each type, as the design fixed their shares); else None (one row per type, as
    in the quick grid, leaves nothing to resample within a type)."""
    labels = [r["noise"] for r in rows]
    counts = {label: labels.count(label) for label in set(labels)}
    return labels if len(counts) > 1 and min(counts.values()) >= 2 else None


def intervals(rows, metric: str, masks: str) -> dict[str, list[tuple[float, float, float]]]:
    """``{device: [(mean, low, high) at each SNR]}``, the devices of `means`."""
    devices = [d for d in NAMES if d != "shotgun" or masks == "dnn"]
    return {d: [interval(_rows_of(rows, d, masks, snr), metric) for snr in SNRS] for d in devices}


def _cell(value, paper: float | None) -> str:
    """``ours [low, high] (paper's)``; `value` a number or a ``(mean, low, high)``."""
    value = tuple(value) if isinstance(value, (tuple, list)) else (value, np.nan, np.nan)
    ours = format_interval(*value)
    return ours if paper is None else f"{ours} ({paper:.1f})"


class _Cells:
    """The intervals of one table of rows, computed once per (metric, masks)."""

    def __init__(self, rows):
        self.rows, self._got = rows, {}

    def __call__(self, metric: str, masks: str) -> dict[str, list[tuple[float, float, float]]]:
        if (metric, masks) not in self._got:
            self._got[metric, masks] = intervals(self.rows, metric, masks)
        return self._got[metric, masks]


def table(rows, metric: str, cells: _Cells | None = None) -> str:
    """Markdown: one line per (masks, SNR), one column per device, ours [95 % interval] (paper's) in each cell."""
    cells = cells or _Cells(rows)
    head = "| masks | SNR (dB) | " + " | ".join(NAMES.values()) + " |"
    lines = [head, "|---|---|" + "---|" * len(NAMES)]
    for masks in ("oracle", "dnn"):
        ours = cells(metric, masks)
        paper = PAPER.get((metric, masks), {})
        for i, snr in enumerate(SNRS):
            row = [_cell(ours[d][i], paper.get(d, (None,) * 4)[i]) if d in ours else "–" for d in NAMES]
            lines.append(f"| {masks} | {snr:g} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def wer_counts(rows) -> str:
    """Under the WER table: the words per cell (min and max over the cells that have a WER) and the rows
    skipped for want of one."""
    words, skipped = [], 0
    for masks in ("oracle", "dnn"):
        for d in NAMES:
            if d == "shotgun" and masks != "dnn":
                continue
            for snr in SNRS:
                at = _rows_of(rows, d, masks, snr)
                skipped += sum(r["wer"] == "" for r in at)
                if any(r["wer"] != "" for r in at):
                    words.append(sum(float(r["words"]) for r in at if r["wer"] != ""))
    counted = f"{min(words):.0f} to {max(words):.0f} words per cell (min and max over the cells)" if words else \
        "no cell has a WER"
    kinds = {noise_strata(_rows_of(rows, d, masks, snr)) is not None for masks in ("oracle", "dnn") for d in NAMES
             for snr in SNRS if _rows_of(rows, d, masks, snr)}
    how = {frozenset({True}): "stratified by noise type (each type's segments resampled within it)",
           frozenset({False}): "over segments"}.get(frozenset(kinds), "stratified by noise type where a cell holds "
                                                                      "each type twice, else over segments")
    return f"WER intervals: cluster bootstrap {how}; {counted}; {skipped} rows without a WER skipped."


def _pairs(a, b) -> str:
    return ", ".join(f"{format_interval(*x)} vs {format_interval(*y)}" for x, y in zip(a, b))


def _overlaps(a, b) -> str:
    """How many of the pairs of intervals overlap, and which ("–" for a pair with a missing value)."""
    known = [not (np.isnan(x[0]) or np.isnan(y[0])) for x, y in zip(a, b)]
    flags = [overlap(x, y) if k else None for x, y, k in zip(a, b, known)]
    words = ", ".join("–" if f is None else "overlap" if f else "apart" for f in flags)
    return f"{sum(f is True for f in flags)} of {sum(known)} ({words})"


def claims(rows, stale: str | None = None, cells: _Cells | None = None) -> list[str]:
    """The paper's findings checked on our rows, one line each, with the numbers behind the verdict and whether
    the 95 % intervals of the two means compared overlap (apart: a difference at that level; overlapping: not
    shown). With `stale` (the reason the results are stale) one line saying they are not checked."""
    if stale:
        return [provenance.not_checked(stale)]
    cells = cells or _Cells(rows)
    out = []
    for metric, better in (("si_sdr", max), ("si_sdr_filtered", max), ("wer", min)):
        for masks in ("oracle", "dnn"):
            got = cells(metric, masks)
            m = {d: [c[0] for c in v] for d, v in got.items()}
            arrays = {d: v for d, v in m.items() if d != "shotgun"}
            if all(np.isnan(v).all() for v in arrays.values()):
                continue
            others = np.array([arrays[d] for d in arrays if d != "optim"])
            wins = (np.array(arrays["optim"]) >= np.nanmax(others, 0)) if better is max else (
                np.array(arrays["optim"]) <= np.nanmin(others, 0))
            rival_of = [[d for d in arrays if d != "optim"][int(k)] for k in (
                np.nanargmax(others, 0) if better is max else np.nanargmin(others, 0))]
            rivals = [got[d][i] for i, d in enumerate(rival_of)]
            statics = np.array([arrays[f"stat_{k}"] for k in (1, 2, 3, 4)])
            spread = np.nanmax(statics, 0) - np.nanmin(statics, 0)
            unit = "points" if metric == "wer" else "dB"
            out.append(f"- {LABELS[metric]}, {masks} masks: Optim. best (or tied) at "
                       f"{int(sum(wins))} of 4 SNRs ({', '.join('yes' if w else 'no' for w in wins)}); the static arrays "
                       f"span {', '.join(f'{s:.1f}' for s in spread)} {unit} at -5/0/5/10 dB. Optim. against the best "
                       f"other array ({', '.join(NAMES[d] for d in rival_of)}): {_pairs(got['optim'], rivals)}; "
                       f"intervals overlap at {_overlaps(got['optim'], rivals)} SNRs.")
    for metric in ("si_sdr", "wer"):
        got = cells(metric, "dnn")
        m = {d: [c[0] for c in v] for d, v in got.items()}
        if "shotgun" in m and not np.isnan(m["shotgun"]).all():
            ahead = [(o > s) if metric == "si_sdr" else (o < s) for o, s in zip(m["optim"], m["shotgun"])]
            out.append(f"- {LABELS[metric]}, Optim. (DNN masks) against the shotgun: ahead at {sum(ahead)} of 4 SNRs "
                       f"({', '.join(f'{o:.1f} vs {s:.1f}' for o, s in zip(m['optim'], m['shotgun']))}); intervals "
                       f"{_pairs(got['optim'], got['shotgun'])}, overlapping at "
                       f"{_overlaps(got['optim'], got['shotgun'])} SNRs.")
    for metric in ("si_sdr", "wer"):
        o, d = cells(metric, "oracle")["optim"], cells(metric, "dnn")["optim"]
        gap = np.abs(np.array([c[0] for c in o]) - np.array([c[0] for c in d]))
        out.append(f"- {LABELS[metric]} of Optim., |oracle - DNN| at -5/0/5/10 dB: "
                   f"{', '.join(f'{g:.1f}' for g in gap)}; the two intervals overlap at {_overlaps(o, d)} SNRs.")
    return out


def plot(rows, out: Path, cells: _Cells | None = None) -> Path:
    """SI-SDR (both references) and WER against SNR per device; shaded: the 95 % intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5), sharex=True)
    for col, metric in enumerate(("si_sdr", "si_sdr_filtered", "wer")):
        for row, masks in enumerate(("oracle", "dnn")):
            ax = axes[row, col]
            for device, got in (cells or _Cells(rows))(metric, masks).items():
                got = np.array(got)  # [SNR, (mean, low, high)]
                line, = ax.plot(SNRS, got[:, 0], "o-", label=NAMES[device], lw=2.5 if device == "optim" else 1.2)
                ax.fill_between(SNRS, got[:, 1], got[:, 2], color=line.get_color(), alpha=0.12, lw=0)
                paper = PAPER.get((metric, masks), {}).get(device)
                if paper is not None and device == "optim":
                    ax.plot(SNRS, paper, "k--", lw=1, label="paper, Optim.")
            label = {"si_sdr": "SI-SDR (dB), reference: speech image at mic 16",
                     "si_sdr_filtered": "SI-SDR (dB), reference: beamformed speech",
                     "wer": "WER (%)"}[metric]
            ax.set_title(f"{masks} masks", fontsize=10)
            ax.set_ylabel(label, fontsize=9)
            ax.grid(alpha=0.3)
            if row == 1:
                ax.set_xlabel("input SNR on sub-array A (dB)")
    axes[1, 0].legend(fontsize=8)
    return save_figure(fig, out / "metrics_vs_snr.png")


def save_figure(fig, path: Path) -> Path:
    """Lay out, write (110 dpi) and close `fig`; returns `path`."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _beamformer(path) -> str:
    from studies.folders import methods_of

    name = methods_of(Path(path).parent, {"beamformer": "mvdr"})["beamformer"]
    return name.upper() + (" (the paper's)" if name == "mvdr" else "")


def summarise(path, out: Path, allow_stale: bool = False) -> str:
    """Write ``summary.md`` and the plot into `out`; return the Markdown (`provenance.summary_target`: stale
    results get the stale header and no claim checks, unless `allow_stale`)."""
    rows = load(path)
    out, reason = provenance.summary_target(path, out, "enhancement")
    cells = _Cells(rows)
    mixtures = len({tuple(r[k] for k in ("speech_doa", "segment", "noise_doa", "noise", "snr_db")) for r in rows})
    text = "\n\n".join([part for part in [
        provenance.stale_header(reason),
        f"# Enhancement: {mixtures} mixtures x 6 devices ({len(rows)} rows), beamformer {_beamformer(path)}",
        "Each cell: ours [95 % bootstrap interval over the cell's mixtures] (the paper's). SI-SDR in dB against "
        "the speech image at mic 16 (duration-weighted):",
        table(rows, "si_sdr", cells),
        "SI-SDR in dB against the beamformed speech image w^H x (only noise and artefacts count as error):",
        table(rows, "si_sdr_filtered", cells),
        "WER in % (Whisper base, word-weighted, clipped at 100 % per segment):",
        table(rows, "wer", cells),
        wer_counts(rows),
        "Claim checks:\n" + "\n".join(claims(rows, None if allow_stale else reason, cells)),
        f"![metrics]({plot(rows, out, cells).name})",
    ] if part])
    (out / "summary.md").write_text(text + "\n")
    return text
