"""The overall-system figures (SI-SDR improvement against input SI-SDR, WER improvement) and a table per SNR
and per configuration, from ``results.csv``.

Every cell carries its 95 % interval over the runs of its line (`studies.stats`): rates a Wilson interval,
SI-SDR a bootstrap of the duration-weighted mean (the gain paired per run), WER a cluster bootstrap over the
runs' segments, the face error a bootstrap of its mean."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from studies import provenance
from studies.enhancement.summary import load, save_figure
from studies.stats import bootstrap_mean, bootstrap_ratio, format_interval, scale, wilson

SNRS = (-5.0, 0.0, 5.0, 10.0)


def _f(rows, column) -> np.ndarray:
    return np.array([float(r[column]) if r[column] != "" else np.nan for r in rows])


def _rate(flags) -> str:
    flags = np.asarray(flags, bool)
    text = format_interval(*scale(wilson(int(flags.sum()), flags.size), 100), digits=0)
    return text if text == "–" else text + " %"


def _wer(wer, words) -> tuple[float, float, float]:
    return scale(bootstrap_ratio(wer * words, words), 100)


def _line(label: str, at: list[dict]) -> str:
    if not at:
        return f"| {label} | 0 |" + " – |" * 9
    ok = _rate([r["status"] == "ok" for r in at])
    within = _rate(_f(at, "doa_error_deg") <= 15.0)  # a run without a DoA counts as a miss
    face = format_interval(*scale(bootstrap_mean(_f(at, "face_error_m")), 100))
    seconds, words = _f(at, "seconds"), _f(at, "words")
    si_in, si_out = _f(at, "input_si_sdr_db"), _f(at, "output_si_sdr_db")
    cell = {"in": bootstrap_mean(si_in, weights=seconds), "out": bootstrap_mean(si_out, weights=seconds),
            "gain": bootstrap_mean(si_out - si_in, weights=seconds),
            "oracle": bootstrap_mean(_f(at, "oracle_output_si_sdr_db"), weights=seconds)}
    wer_in, wer_out = _f(at, "input_wer"), _f(at, "output_wer")
    both = np.isfinite(wer_in) & np.isfinite(wer_out)
    worse = _rate((wer_out > wer_in)[both])  # over the runs with both WERs
    return (f"| {label} | {len(at)} | {ok} | {within} | {face} cm | {format_interval(*cell['in'])} | "
            f"{format_interval(*cell['out'])} ({format_interval(*cell['gain'], signed=True)}) | "
            f"{format_interval(*cell['oracle'])} | {format_interval(*_wer(wer_in, words))} | "
            f"{format_interval(*_wer(wer_out, words))} | {worse} |")


def _key(row: dict, by: str):
    return float(row[by]) if by == "snr_db" else int(row[by])


def counts(rows, by: str) -> str:
    """Under a table: the output WER's words per line (min and max over its lines with a WER, "all" left out)
    and the runs skipped in the WER columns for want of a WER."""
    words = []
    for key in sorted({_key(r, by) for r in rows}):
        at = [r for r in rows if _key(r, by) == key and r["output_wer"] != ""]
        if at:
            words.append(sum(float(r["words"]) for r in at))
    counted = f"{min(words):.0f} to {max(words):.0f} words per line (min and max over the lines)" if words else \
        "no line has a WER"
    missing = sum(r["input_wer"] == "" or r["output_wer"] == "" for r in rows)
    return (f"WER intervals: cluster bootstrap over the runs' segments; {counted}; {missing} runs without a WER "
            f"skipped in the WER columns.")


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


def claims(rows, stale: str | None = None) -> list[str]:
    """The paper's overall-system claims (its Sec. V-C), each checked on `rows` with the intervals; none when
    `stale`."""
    if stale:
        return [f"- not checked: results are stale ({stale})."]
    out = []
    gains = []
    for snr in SNRS:
        at = [r for r in rows if float(r["snr_db"]) == snr]
        if not at:
            continue
        words = _f(at, "words")
        wer_in, wer_out = _wer(_f(at, "input_wer"), words), _wer(_f(at, "output_wer"), words)
        both = np.isfinite(_f(at, "input_wer")) & np.isfinite(_f(at, "output_wer"))
        paired = scale(bootstrap_ratio(((_f(at, "input_wer") - _f(at, "output_wer")) * words)[both], words[both]), 100)
        gains.append((snr, wer_in, wer_out, paired))
    out.append("- \"Speech enhancement has a substantial impact on the WER at low input SI-SDR\": WER improvement "
               "(input - output, points, paired per run) " + "; ".join(
                   f"{snr:g} dB: {format_interval(*paired, signed=True)} ({format_interval(*a)} -> {format_interval(*b)})"
                   for snr, a, b, paired in gains) + f"; the interval is above zero at "
               f"{sum(p[1] > 0 for *_, p in gains)} of {len(gains)} SNRs.")
    wer_in, wer_out = _f(rows, "input_wer"), _f(rows, "output_wer")
    both = np.isfinite(wer_in) & np.isfinite(wer_out)
    out.append(f"- \"In some cases, the MVDR processing negatively affects the transcription\": the output WER is "
               f"above the input's in {_rate((wer_out > wer_in)[both])} of {int(both.sum())} runs.")
    statuses = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    out.append(f"- \"Across all tested scenarios, the face detection and IK modules operate flawlessly\": "
               f"{_rate([r['status'] == 'ok' for r in rows])} of the {len(rows)} runs ended ok (statuses: "
               + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())) + "); runs whose DoA was within 15°: "
               f"{_rate([r['status'] == 'ok' for r in rows if r['doa_error_deg'] != '' and float(r['doa_error_deg']) <= 15.0])}"
               " ok.")
    si_in, si_out, seconds = _f(rows, "input_si_sdr_db"), _f(rows, "output_si_sdr_db"), _f(rows, "seconds")
    low = si_in < np.nanmedian(si_in)
    out.append("- The SI-SDR improvement (the paper's Fig. 8), below and above the median input SI-SDR "
               f"({np.nanmedian(si_in):.1f} dB): {format_interval(*bootstrap_mean((si_out - si_in)[low], weights=seconds[low]), signed=True)} "
               f"and {format_interval(*bootstrap_mean((si_out - si_in)[~low], weights=seconds[~low]), signed=True)} dB.")
    return out


def summarise(path, out: Path, allow_stale: bool = False) -> str:
    """Write ``summary.md`` and the plot into `out`; return the Markdown (`provenance.summary_target`: stale
    results get the stale header and no claim checks, unless `allow_stale`)."""
    rows = load(path)
    out, reason = provenance.summary_target(path, out, "overall")
    stale = provenance.stale_header(reason)
    text = "\n\n".join([part for part in [
        stale, f"# Overall system: {len(rows)} pipeline runs",
        "Each cell: ours [95 % interval over the line's runs]. By SNR:", table(rows, "snr_db"), counts(rows, "snr_db"),
        "By configuration:", table(rows, "case"), counts(rows, "case"),
        "Claim checks:\n" + "\n".join(claims(rows, None if allow_stale else reason)),
        f"![improvement]({plot(rows, out).name})"]
        if part])
    (out / "summary.md").write_text(text + "\n")
    return text
