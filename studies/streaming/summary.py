"""Tables and the plot of the streaming study (`studies.streaming.run`), paired against the offline results.

The SSL rows pair with the SSL study's quick grid under the same preset (its ``results.csv``: the same
mixtures); the enhancement rows carry their own offline figure, made on the same span.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from armear_jax._blocks import write_atomic
from studies import provenance
from studies.enhancement.summary import save_figure
from studies.stats import bootstrap_mean, format_interval, scale, wilson

TOLERANCE_DEG = 15.0
SSL_OFFLINE = Path(__file__).resolve().parent.parent / "ssl" / "results"
TARGETS = {"er15_points": 2.0, "si_sdr_db": 1.5}  # issue 27: streaming within these of offline


def _read(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _hit(error) -> float:
    return float(float(error) <= TOLERANCE_DEG) if error not in ("", None) else 0.0


def _er(values) -> str:
    p, lo, hi = scale(wilson(sum(values), len(values)), 100)
    return format_interval(p, lo, hi)


def ssl_table(rows: list[dict], offline: list[dict]) -> tuple[str, list[tuple]]:
    """Markdown: ER₁₅ per SNR and masks of the stream's tracker (end of the utterance), its active-frame median
    and the offline whitened SRP-PHAT (the SSL study's rows: the shipped `small` BLSTM for "dnn"), with the paired
    difference tracker − offline, and for "dnn" the offline SSL with the stream's causal masks; and the cells'
    ``(masks, snr, tracker − offline with the same masks)``."""
    key = lambda r: (r["speech_doa"], r["noise_doa"], r["noise"], r["snr_db"], r["masks"])
    offline = {key(r): r for r in offline}
    lines = ["| SNR | masks | mixtures | stream: tracker | stream: median of active frames | offline (whitened "
             "SRP-PHAT) | tracker − offline | offline with the causal masks | tracker − that |",
             "|---|---|---|---|---|---|---|---|---|"]
    cells = []
    for masks in ("oracle", "dnn"):
        for snr in sorted({float(r["snr_db"]) for r in rows}):
            cell = [r for r in rows if r["masks"] == masks and float(r["snr_db"]) == snr and key(r) in offline]
            if not cell:
                continue
            tracked = np.array([_hit(r["tracked_error_deg"]) for r in cell])
            median = np.array([_hit(r["median_error_deg"]) for r in cell])
            base = np.array([_hit(offline[key(r)]["whitened_error_deg"]) for r in cell])
            difference = scale(bootstrap_mean(tracked - base), 100)
            twin, versus, streaming_cost = "–", "–", difference
            if masks == "dnn" and all(r.get("offline_causal_error_deg", "") != "" for r in cell):
                same = np.array([_hit(r["offline_causal_error_deg"]) for r in cell])
                streaming_cost = scale(bootstrap_mean(tracked - same), 100)
                twin, versus = f"{_er(same)} %", f"{format_interval(*streaming_cost, signed=True)} points"
            cells.append((masks, snr, streaming_cost))  # what streaming costs: against offline with the same masks
            lines.append(f"| {snr:+g} dB | {masks} | {len(cell)} | {_er(tracked)} % | {_er(median)} % | {_er(base)} % "
                         f"| {format_interval(*difference, signed=True)} points | {twin} | {versus} |")
    return "\n".join(lines), cells


def enhancement_table(rows: list[dict]) -> tuple[str, list[tuple]]:
    """Markdown: SI-SDR after the first second per SNR, device and masks (stream, offline, paired difference)."""
    lines = ["| SNR | device | masks | mixtures | unprocessed mic 16 | offline MVDR | stream | stream − offline |",
             "|---|---|---|---|---|---|---|---|"]
    cells = []
    for masks in ("oracle", "dnn"):
        for device in ("optim", "stat_1"):
            for snr in sorted({float(r["snr_db"]) for r in rows}):
                cell = [r for r in rows if r["masks"] == masks and r["device"] == device and float(r["snr_db"]) == snr]
                if not cell:
                    continue
                column = lambda name: np.array([float(r[name]) for r in cell])
                stream, offline = column("stream_si_sdr_db"), column("offline_si_sdr_db")
                difference = bootstrap_mean(stream - offline)
                cells.append((masks, device, snr, difference))
                lines.append(f"| {snr:+g} dB | {device} | {masks} | {len(cell)} | {np.mean(column('input_si_sdr_db')):.1f} "
                             f"| {format_interval(*bootstrap_mean(offline))} | {format_interval(*bootstrap_mean(stream))} "
                             f"| {format_interval(*difference, signed=True)} dB |")
    return "\n".join(lines), cells


def moving_table(rows: list[dict]) -> str:
    lines = ["| masks | geometry | scenes | mean error while moving | mean error after the move | final error | "
             "final within 15° |", "|---|---|---|---|---|---|---|"]
    for masks in ("oracle", "dnn"):
        for geometry, title in (("fk", "FK per hop"), ("static", "Stat. 1 throughout")):
            cell = [r for r in rows if r["masks"] == masks and r["geometry"] == geometry]
            if not cell:
                continue
            column = lambda name: np.array([float(r[name]) if r[name] != "" else np.nan for r in cell])
            final = column("tracked_error_deg")
            lines.append(f"| {masks} | {title} | {len(cell)} | {np.nanmean(column('moving_mean_error_deg')):.1f}° | "
                         f"{np.nanmean(column('after_mean_error_deg')):.1f}° | {np.mean(final):.1f}° | "
                         f"{int(np.sum(final <= TOLERANCE_DEG))}/{len(cell)} |")
    return "\n".join(lines)


def moving_plot(out: Path, rows: list[dict]) -> Path | None:
    """Tracker azimuth error against time, FK-aware and static geometry, each scene a line; the move shaded."""
    path = out / "moving_frames.npz"
    if not path.exists() or not rows:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from armear_jax.grids import azimuth_error_deg

    frames = np.load(path)
    kinds = [m for m in ("oracle", "dnn") if any(r["masks"] == m for r in rows)]
    fig, axes = plt.subplots(1, len(kinds), figsize=(5.5 * len(kinds), 3.6), squeeze=False)
    hops = frames["hop_seconds"]
    for ax, masks in zip(axes[0], kinds):
        for r in (r for r in rows if r["masks"] == masks and r["geometry"] == "fk"):
            doa = float(r["speech_doa"])
            for geometry, style in (("fk", "-"), ("static", "--")):
                error = np.asarray(azimuth_error_deg(frames[f"{doa:g}_{masks}_{geometry}_tracked"], doa))
                ax.plot(hops, error, style, lw=1.2, label=f"{doa:g}° {'FK' if geometry == 'fk' else 'static'}")
            ax.axvspan(float(r["move_start_s"]), float(r["move_end_s"]), color="0.9", zorder=0)
        ax.axhline(TOLERANCE_DEG, color="k", lw=0.6, ls=":")
        ax.set(xlabel="time (s)", ylabel="tracker azimuth error (deg)", title=f"{masks} masks (grey: arm moving)",
               ylim=(0, 180))
        ax.legend(fontsize=7, ncol=2)
    return save_figure(fig, out / "moving_tracker_error.png")


def _offline_ssl(out: Path) -> Path:
    """The SSL study's quick-grid folder of the same realism preset as `out` (its ``realism.json``)."""
    import json

    from studies.folders import results_dir

    marker = out / "realism.json"
    preset = json.loads(marker.read_text())["preset"] if marker.exists() else "lab"
    return results_dir(SSL_OFFLINE.parent, "quick", preset)


def summarise(out, allow_stale: bool = False) -> str:
    """Write ``summary.md`` (and the plot) into `out`; return the Markdown. Stale results get the stale header
    and no target checks, unless `allow_stale`."""
    out = Path(out)
    reason = provenance.staleness(out, "streaming")
    parts = [provenance.stale_header(reason), "# Streaming against offline, and the moving array"]
    ssl, enhancement, moving = (_read(out / f"{name}.csv") for name in ("ssl", "enhancement", "moving"))
    offline_folder = _offline_ssl(out)
    if ssl:
        table, cells = ssl_table(ssl, _read(offline_folder / "results.csv"))
        parts += [f"## SSL quick grid ({len(ssl)} streams; offline: `studies/ssl/results/{offline_folder.name}`)",
                  "ER₁₅ with Wilson intervals; the difference is paired by mixture (bootstrap).", table]
        if cells and (reason is None or allow_stale):
            met = [c for c in cells if c[2][0] >= -TARGETS["er15_points"]]
            parts.append(f"Target (tracker ER₁₅ no more than {TARGETS['er15_points']:g} points below offline with "
                         f"the same masks: the oracle's, or the causal masker's; the paired estimate, its interval beside it): met "
                         f"in {len(met)} of {len(cells)} cells ("
                         + ", ".join(f"{m} {snr:+g} dB {format_interval(*d, signed=True)}" for m, snr, d in cells) + ").")
    if enhancement:
        table, cells = enhancement_table(enhancement)
        parts += [f"## Enhancement quick grid ({len(enhancement)} streams), SI-SDR after the first second", table]
        if cells and (reason is None or allow_stale):
            met = [c for c in cells if c[3][0] >= -TARGETS["si_sdr_db"]]
            parts.append(f"Target (stream no more than {TARGETS['si_sdr_db']:g} dB below offline, the paired mean): met "
                         f"in {len(met)} of {len(cells)} cells.")
    if moving:
        plot = moving_plot(out, moving)
        parts += ["## The arm turning towards the talker", moving_table(moving)]
        if plot is not None:
            parts.append(f"![tracker error]({plot.name})")
    text = "\n\n".join(p for p in parts if p) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "summary.md", text)
    return text
