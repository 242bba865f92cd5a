"""The SSL table (share of mixtures localised within ±15°, the paper's "ER₁₅") and plots, from ``results.csv``.

Every rate carries its 95 % Wilson interval over the mixtures of its cell (`studies.stats.wilson`)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from studies import provenance
from studies.stats import format_interval, overlap, scale, wilson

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


def er15(rows, column: str) -> tuple[float, float, float, int]:
    """``(rate, low, high, n)``: the share (%) of the `n` rows with a `column` error within ±15° and its 95 %
    Wilson interval; rows without the column's value (pyroomacoustics skipped) do not count."""
    errors = np.array([float(r[column]) for r in rows if r[column] != ""])
    return (*scale(wilson(int(np.sum(errors <= 15.0)), errors.size), 100), int(errors.size))


def _ci(rate: tuple, digits: int = 1) -> str:
    """A rate with its interval, "98.1 [90.2, 99.7] %" ("–" with no rows)."""
    text = format_interval(*rate[:3], digits=digits)
    return text if text == "–" else text + " %"


def table(rows) -> str:
    snrs = sorted({float(r["snr_db"]) for r in rows})
    lines = ["| SNR (dB) | ours, oracle masks | paper, oracle | ours, DNN masks | paper, DNN | plain SRP-PHAT | "
             "pyroomacoustics SRP | mixtures |", "|---|---|---|---|---|---|---|---|"]
    for snr in snrs:
        at = [r for r in rows if float(r["snr_db"]) == snr]
        oracle = er15([r for r in at if r["masks"] == "oracle"], "whitened_error_deg")
        dnn = er15([r for r in at if r["masks"] == "dnn"], "whitened_error_deg")
        plain = er15([r for r in at if r["masks"] == "oracle"], "plain_error_deg")
        pra = er15([r for r in at if r["masks"] == "oracle"], "pra_error_deg")
        lines.append(f"| {snr:g} | {_ci(oracle)} | {PAPER['oracle'].get(snr, float('nan')):.2f} % | {_ci(dnn)} | "
                     f"{PAPER['dnn'].get(snr, float('nan')):.2f} % | {_ci(plain)} | {_ci(pra)} ({pra[3]}) | "
                     f"{oracle[3]} |")
    return "\n".join(lines)


def by_direction(rows) -> str:
    """Success rate per speech DoA (oracle and DNN masks, all SNRs): where it fails."""
    doas = sorted({float(r["speech_doa"]) for r in rows})
    head = "| speech DoA | " + " | ".join(f"{d:g}°" for d in doas) + " |"
    lines = [head, "|---|" + "---|" * len(doas)]
    for masks in ("oracle", "dnn"):
        cells = [er15([r for r in rows if float(r["speech_doa"]) == d and r["masks"] == masks],
                      "whitened_error_deg") for d in doas]
        lines.append(f"| {masks} | " + " | ".join(_ci(c, 0) for c in cells) + " |")
    return "\n".join(lines)


def by_noise(rows) -> str:
    """Success rate per noise type (all SNRs and directions), for every method."""
    kinds = sorted({r["noise"] for r in rows})
    lines = ["| noise | ours, oracle | ours, DNN | plain SRP-PHAT | pyroomacoustics SRP |", "|---|---|---|---|---|"]
    for kind in kinds:
        at = [r for r in rows if r["noise"] == kind]
        cells = [er15([r for r in at if r["masks"] == "oracle"], "whitened_error_deg"),
                 er15([r for r in at if r["masks"] == "dnn"], "whitened_error_deg"),
                 er15([r for r in at if r["masks"] == "oracle"], "plain_error_deg"),
                 er15([r for r in at if r["masks"] == "oracle"], "pra_error_deg")]
        lines.append(f"| {kind} | " + " | ".join(_ci(c) for c in cells) + " |")
    return "\n".join(lines)


def _by_snr(rows, masks: str, column: str = "whitened_error_deg") -> list[tuple]:
    snrs = sorted({float(r["snr_db"]) for r in rows})
    return [er15([r for r in rows if float(r["snr_db"]) == s and r["masks"] == masks], column) for s in snrs]


def _versus(a: list[tuple], b: list[tuple]) -> str:
    """How often `a` is ahead of `b` over the SNRs, and at how many their intervals are apart."""
    ahead = sum(x[0] >= y[0] for x, y in zip(a, b))
    apart = sum(not overlap(x[:3], y[:3]) for x, y in zip(a, b))
    return f"ahead (or tied) at {ahead} of {len(a)} SNRs, intervals apart at {apart}"


def claims(rows, stale: str | None = None) -> list[str]:
    """The paper's SSL claims (its Sec. V-A), each checked on `rows` with the intervals; none when `stale`."""
    if stale:
        return [f"- not checked: results are stale ({stale})."]
    snrs = sorted({float(r["snr_db"]) for r in rows})
    oracle, dnn, plain = _by_snr(rows, "oracle"), _by_snr(rows, "dnn"), _by_snr(rows, "oracle", "plain_error_deg")
    rising = lambda c: sum(b[0] >= a[0] for a, b in zip(c, c[1:]))  # noqa: E731
    gaps = [o[0] - d[0] for o, d in zip(oracle, dnn)]
    out = [f"- \"The oracle mask outperforms the DNN-based mask\": oracle {_versus(oracle, dnn)}; the gap is "
           + ", ".join(f"{g:+.1f}" for g in gaps) + f" points at {'/'.join(f'{s:g}' for s in snrs)} dB (the paper's "
           + ", ".join(f"{PAPER['oracle'][s] - PAPER['dnn'][s]:+.1f}" for s in snrs if s in PAPER["oracle"]) + ")."]
    out.append(f"- \"As the SNR increases, the success rate improves\": it rises (or holds) at {rising(oracle)} of "
               f"{len(snrs) - 1} steps with oracle masks and {rising(dnn)} with DNN masks; lowest against highest SNR: "
               f"oracle {_ci(oracle[0])} vs {_ci(oracle[-1])}, DNN {_ci(dnn[0])} vs {_ci(dnn[-1])}.")
    out.append(f"- \"The DNN IRM progressively approaches the oracle IRM\": the gap shrinks at "
               f"{sum(b <= a for a, b in zip(gaps, gaps[1:]))} of {len(snrs) - 1} steps, {gaps[0]:+.1f} to "
               f"{gaps[-1]:+.1f} points from the lowest to the highest SNR.")
    inside = {m: [s for s, c in zip(snrs, cells) if s in PAPER[m] and c[1] <= PAPER[m][s] <= c[2]]
              for m, cells in (("oracle", oracle), ("dnn", dnn))}
    out.append("- The paper's figures inside our intervals: oracle at " + (", ".join(f"{s:g}" for s in inside["oracle"])
               or "no") + " dB, DNN at " + (", ".join(f"{s:g}" for s in inside["dnn"]) or "no") + " dB of "
               f"{len(snrs)} SNRs.")
    out.append(f"- The whitening (the paper's SRP-PHAT on noise-whitened SCMs) against plain SRP-PHAT, oracle masks: "
               f"{_versus(oracle, plain)}.")
    return out


def _localiser(path) -> str:
    from armear_jax.localisation import LOCALISER_TITLES
    from studies.folders import methods_of

    name = methods_of(Path(path).parent, {"localiser": "whitened-srp-phat"})["localiser"]
    return LOCALISER_TITLES[name] + (" (the paper's)" if name == "whitened-srp-phat" else
                                     " (in the tables' \"ours\" and \"whitened\" columns)")


def summarise(path, out: Path, allow_stale: bool = False) -> str:
    """Write ``summary.md`` and the plot into `out`; return the Markdown (`provenance.summary_target`: stale
    results get the stale header and no claim checks, unless `allow_stale`)."""
    rows = load(path)
    out, reason = provenance.summary_target(path, out, "ssl")
    stale = provenance.stale_header(reason)
    head = stale + "\n\n" if stale else ""
    text = f"""{head}## Localised within ±15° (the paper's ER₁₅), arm in Stat. 1, sub-arrays A+B

Masked localiser: {_localiser(path)}.

Each cell: ours [95 % Wilson interval over the cell's mixtures]; the paper's beside.

{table(rows)}

## By noise type (all SNRs and directions)

{by_noise(rows)}

## By speech direction (all SNRs and noises)

{by_direction(rows)}

Claim checks:
{chr(10).join(claims(rows, None if allow_stale else reason))}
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
        cells = np.array([er15([r for r in rows if float(r["snr_db"]) == s and r["masks"] == masks], column)[:3]
                          for s in snrs])  # [SNR, (rate, low, high)]
        ax.errorbar(snrs, cells[:, 0], yerr=[cells[:, 0] - cells[:, 1], cells[:, 2] - cells[:, 0]], fmt=style,
                    capsize=3, label=label)
    for masks, style in (("oracle", "k:"), ("dnn", "k-.")):
        ax.plot(snrs, [PAPER[masks].get(s, np.nan) for s in snrs], style, lw=1, label=f"paper, {masks}")
    ax.set(xlabel="SNR on sub-array A (dB)", ylabel="within ±15° (%)", ylim=(0, 101),
           title="SSL, arm in Stat. 1 (bars: 95 % Wilson intervals)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "ssl_vs_snr.png", dpi=110)
    plt.close(fig)
