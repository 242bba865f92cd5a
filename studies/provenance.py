"""Which commit made a results folder, and whether the code a study depends on changed since (stale numbers).

A results folder records the commit that started it: ``provenance.json`` (a ``"commit"`` key; preferred) or
the ``realism.json`` marker `studies._realism` writes. `staleness` asks git whether any commit after that one
touched the study's code (`STUDY_CODE`); the summaries print the reason at the top and leave the claim checks
unchecked while it holds. A folder whose first rows `studies.reproduce` re-ran exactly at a later commit
(``reproduced.json``) counts from that commit instead.
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent  # this checkout
MARKERS = ("provenance.json", "realism.json")  # the first with a commit wins
_LIBRARY = "armear_jax/"

# The paper's studies never call the pose optimiser (git pathspec magic leaves it out of their library).
_NO_POSES = ":(exclude)armear_jax/pose_optimisation.py"

STUDY_CODE: dict[str, tuple[str, ...]] = {
    "ssl": (_LIBRARY, _NO_POSES, "studies/ssl/run.py"),
    "enhancement": (_LIBRARY, _NO_POSES, "studies/enhancement/run.py"),
    "min_wer": (_LIBRARY, _NO_POSES, "studies/min_wer/run.py", "studies/enhancement/run.py"),
    "overall": (_LIBRARY, _NO_POSES, "studies/overall/run.py", "studies/enhancement/run.py"),
    "pose_optimisation": (_LIBRARY, "studies/pose_optimisation/run.py"),
    # renders the pose study's recorded poses through its `Study`
    "reference_selection": (_LIBRARY, "studies/reference_selection/run.py", "studies/pose_optimisation/run.py"),
}


def results_commit(folder) -> str | None:
    """The commit recorded in `folder` (``provenance.json``, else ``realism.json``), as written (it may end in
    "+dirty"); None when neither file has a non-empty one."""
    for name in MARKERS:
        path = Path(folder) / name
        try:
            commit = json.loads(path.read_text()).get("commit")
        except (OSError, ValueError, AttributeError):
            continue
        if commit:
            return str(commit).strip()
    return None


def _git(root: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=20)


def _paths(paths) -> str:
    paths = [p for p in paths if not p.startswith(":(exclude)")]  # what changed is named, not what is left out
    return paths[0] if len(paths) == 1 else ", ".join(paths[:-1]) + " or " + paths[-1]


def _where(folder, root: Path) -> str:
    try:
        return str(Path(folder).resolve().relative_to(root.resolve()))
    except (ValueError, OSError):
        return str(folder)


def staleness(folder, study: str, root=None) -> str | None:
    """None when the results in `folder` are current; else a one-line reason: the commit is unknown (no marker,
    or not in this repository), or a later commit changed one of ``STUDY_CODE[study]``. "+dirty" counts as the
    commit it was made on. Without git (or outside a git repository at `root`, default this checkout) there is
    nothing to compare with and the answer is None."""
    root = Path(root) if root is not None else ROOT
    paths = STUDY_CODE[study]
    try:
        if _git(root, "rev-parse", "--verify", "--quiet", "HEAD").returncode != 0:
            return None
        commit = results_commit(folder)
        if commit is None:
            return f"commit unknown: {_where(folder, root)} has no provenance.json or realism.json with a commit"
        base = commit.removesuffix("+dirty")
        if not re.fullmatch(r"[0-9a-fA-F]{4,40}", base):
            return f"commit unknown: {commit!r} is not a commit hash"
        if _git(root, "cat-file", "-e", f"{base}^{{commit}}").returncode != 0:
            return f"commit unknown: {commit} is not in this repository"
        reproduced = _reproduced_commit(folder, base, root)
        base = reproduced or base
        found = _git(root, "log", "-1", "--format=%h%x09%cs", f"{base}..HEAD", "--", *paths)
    except (OSError, subprocess.SubprocessError):
        return None
    if found.returncode != 0:
        return None
    line = found.stdout.strip()
    if not line:
        return None
    later, _, date = line.partition("\t")
    again = f" (reproduced at {reproduced})" if reproduced else ""
    return f"made at {commit}{again}, before {later} ({date}) changed {_paths(paths)}"


def _reproduced_commit(folder, base: str, root: Path) -> str | None:
    """The commit in `folder`/reproduced.json (`studies.reproduce`) when it is in this repository and descends
    from `base`, the commit that made the results; else None."""
    try:
        commit = str(json.loads((Path(folder) / "reproduced.json").read_text()).get("commit", "")).strip()
    except (OSError, ValueError, AttributeError):
        return None
    if not re.fullmatch(r"[0-9a-fA-F]{4,40}", commit):
        return None
    if _git(root, "merge-base", "--is-ancestor", base, commit).returncode != 0:
        return None
    return commit


def stale_header(reason: str | None) -> str:
    """The line a summary starts with when its results are stale ("" when current)."""
    return f"**Stale:** {reason}" if reason else ""


def not_checked(reason: str) -> str:
    """What a claim-check list says instead of its verdicts when the results are stale."""
    return f"- not checked: results are stale ({reason})"
