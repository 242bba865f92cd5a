"""The `--realism` switch every study shares: the preset, where its results go, and a marker that keeps one
results folder to one preset (a resumed run never mixes rows of `ideal` and `lab`)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from pathlib import Path

from armear_jax.room.realism import preset_names

PRESETS = ("lab", *(name for name in preset_names() if name != "lab"))
MARKER = "realism.json"


def _commit() -> str:
    """The checkout's commit (and "+dirty" with uncommitted changes), or "" outside a git checkout."""
    import subprocess

    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=10,
                              cwd=Path(__file__).parent).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, timeout=10, cwd=Path(__file__).parent).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""
    return head + ("+dirty" if head and dirty else "")


def add_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--realism", choices=PRESETS, default="lab",
                        help="simulated hardware: 'lab' (default: link scattering, mic mismatch, noise floors, "
                             "converter, loudspeakers; docs/realism.md), 'ideal' (free-field point mics) or "
                             "'ideal+EFFECT', one effect alone (a sensitivity study)")


def results_dir(study_dir: Path, grid: str, realism: str) -> Path:
    """``results/GRID`` under `ideal` (the folders the READMEs cite), ``results/GRID-lab`` under `lab`,
    ``results/GRID-ideal-plus-EFFECT`` for one effect alone."""
    return Path(study_dir) / "results" / (grid if realism == "ideal" else f"{grid}-{realism.replace('+', '-plus-')}")


METHODS = "methods.json"  # the algorithms a results folder ran with, where not the paper's


def method_suffix(name: str, default: str) -> str:
    """``""`` for the paper's method, else ``"-NAME"``: results of another beamformer or localiser get their own
    folder (``quick-lab-gev``)."""
    return "" if name == default else f"-{name}"


def claim_methods(out: Path, methods: dict, defaults: dict) -> None:
    """Check (or write, atomically) `out`/methods.json, e.g. ``{"beamformer": "gev"}``: a folder holding results
    of other methods raises ValueError instead of being resumed with a mix. A folder with results and no file
    holds the paper's methods, `defaults`."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    marker = out / METHODS
    fresh = not marker.exists() and not any(out.glob("*.csv"))
    found = methods_of(out, defaults)
    if not fresh and found != methods:
        raise ValueError(f"{out} holds results made with {found}; asked for {methods}. Use another --out.")
    if not marker.exists():
        tmp = marker.with_suffix(".tmp")
        tmp.write_text(json.dumps(methods, indent=2))
        os.replace(tmp, marker)


def methods_of(folder, defaults: dict) -> dict:
    """The methods recorded in `folder` (`claim_methods`), `defaults` for what it does not record."""
    marker = Path(folder) / METHODS
    return defaults | (json.loads(marker.read_text()) if marker.exists() else {})


def claim(out: Path, realism: str):
    """The `Realism` of preset `realism`, after checking (or writing, atomically) `out`/realism.json: a folder
    started under another preset or other parameters raises ValueError instead of being resumed."""
    from armear_jax.room.realism import realism_preset

    preset = realism_preset(realism)
    record = {"preset": realism, "parameters": dataclasses.asdict(preset)}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    marker = out / MARKER
    if not marker.exists() and realism != "ideal" and any(out.glob("*.csv")):
        raise ValueError(f"{out} holds results written before the realism switch existed (they are 'ideal'); "
                         f"use another --out for {realism!r}.")
    if marker.exists():
        found = json.loads(marker.read_text())
        if {key: found.get(key) for key in record} != record:
            raise ValueError(f"{out} holds results of realism {found.get('preset')!r} with other parameters than "
                             f"{realism!r} now has; use another --out or delete the folder to start again.")
    else:
        tmp = marker.with_suffix(".tmp")
        tmp.write_text(json.dumps(record | {"commit": _commit()}, indent=2))
        os.replace(tmp, marker)
    _write_provenance(out, realism)
    return preset


def _masker_digest() -> str:
    """The first 12 hex digits of the shipped masker weights' SHA-256 (what the DNN rows ran with)."""
    import hashlib
    from importlib import resources

    path = Path(str(resources.files("armear_jax") / "data" / "mask_net_small.msgpack"))
    return hashlib.sha256(path.read_bytes()).hexdigest()[:12] if path.is_file() else ""


def _write_provenance(out: Path, realism: str) -> None:
    """``provenance.json``: the commit, the command and the masker of the run that started `out` (kept on resume;
    a resume under another commit is added to ``resumed``)."""
    import sys

    path = Path(out) / "provenance.json"
    now = {"commit": _commit(), "argv": sys.argv, "realism": realism, "masker_sha256": _masker_digest()}
    if path.exists():
        record = json.loads(path.read_text())
        if record.get("commit") != now["commit"] or record.get("masker_sha256") != now["masker_sha256"]:
            record.setdefault("resumed", []).append(now)
    else:
        record = now
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, indent=2))
    os.replace(tmp, path)
