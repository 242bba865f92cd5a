"""Tables and a plot from ``results.csv``: SI-SDR of each reference strategy, its gap to the oracle best.

Every cell carries its 95 % interval: the SI-SDR a bootstrap of the duration-weighted mean over the cell's
mixtures (`studies.stats`), the gains the paired bootstrap of the pose study, the hit rates a Wilson interval."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from studies import provenance
from studies.stats import bootstrap_mean, format_interval, scale, wilson

STRATEGIES = (("fixed", "fixed mic 16 (the paper)"), ("pick_snr", "estimated output SNR (Erdogan)"),
              ("pick_sdr", "estimated SDR (ours)"), ("best", "oracle best of 16"))


def strategy_scores(rows: list[dict]) -> dict[str, np.ndarray]:
    """``{strategy: SI-SDR [M]}`` over the rows, and ``"seconds"`` ``[M]`` for the weights."""
    scores = np.array([[float(v) for v in r["si_sdr_by_reference_db"].split()] for r in rows])  # [M, 16]
    index = {"fixed": np.full(len(rows), scores.shape[1] - 1)}
    index.update({k: np.array([int(r[k]) - 1 for r in rows]) for k in ("pick_snr", "pick_sdr", "best")})
    out = {k: scores[np.arange(len(rows)), i] for k, i in index.items()}
    out["seconds"] = np.array([float(r["seconds"]) for r in rows])
    return out


def _share(hits: int, n: int) -> str:
    """"100 % [34, 100]": a share of `n` with its 95 % Wilson interval."""
    p, lo, hi = scale(wilson(hits, n), 100)
    return f"{p:.0f} % [{lo:.0f}, {hi:.0f}]"


def summarise(path: Path, out: Path, allow_stale: bool = False) -> str:
    """Write ``summary.md`` and the plot into `out`; return the Markdown. It starts with a "**Stale:**" line when
    the code the results depend on changed after the commit that made them (`studies.provenance`); this
    summary has no claim checks, so `allow_stale` changes nothing here."""
    from studies.pose_optimisation.summary import paired_gain

    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path} has no rows; run the study first.")
    snrs = sorted({float(r["snr_db"]) for r in rows})
    lines = ["| reference mic | " + " | ".join(f"{s:g} dB" for s in snrs) + " |", "|---|" + "---|" * len(snrs)]
    gains = ["| estimated SDR minus | " + " | ".join(f"{s:g} dB" for s in snrs) + " |", "|---|" + "---|" * len(snrs)]
    by_snr = {s: strategy_scores([r for r in rows if float(r["snr_db"]) == s]) for s in snrs}
    for key, label in STRATEGIES:
        cells = [bootstrap_mean(v[key], weights=v["seconds"]) for v in by_snr.values()]
        lines.append(f"| {label} | " + " | ".join(format_interval(*c, digits=2) for c in cells) + " |")
    for key, label in STRATEGIES[:2] + STRATEGIES[3:]:
        cells = []
        for v in by_snr.values():
            gain, low, high = paired_gain(v["pick_sdr"] - v[key], v["seconds"])
            cells.append(f"{gain:+.2f} [{low:+.2f}, {high:+.2f}]")
        gains.append(f"| {label} | " + " | ".join(cells) + " |")
    hits = {k: _share(sum(int(r[k]) == int(r["best"]) for r in rows), len(rows)) for k in ("pick_snr", "pick_sdr")}
    fixed_hits = _share(sum(int(r["best"]) == 16 for r in rows), len(rows))
    geometries = len({r["geometry"] for r in rows})
    stale = provenance.stale_header(provenance.staleness(Path(path).parent, "reference_selection"))
    head = stale + "\n\n" if stale else ""
    text = f"""{head}## SI-SDR (dB) of the DNN-mask MVDR on the SINR-gradient pose, by reference strategy

{chr(10).join(lines)}

(duration-weighted mean over {geometries} geometries, with its 95 % bootstrap interval over them; SI-SDR against the
chosen reference's speech image)

## Gain of the estimated-SDR pick, with 95 % bootstrap intervals over geometries

{chr(10).join(gains)}

The oracle best reference is mic 16 in {fixed_hits} of the {len(rows)} mixtures. The estimated-SNR pick is the
oracle best in {hits["pick_snr"]} of them, the estimated-SDR pick in {hits["pick_sdr"]} (95 % Wilson intervals).
"""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.md").write_text(text)
    _plot(by_snr, out)
    return text


def _plot(by_snr: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    snrs = list(by_snr)
    for key, label in STRATEGIES:
        ax.plot(snrs, [np.sum(v[key] * v["seconds"]) / np.sum(v["seconds"]) for v in by_snr.values()], "o-",
                label=label)
    ax.set(xlabel="input SNR on sub-array A (dB)", ylabel="SI-SDR (dB)", title="reference-mic strategies, DNN masks")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "si_sdr_vs_snr.png", dpi=110)
    plt.close(fig)
