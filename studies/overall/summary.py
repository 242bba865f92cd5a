"""The overall-system figures (SI-SDR improvement against input SI-SDR, WER improvement) and a table per SNR
and per configuration, from ``results.csv``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armear_jax.metrics import weighted_mean
from studies.enhancement.summary import load, save_figure

SNRS = (-5.0, 0.0, 5.0, 10.0)


def _f(rows, column) -> np.ndarray:
    return np.array([float(r[column]) if r[column] != "" else np.nan for r in rows])


def _line(label: str, at: list[dict]) -> str:
    if not at:
        return f"| {label} | 0 |" + " – |" * 9
    ok = np.mean([r["status"] == "ok" for r in at]) * 100
    within = np.mean(_f(at, "doa_error_deg") <= 15.0) * 100
    face = np.nanmean(_f(at, "face_error_m")) * 100 if np.isfinite(_f(at, "face_error_m")).any() else np.nan
    seconds, words = _f(at, "seconds"), _f(at, "words")
    si_in, si_out = weighted_mean(_f(at, "input_si_sdr_db"), seconds), weighted_mean(_f(at, "output_si_sdr_db"), seconds)
    oracle = weighted_mean(_f(at, "oracle_output_si_sdr_db"), seconds)
    wer_in, wer_out = weighted_mean(_f(at, "input_wer"), words) * 100, weighted_mean(_f(at, "output_wer"), words) * 100
    worse = np.mean(_f(at, "output_wer") > _f(at, "input_wer")) * 100
    return (f"| {label} | {len(at)} | {ok:.0f} % | {within:.0f} % | {face:.1f} cm | {si_in:.1f} | {si_out:.1f} "
            f"({si_out - si_in:+.1f}) | {oracle:.1f} | {wer_in:.1f} | {wer_out:.1f} | {worse:.0f} % |")


def table(rows, by: str) -> str:
    head = ("| " + ("SNR (dB)" if by == "snr_db" else "case (speech/noise DoA)") + " | runs | pipeline ok | DoA within "
            "15° | face error | input SI-SDR (dB) | output SI-SDR (gain) | oracle-mask output | input WER (%) | "
            "output WER (%) | WER made worse |")
    lines = [head, "|---|---|---|---|---|---|---|---|---|---|---|"]
    keys = sorted({float(r[by]) if by == "snr_db" else int(r[by]) for r in rows})
    for key in keys:
        at = [r for r in rows if (float(r[by]) if by == "snr_db" else int(r[by])) == key]
        label = f"{key:g}" if by == "snr_db" else f"{key} ({float(at[0]['speech_doa']):g}°/{float(at[0]['noise_doa']):g}°)"
        lines.append(_line(label, at))
    lines.append(_line("all", rows))
    return "\n".join(lines)


def plot(rows, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    si_in, si_out = _f(rows, "input_si_sdr_db"), _f(rows, "output_si_sdr_db")
    wer_in, wer_out = _f(rows, "input_wer") * 100, _f(rows, "output_wer") * 100
    snr = _f(rows, "snr_db")
    for value in SNRS:
        at = snr == value
        axes[0].scatter(si_in[at], (si_out - si_in)[at], label=f"{value:g} dB", s=22)
        axes[1].scatter(si_in[at], (wer_in - wer_out)[at], label=f"{value:g} dB", s=22)
    axes[0].axhline(0, color="k", lw=0.8)
    axes[1].axhline(0, color="k", lw=0.8)
    axes[0].set(xlabel="input SI-SDR, mic 16 at the listening pose (dB)", ylabel="SI-SDR improvement (dB)",
                title="SI-SDR improvement against input SI-SDR")
    axes[1].set(xlabel="input SI-SDR, mic 16 at the listening pose (dB)", ylabel="WER improvement (points)",
                title="WER improvement over the unenhanced mic 16")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(title="SNR", fontsize=8)
    return save_figure(fig, out / "improvement.png")


def summarise(path, out: Path) -> str:
    """Write ``summary.md`` and the plot into `out`; return the Markdown."""
    rows = load(path)
    text = "\n\n".join([f"# Overall system: {len(rows)} pipeline runs", "By SNR:", table(rows, "snr_db"),
                        "By configuration:", table(rows, "case"), f"![improvement]({plot(rows, out).name})"])
    (out / "summary.md").write_text(text + "\n")
    return text
