"""python -m studies.reproduce FOLDER [--limit 1]

Does a results folder still stand for the code at HEAD? This re-runs the folder's first `--limit` groups (the
enhancement and min-WER studies), runs (overall), mixtures (SSL) or scenes (the held-out pose study, both of its
CSVs) at this checkout into a scratch folder, with
the folder's grid, realism and methods, and compares every field of those rows with the folder's own, the
wall-clock field ``seconds_run`` aside. When every field is equal it records the commit in
``FOLDER/reproduced.json``; `studies.provenance.staleness` then counts later changes from that commit, so a
refactor that leaves the numbers alone does not turn a finished grid stale. When a field differs it prints the
first differences and records nothing: the folder stays stale until it is re-run. The study code must be
committed (a reproduction at uncommitted code would certify nothing).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import tempfile
from pathlib import Path

from studies import provenance

REPRODUCED = "reproduced.json"
WALL_CLOCK = {"seconds_run", "expected_ms"}  # measured time, not a result
KEYS = {"enhancement": 7, "min_wer": 8, "overall": 6, "ssl": 5, "pose_heldout": 2}
TABLES = {"pose_heldout": {"agreement.csv": 2, "gains.csv": 4}}  # a study with several CSVs: file -> key size
NAMED = {("pose_optimisation", "heldout"): "pose_heldout"}  # (study folder, results-name prefix) -> study


def study_of(folder: Path) -> str:
    """``studies/<study>/results/<name>`` -> ``<study>`` (``pose_optimisation/results/heldout-*`` ->
    ``pose_heldout``); ValueError for a folder elsewhere."""
    parts = Path(folder).resolve().parts
    if len(parts) >= 3 and parts[-2] == "results":
        for (directory, prefix), study in NAMED.items():
            if parts[-3] == directory and parts[-1].startswith(prefix):
                return study
        if parts[-3] in KEYS:
            return parts[-3]
    raise ValueError(f"{folder} is not a results folder of a study ({', '.join(KEYS)}): expected "
                     "studies/<study>/results/<name>.")


# each study CLI's --batch default: a batch changes how XLA tiles the work, so the re-run uses the original's
BATCH_DEFAULTS = {"enhancement": 2, "min_wer": 1, "ssl": 16}


def _option(folder: Path, flag: str, default):
    """The value the folder's command line (``provenance.json`` argv) gave `flag`, else `default`."""
    argv = json.loads((folder / "provenance.json").read_text()).get("argv", [])
    for k, item in enumerate(argv):
        if item == flag and k + 1 < len(argv):
            return argv[k + 1]
        if item.startswith(flag + "="):
            return item.split("=", 1)[1]
    return default


def _grid(folder: Path) -> str:
    return _option(folder, "--grid", folder.name.split("-")[0])


def _rerun(study: str, folder: Path, scratch: Path, limit: int) -> Path:
    from studies.folders import methods_of

    realism = json.loads((folder / "realism.json").read_text())["preset"]
    grid = _grid(folder)
    batch = int(_option(folder, "--batch", BATCH_DEFAULTS.get(study, 1)))
    if study == "enhancement":
        from studies.enhancement.run import run

        beamformer = methods_of(folder, {"beamformer": "mvdr"})["beamformer"]
        return run(grid, scratch, limit=limit, realism=realism, beamformer=beamformer, batch=batch)
    if study == "ssl":
        from studies.ssl.run import run

        limit = whole_batches(limit, batch)
        localiser = methods_of(folder, {"localiser": "whitened-srp-phat"})["localiser"]
        return run(grid, scratch, batch=batch, realism=realism, localiser=localiser, limit=limit)
    if study == "min_wer":
        from studies.min_wer.run import run

        return run(grid, scratch, batch=batch, limit=limit, realism=realism)
    if study == "pose_heldout":
        from studies.pose_optimisation.heldout import run

        return run(scratch, _option(folder, "--split", "heldout"), count=limit, realism=realism)
    from studies.overall.run import run

    return run(grid, scratch, limit=limit, realism=realism)


def whole_batches(mixtures: int, batch: int, kinds: int = 2) -> int:
    """The SSL study runs (mixture, mask kind) items `batch` at a time through one jitted call, and XLA's float32
    rounding follows the call's shapes: the first `mixtures` are rounded up so the re-run's batches are the
    original's (``kinds`` mask kinds per mixture)."""
    per_batch = max(1, batch // kinds)
    return -(-mixtures // per_batch) * per_batch


def _rows(path: Path, key_size: int) -> dict[tuple, dict]:
    with open(path, newline="") as f:
        return {tuple(list(row.values())[:key_size]): row for row in csv.DictReader(f)}


def compare(original: Path, rerun: Path, key_size: int) -> tuple[int, list[str]]:
    """(rows compared, differences as text): every rerun row must be in `original` with equal fields."""
    ours, theirs = _rows(original, key_size), _rows(rerun, key_size)
    differences = []
    for key, row in theirs.items():
        if key not in ours:
            differences.append(f"{key}: not in the folder")
            continue
        for field, value in row.items():
            if field not in WALL_CLOCK and ours[key].get(field) != value:
                differences.append(f"{key} {field}: folder {ours[key].get(field)!r}, now {value!r}")
    return len(theirs), differences


def record(folder: Path, commit: str, rows: int) -> None:
    path = folder / REPRODUCED
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"commit": commit, "rows": rows, "identical": True}, indent=2))
    os.replace(tmp, path)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studies.reproduce", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folder", type=Path)
    parser.add_argument("--limit", type=int, default=1, help="groups, runs or mixtures to re-run (default 1)")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")  # the overall study renders the wrist camera, as its CLI sets
    folder = args.folder
    try:
        study = study_of(folder)
    except ValueError as error:
        print(f"studies.reproduce: {error}")
        return 2
    code = [*provenance.PACKAGES, ":(exclude,glob)studies/*/results/**"]  # the re-run imports from the working tree
    dirty = provenance._git(provenance.ROOT, "status", "--porcelain", "--", *code).stdout
    if dirty.strip():
        print(f"studies.reproduce: the {study} study's code has uncommitted changes; commit them first:\n{dirty}")
        return 2
    commit = provenance._git(provenance.ROOT, "rev-parse", "--short", "HEAD").stdout.strip()
    with tempfile.TemporaryDirectory() as scratch:
        rerun = _rerun(study, folder, Path(scratch), args.limit)
        rows, differences = 0, []
        tables = TABLES.get(study)  # the re-run's folder; else its results.csv
        for name, key_size in (tables or {"results.csv": KEYS[study]}).items():
            n, found = compare(folder / name, rerun / name if tables else rerun, key_size)
            rows, differences = rows + n, differences + found
    if differences or rows == 0:
        print(f"{folder}: NOT reproduced at {commit} ({len(differences)} differences in {rows} rows):")
        print("\n".join(differences[:20]))
        return 1
    record(folder, commit, rows)
    print(f"{folder}: {rows} rows reproduced exactly at {commit}; wrote {folder / REPRODUCED}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
