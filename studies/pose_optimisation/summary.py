"""Tables and plots from the study's ``results.csv`` (every number recomputed from the rows)."""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path

import numpy as np

ORDER = ("optim", "optim_sdr", "optim_rendered", "paper", "stat_1", "stat_2", "stat_3", "square", "shotgun",
         "input_mic16_stat_1")
LABEL = {"optim": "Optim. (SINR gradient)", "optim_sdr": "Optim. (SDR gradient)",
         "optim_rendered": "Optim. (rendered refinement)", "paper": "Optim. (paper's IK)",
         "stat_1": "Stat. 1", "stat_2": "Stat. 2", "stat_3": "Stat. 3", "square": "Stat. 4 (square)",
         "shotgun": "Shotgun", "input_mic16_stat_1": "mic 16, Stat. 1"}


TRANSCRIPTS = "transcripts.csv"  # written by `run.transcribe` beside results.csv
KEY = ("geometry", "snr_db", "device", "masks")


def _read(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def load(path) -> list[dict]:
    """The rows of `path`. Where a ``transcripts.csv`` lies beside it (`run.transcribe`), a row without a WER
    takes the WER and text of the transcribed row with its key, and ``si_sdr_reproduced_db``, the SI-SDR
    that row measured again at the recorded pose."""
    rows = _read(path)
    transcripts = Path(path).with_name(TRANSCRIPTS)
    if transcripts.exists():
        heard = {tuple(t[k] for k in KEY): t for t in _read(transcripts)}
        for r in rows:
            t = heard.get(tuple(r[k] for k in KEY))
            if t is not None and r["wer"] == "":
                r.update(wer=t["wer"], text=t["text"], si_sdr_reproduced_db=t["si_sdr_db"])
    return rows


def _reproduction(rows) -> str:
    """How closely the transcription pass reproduced the SI-SDR of the rows whose WER it supplied."""
    diffs = np.array([float(r["si_sdr_reproduced_db"]) - float(r["si_sdr_db"]) for r in rows
                      if r.get("si_sdr_reproduced_db", "") != ""])
    if not diffs.size:
        return ""
    return (f"\n\nThe WER of {diffs.size} rows comes from `{TRANSCRIPTS}` (`--transcribe`: rendered and beamformed "
            f"again at the poses the run recorded). Their SI-SDR was reproduced within {np.abs(diffs).max():.3f} dB "
            f"(mean |difference| {np.abs(diffs).mean():.4f} dB).")


def _mean(rows, value: str, weight: str) -> float:
    pairs = [(float(r[value]), float(r[weight])) for r in rows if r[value] != ""]
    if not pairs:
        return float("nan")
    v, w = np.array(pairs).T
    return float(np.sum(v * w) / np.sum(w))


def _table(rows, masks: str, value: str, weight: str, scale: float, unit: str) -> str:
    snrs = sorted({float(r["snr_db"]) for r in rows})
    picked = defaultdict(list)
    for r in rows:
        if r["masks"] == masks or (r["device"] == "input_mic16_stat_1") or (r["device"] == "shotgun" and masks == "dnn"
                                                                             and r["masks"] == "dnn"):
            picked[(r["device"], float(r["snr_db"]))].append(r)
    lines = ["| device | " + " | ".join(f"{s:g} dB" for s in snrs) + " |", "|---|" + "---|" * len(snrs)]
    for device in ORDER:
        cells = [_mean(picked[(device, s)], value, weight) for s in snrs]
        if all(np.isnan(cells)):
            continue
        lines.append(f"| {LABEL[device]} | " + " | ".join("—" if np.isnan(c) else f"{c * scale:.{1 if scale == 100 else 2}f}"
                                                          for c in cells) + " |")
    measured = {r["geometry"] for r in rows if r[value] != ""}
    return "\n".join(lines) + f"\n\n({unit}; {len(measured)} geometries per cell)"


def _references(rows) -> str:
    snrs = sorted({float(r["snr_db"]) for r in rows})
    lines = ["| reference mic | " + " | ".join(f"{s:g} dB: SI-SDR / WER" for s in snrs) + " |",
             "|---|" + "---|" * len(snrs)]
    for masks, label in (("dnn", "fixed mic 16 (the paper)"), ("dnn_ref_estimated", "estimated output SNR (ours)"),
                         ("dnn_ref_oracle", "oracle best of 16 by SI-SDR")):
        cells = []
        for s in snrs:
            group = [r for r in rows if r["device"] == "optim" and r["masks"] == masks and float(r["snr_db"]) == s]
            cells.append(f"{_mean(group, 'si_sdr_db', 'seconds'):.2f} dB / {_mean(group, 'wer', 'words') * 100:.1f} %")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def spearman(a, b) -> float:
    """Spearman rank correlation of two equally long sequences (no ties expected)."""
    return float(np.corrcoef(np.argsort(np.argsort(a)), np.argsort(np.argsort(b)))[0, 1])


SIXTEEN_MIC = ("optim", "optim_sdr", "optim_rendered", "paper", "stat_1", "stat_2", "stat_3", "square")
PROXIES = {"proxy_db": ("SINR proxy", "optim"), "proxy_sdr_db": ("distortion-aware SDR proxy", "optim_sdr")}


def _proxy_agreement(rows, column: str) -> tuple[str, list, list]:
    """Does the proxy in `column` rank the arm poses as the rendered (oracle-mask) SI-SDR does?"""
    name, optimised = PROXIES[column]
    arm = SIXTEEN_MIC
    by_case = defaultdict(dict)
    for r in rows:
        if r["masks"] == "oracle" and r["device"] in arm and r.get(column, "") != "":
            by_case[(r["geometry"], r["snr_db"])][r["device"]] = (float(r[column]), float(r["si_sdr_db"]))
    agree, rho, xs, ys = [], [], [], []
    for case in by_case.values():
        if optimised in case and "paper" in case:
            dp = case[optimised][0] - case["paper"][0]
            dr = case[optimised][1] - case["paper"][1]
            agree.append(np.sign(dp) == np.sign(dr))
            xs.append(dp)
            ys.append(dr)
        if len(case) >= 3:
            p, s = np.array(list(case.values())).T
            rho.append(spearman(p, s))
    if not agree:
        return f"{name}: no rows.", xs, ys
    rank_text = f"{np.nanmean(rho):.2f}" if rho else "— (fewer than three devices per mixture)"
    devices = len(next(iter(by_case.values())))
    text = (f"{name}: {LABEL[optimised]} vs the paper's pose: the proxy and the rendered oracle-mask SI-SDR agree on "
            f"which is better in {np.mean(agree) * 100:.0f} % of {len(agree)} mixtures; Spearman rank correlation of "
            f"proxy and rendered SI-SDR over the {devices} 16-mic devices, mean over mixtures: {rank_text}.")
    return text, xs, ys


def _by_distance(rows) -> str:
    """Duration-weighted SI-SDR per talker distance and mask kind for the optimised poses and the paper's."""
    snrs = sorted({float(r["snr_db"]) for r in rows})
    devices = [d for d in ORDER if d.startswith("optim") or d == "paper"]
    devices = [d for d in devices if any(r["device"] == d for r in rows)]
    lines = ["| talker distance, masks | " + " | ".join(LABEL[d] for d in devices) + " |",
             "|---|" + "---|" * len(devices)]
    for distance in sorted({float(r["distance"]) for r in rows}):
        for masks in ("oracle", "dnn"):
            cells = []
            for d in devices:
                values = [_mean([r for r in rows if r["device"] == d and r["masks"] == masks
                                 and float(r["distance"]) == distance and float(r["snr_db"]) == s], "si_sdr_db",
                                "seconds") for s in snrs]
                cells.append(" / ".join(f"{v:.2f}" for v in values))
            lines.append(f"| {distance:g} m, {masks} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n\n(" + " / ".join(f"{s:g}" for s in snrs) + " dB input SNR)"


def _wer_by(rows, field: str, unit: str) -> str:
    """Word-weighted WER (DNN masks, all SNRs pooled) per value of `field` for the optimised poses, the paper's
    and the shotgun; "—" where no row of that value was transcribed."""
    devices = [d for d in ORDER if (d.startswith("optim") or d in ("paper", "shotgun"))
               and any(r["device"] == d for r in rows)]
    lines = [f"| {field.replace('_', ' ')} | " + " | ".join(LABEL[d] for d in devices) + " | words |",
             "|---|" + "---|" * (len(devices) + 1)]
    for value in sorted({float(r[field]) for r in rows}):
        picked = {d: [r for r in rows if r["device"] == d and r["masks"] == "dnn" and float(r[field]) == value]
                  for d in devices}
        cells = [_mean(picked[d], "wer", "words") * 100 for d in devices]
        words = sum(float(r["words"]) for r in picked.get("paper", ()) if r["wer"] != "")
        lines.append(f"| {value:g} {unit} | " + " | ".join("—" if np.isnan(c) else f"{c:.1f}" for c in cells)
                     + f" | {words:.0f} |")
    return "\n".join(lines) + "\n\n(%, DNN masks, word-weighted over the four SNRs; words: the paper pose's per cell)"


def paired_gain(diffs, weights, resamples: int = 2000, seed: int = 0) -> tuple[float, float, float]:
    """Weighted mean of per-geometry differences ``[G]`` (weights ``[G]``) and its 95 % percentile bootstrap
    interval, resampling the geometries with replacement: ``(gain, low, high)``."""
    diffs, weights = np.asarray(diffs, float), np.asarray(weights, float)
    if diffs.shape != weights.shape or diffs.ndim != 1 or not diffs.size:
        raise ValueError(f"paired_gain: expected two equally long non-empty [G] arrays, got {diffs.shape} and "
                         f"{weights.shape}")
    picks = np.random.default_rng(seed).integers(0, diffs.size, (resamples, diffs.size))
    boot = np.sum(diffs[picks] * weights[picks], axis=1) / np.sum(weights[picks], axis=1)
    low, high = np.percentile(boot, [2.5, 97.5])
    return float(np.sum(diffs * weights) / np.sum(weights)), float(low), float(high)


def _signed(value: float, digits: int) -> str:
    """``value`` with its sign, and "+0.0" rather than "-0.0" where it rounds to zero."""
    return f"{value if round(value, digits) else 0.0:+.{digits}f}"


GAINS = (("oracle", "si_sdr_db", "seconds", 1.0, "SI-SDR, oracle masks (dB)"),
         ("dnn", "si_sdr_db", "seconds", 1.0, "SI-SDR, DNN masks (dB)"),
         ("dnn", "wer", "words", 100.0, "WER, DNN masks (points)"))


def _gains(rows) -> str:
    """Each optimised pose minus the paper's on the same geometries, per measure and SNR, with bootstrap
    intervals over geometries (the paper pose's row gives the weight: same speech, same duration and words)."""
    snrs = sorted({float(r["snr_db"]) for r in rows})
    value_of = {(r["geometry"], float(r["snr_db"]), r["device"], r["masks"]): r for r in rows}
    lines = ["| device | measure | " + " | ".join(f"{s:g} dB" for s in snrs) + " |",
             "|---|---|" + "---|" * len(snrs)]
    geometries = sorted({r["geometry"] for r in rows})
    for device in (d for d in ORDER if d.startswith("optim") and any(r["device"] == d for r in rows)):
        for masks, value, weight, scale, measure in GAINS:
            cells = []
            for s in snrs:
                pairs = [(value_of.get((g, s, device, masks)), value_of.get((g, s, "paper", masks)))
                         for g in geometries]
                pairs = [(a, b) for a, b in pairs if a and b and a[value] != "" and b[value] != ""]
                if not pairs:
                    cells.append("—")
                    continue
                gain, low, high = paired_gain([float(a[value]) - float(b[value]) for a, b in pairs],
                                              [float(b[weight]) for _, b in pairs])
                gain, low, high = (_signed(v * scale, 1 if scale == 100 else 2) for v in (gain, low, high))
                cells.append(f"{gain} [{low}, {high}]")
            lines.append(f"| {LABEL[device]} | {measure} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + ("\n\n(mean over the geometries where both were measured; for WER negative is better; "
                               "[2.5, 97.5] percentiles of 2,000 resamples of the geometries)")


TAILS = ("si_sdr_db", "si_sdr_tail_b_db", "si_sdr_tail_c_db")


def _realisations(rows) -> str:
    """Oracle-mask SI-SDR of the 16-mic devices under the study's and two more late-reverberation realisations:
    per-device means, the rank agreement between realisations (the ceiling for any predictor that cannot know the
    realisation) and each optimised pose against the paper's in every (geometry, realisation)."""
    snr = next((r["snr_db"] for r in rows if r.get("si_sdr_tail_b_db", "") != ""), None)
    if snr is None:
        return "No rows with further realisations."
    by_geometry = defaultdict(dict)
    for r in rows:
        if r["masks"] == "oracle" and r["device"] in SIXTEEN_MIC and r["snr_db"] == snr:
            by_geometry[r["geometry"]][r["device"]] = np.array([float(r[t]) for t in TAILS])
    devices = [d for d in SIXTEEN_MIC if all(d in g for g in by_geometry.values())]
    values = np.stack([np.stack([g[d] for d in devices]) for g in by_geometry.values()])  # [G, D, 3]
    lines = [f"Oracle masks, {float(snr):g} dB, {len(by_geometry)} geometries; realisation a is the study's render "
             "(the tables above), b and c are `rendered_si_sdr` with other tail seeds.", "",
             "| device | a | b | c | mean of a, b, c |", "|---|---|---|---|---|"]
    for k, d in enumerate(devices):
        lines.append(f"| {LABEL[d]} | " + " | ".join(f"{v:.2f}" for v in values[:, k].mean(axis=0))
                     + f" | {values[:, k].mean():.2f} |")
    pairs = ((0, 1), (0, 2), (1, 2))
    rho = [np.mean([spearman(g[:, i], g[:, j]) for g in values]) for i, j in pairs]
    lines += ["", f"- Rank agreement between realisations over the {len(devices)} 16-mic devices (Spearman, mean over "
              f"geometries): a-b {rho[0]:.2f}, a-c {rho[1]:.2f}, b-c {rho[2]:.2f}. No pose predictor that cannot "
              "know the realisation can be expected to rank better than this."]
    paper = devices.index("paper")
    for d in devices:
        if d.startswith("optim"):
            diff = values[:, devices.index(d)] - values[:, paper]  # [G, 3]
            lines.append(f"- {LABEL[d]} − paper's pose: {diff.mean():+.2f} dB on the mean of the three realisations; "
                         f"better in {np.mean(diff > 0) * 100:.0f} % of the {diff.size} (geometry, realisation) "
                         f"pairs; per realisation " + ", ".join(f"{v:+.2f}" for v in diff.mean(axis=0)) + " dB.")
    return "\n".join(lines)


def summarise(path, out: Path) -> str:
    rows = load(path)
    out.mkdir(parents=True, exist_ok=True)
    agreements = {column: _proxy_agreement(rows, column) for column in PROXIES}
    text = f"""## SI-SDR (dB), oracle masks (shotgun and mic 16: unprocessed)

{_table(rows, "oracle", "si_sdr_db", "seconds", 1.0, "duration-weighted mean, dB")}

## SI-SDR (dB), DNN masks

{_table(rows, "dnn", "si_sdr_db", "seconds", 1.0, "duration-weighted mean, dB")}

## WER (%), DNN masks, Whisper base

{_table(rows, "dnn", "wer", "words", 100.0, "word-weighted mean, %")}{_reproduction(rows)}

## Gain over the paper's pose, with 95 % bootstrap intervals

{_gains(rows)}

## Reference mic on the optimised pose (DNN masks)

{_references(rows)}

## SI-SDR (dB) by talker distance: the optimised poses and the paper's

{_by_distance(rows)}

## WER (%) by talker distance and by face height

{_wer_by(rows, "distance", "m")}

{_wer_by(rows, "face_height", "m")}

## Proxies against the rendered metric

{chr(10).join("- " + a[0] for a in agreements.values())}

## How much of a rank is one realisation of the late reverberation?

{_realisations(rows)}
"""
    (out / "summary.md").write_text(text)
    _plots(rows, out, agreements)
    return text


def _plots(rows, out: Path, agreements) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    snrs = sorted({float(r["snr_db"]) for r in rows})
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for ax, (masks, value, weight, scale, title) in zip(axes, [
            ("oracle", "si_sdr_db", "seconds", 1, "SI-SDR, oracle masks (dB)"),
            ("dnn", "si_sdr_db", "seconds", 1, "SI-SDR, DNN masks (dB)"),
            ("dnn", "wer", "words", 100, "WER, DNN masks (%)")]):
        for device in ORDER:
            group = [[r for r in rows if r["device"] == device and float(r["snr_db"]) == s
                      and (r["masks"] == masks or r["masks"] == "none")] for s in snrs]
            values = [_mean(g, value, weight) * scale for g in group]
            if not all(np.isnan(values)):
                ax.plot(snrs, values, "o-", label=LABEL[device], lw=2.2 if device.startswith("optim") else 1.2)
        ax.set(xlabel="input SNR on sub-array A (dB)", title=title)
        ax.grid(alpha=0.3)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "metrics_vs_snr.png", dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(1, len(agreements), figsize=(5 * len(agreements), 4.5))
    for ax, (column, (_, xs, ys)) in zip(np.atleast_1d(axes), agreements.items()):
        name, optimised = PROXIES[column]
        ax.scatter(xs, ys, s=14)
        ax.axhline(0, color="k", lw=0.8)
        ax.axvline(0, color="k", lw=0.8)
        ax.set(xlabel=f"{name}: {LABEL[optimised]} − paper pose (dB)",
               ylabel="rendered SI-SDR: optimised − paper pose (dB)", title="does the proxy's gain show up rendered?")
    fig.tight_layout()
    fig.savefig(out / "proxy_vs_rendered.png", dpi=110)
    plt.close(fig)
