"""The algorithms side by side: each registry entry's results folder on the same grid and mixtures.

`current_tables` writes these blocks (``<!-- methods:STUDY -->``) into the SSL and enhancement READMEs. A row
compares one method with the paper's on the mixtures both folders hold (paired by the grid's keys); every cell
carries its 95 % interval, and the difference is paired (a bootstrap over mixtures of the per-mixture
difference), so the two methods' shared scene-to-scene spread does not hide it. A folder that is stale
(`studies.provenance`) is marked so.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from studies.stats import bootstrap_mean, bootstrap_ratio, format_interval, scale, wilson

HERE = Path(__file__).resolve().parent

# study -> (registry, the paper's method, {method: its quick-grid folder under studies/<study>/})
METHODS = {
    "ssl": ("localiser", "whitened-srp-phat", {"whitened-srp-phat": "results/quick-lab",
                                               "gevd-music": "results/quick-lab-gevd-music"}),
    "enhancement": ("beamformer", "mvdr", {"mvdr": "results/quick-lab", "gev": "results/quick-lab-gev",
                                           "mwf": "results/quick-lab-mwf"}),
}
KEYS = {"ssl": ("speech_doa", "noise_doa", "noise", "snr_db", "masks"),
        "enhancement": ("speech_doa", "segment", "noise_doa", "noise", "snr_db", "device", "masks")}
ER_COLUMN = "whitened_error_deg"  # the SSL study writes the chosen localiser's error here
DEVICE = "optim"  # the enhancement comparison is made at the paper's listening pose


def _rows(study: str, folder: str) -> dict[tuple, dict]:
    import csv

    path = HERE / study / folder / "results.csv"
    if not path.is_file():
        return {}
    with open(path, newline="") as f:
        return {tuple(row[k] for k in KEYS[study]): row for row in csv.DictReader(f)}


def _er15(errors) -> tuple[float, float, float]:
    errors = np.asarray(errors, float)
    return scale(wilson(int(np.sum(errors <= 15.0)), errors.size), 100)


def _pct(interval, signed=False) -> str:
    text = format_interval(*interval, signed=signed)
    return text if text == "–" else text + (" points" if signed else " %")


def _ssl_lines(paper: dict, other: dict, name: str, paper_name: str) -> list[str]:
    lines = [f"| SNR (dB) | masks | {paper_name} ER₁₅ | {name} ER₁₅ | difference (paired) | mixtures |",
             "|---|---|---|---|---|---|"]
    shared = sorted(set(paper) & set(other), key=lambda k: (float(k[3]), k[4], k))
    for snr in sorted({float(k[3]) for k in shared}):
        for masks in ("oracle", "dnn"):
            keys = [k for k in shared if float(k[3]) == snr and k[4] == masks]
            if not keys:
                continue
            a = np.array([float(paper[k][ER_COLUMN]) for k in keys])
            b = np.array([float(other[k][ER_COLUMN]) for k in keys])
            diff = scale(bootstrap_mean((b <= 15.0).astype(float) - (a <= 15.0)), 100)
            lines.append(f"| {snr:g} | {masks} | {_pct(_er15(a))} | {_pct(_er15(b))} | {_pct(diff, True)} | "
                         f"{len(keys)} |")
    return lines


def _db(interval, signed=False) -> str:
    text = format_interval(*interval, signed=signed)
    return text if text == "–" else text + " dB"


def _enhancement_lines(paper: dict, other: dict, name: str, paper_name: str) -> list[str]:
    lines = [f"| SNR (dB) | masks | {paper_name} SI-SDR | {name} SI-SDR | difference (paired) | {paper_name} WER | "
             f"{name} WER | difference (paired) | mixtures |", "|---|---|---|---|---|---|---|---|---|"]
    shared = [k for k in set(paper) & set(other) if k[5] == DEVICE]
    for snr in sorted({float(k[4]) for k in shared}):
        for masks in ("oracle", "dnn"):
            keys = sorted(k for k in shared if float(k[4]) == snr and k[6] == masks)
            if not keys:
                continue
            seconds = [float(paper[k]["seconds"]) for k in keys]
            a = np.array([float(paper[k]["si_sdr_db"]) for k in keys])
            b = np.array([float(other[k]["si_sdr_db"]) for k in keys])
            cells = [_db(bootstrap_mean(a, weights=seconds)), _db(bootstrap_mean(b, weights=seconds)),
                     _db(bootstrap_mean(b - a, weights=seconds), True), *_wer_cells(paper, other, keys)]
            lines.append(f"| {snr:g} | {masks} | " + " | ".join(cells) + f" | {len(keys)} |")
    return lines


def _wer_cells(paper: dict, other: dict, keys) -> list[str]:
    """Word-weighted WER of each method and their paired difference (a cluster bootstrap over the mixtures of
    ``Σ (e_new - e_paper) / Σ words``); dashes when a row has no transcript."""
    if any(paper[k].get("wer", "") == "" or other[k].get("wer", "") == "" for k in keys):
        return ["–", "–", "–"]
    words = np.array([float(paper[k]["words"]) for k in keys])
    a = np.array([float(paper[k]["wer"]) for k in keys]) * words
    b = np.array([float(other[k]["wer"]) for k in keys]) * words
    return [_pct(scale(bootstrap_ratio(a, words), 100)), _pct(scale(bootstrap_ratio(b, words), 100)),
            _pct(scale(bootstrap_ratio(b - a, words), 100), True)]


def block(study: str) -> str | None:
    """The Markdown comparison of `study`'s methods, or None when no other method has results yet."""
    from studies.provenance import results_commit, staleness

    registry, default, folders = METHODS[study]
    paper = _rows(study, folders[default])
    parts = []
    for name, folder in folders.items():
        if name == default:
            continue
        other = _rows(study, folder)
        if not other or not paper:
            continue
        lines = _ssl_lines if study == "ssl" else _enhancement_lines
        notes = []
        for label, path in ((default, folders[default]), (name, folder)):
            stale = staleness(HERE / study / path, study)
            notes.append(f"`{path}` ({label}, commit {results_commit(HERE / study / path) or 'unknown'}"
                         + (f", **stale**: {stale})" if stale else ", current)"))
        where = "" if study == "ssl" else f" at the {DEVICE!r} device,"
        parts.append(f"**{name} against {default}** (`--{registry} {name}`),{where} on the mixtures both folders "
                     f"hold: " + "; ".join(notes) + ".\n\n" + "\n".join(lines(paper, other, name, default)))
    return "\n\n".join(parts) or None
