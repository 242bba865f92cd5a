"""Which commit made a results folder, and whether the code a study depends on changed since (stale numbers).

A results folder records the commit that started it: ``provenance.json`` (a ``"commit"`` key; preferred) or
the ``realism.json`` marker `studies.folders` writes. `staleness` asks git whether any commit after that one
changed the code the study runs (`study_files`: its entry module and what it imports, followed through the
repository, plus the package data); the summaries print the reason at the top and leave the claim checks
unchecked while it holds. A folder whose first rows `studies.reproduce` re-ran exactly at a later commit
(``reproduced.json``) counts from that commit instead.
"""

from __future__ import annotations

import ast
import json
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent  # this checkout
MARKERS = ("provenance.json", "realism.json")  # the first with a commit wins
PACKAGES = ("armear_jax", "studies", "training")  # where an import can reach this repository's code
DATA = "armear_jax/"  # package data (weights, layouts, speech): no import names it, the code names it (`_named_data`)

# Each study's entry module; what it depends on is what that module imports, followed through this repository.
STUDY_RUNS: dict[str, str] = {
    "ssl": "studies/ssl/run.py",
    "enhancement": "studies/enhancement/run.py",
    "min_wer": "studies/min_wer/run.py",
    "overall": "studies/overall/run.py",
    "pose_optimisation": "studies/pose_optimisation/run.py",
    "pose_heldout": "studies/pose_optimisation/heldout.py",
    "pose_selected": "studies/pose_optimisation/selected.py",
    "reference_selection": "studies/reference_selection/run.py",
    "streaming": "studies/streaming/run.py",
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


def _paths(paths, shown: int = 3) -> str:
    if len(paths) > shown:
        return ", ".join(paths[:shown]) + f" and {len(paths) - shown} more"
    return paths[0] if len(paths) == 1 else ", ".join(paths[:-1]) + " and " + paths[-1]


def _where(folder, root: Path) -> str:
    try:
        return str(Path(folder).resolve().relative_to(root.resolve()))
    except (ValueError, OSError):
        return str(folder)


def staleness(folder, study: str, root=None) -> str | None:
    """None when the results in `folder` are current; else a one-line reason: the commit is unknown (no marker,
    or not in this repository), or a later commit changed the code of one of `study_files` (a change to
    docstrings or comments alone does not count, `changed_code`). "+dirty" counts as the commit it was made on.
    Without git (or outside a git repository at `root`, default this checkout) there is nothing to compare with
    and the answer is None."""
    root = Path(root) if root is not None else ROOT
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
        changed = changed_code(root, base, study_files(study, root))
        if not changed:
            return None
        found = _git(root, "log", "-1", "--format=%h%x09%cs", f"{base}..HEAD", "--", *changed)
    except (OSError, subprocess.SubprocessError):
        return None
    later, _, date = found.stdout.strip().partition("\t")
    again = f" (reproduced at {reproduced})" if reproduced else ""
    return f"made at {commit}{again}, before {later} ({date}) changed {_paths(changed)}"


def study_files(study: str, root=None, commit: str = "HEAD") -> list[str]:
    """The files at `commit` that `study`'s numbers depend on: its entry module (`STUDY_RUNS`), every module of
    this repository (`PACKAGES`) it imports, followed transitively (imports inside functions and the packages'
    ``__init__`` files included), and the package data under `DATA` that this code names (`_named_data`).
    Imports by a computed name (``importlib``) are not followed; a test keeps them out of the studies' code."""
    root = Path(root) if root is not None else ROOT
    if study not in STUDY_RUNS:
        raise ValueError(f"unknown study {study!r}: expected one of {sorted(STUDY_RUNS)}")
    listed = _git(root, "ls-tree", "-r", "--name-only", commit)
    files = set(listed.stdout.splitlines()) if listed.returncode == 0 else set()
    seen: set[str] = set()
    sources: list[str] = []
    todo = [STUDY_RUNS[study]]
    while todo:
        path = todo.pop()
        if path in seen or path not in files:
            continue
        seen.add(path)
        sources.append(_show(root, commit, path) or "")
        for name in imported_modules(sources[-1], path):
            parts = name.split(".")
            if parts[0] in PACKAGES:
                todo += [f for i in range(1, len(parts) + 1) if (f := _module_file(parts[:i], files))]
    return sorted(seen | _named_data(files, "\n".join(sources)))


def _named_data(files, source: str) -> set[str]:
    """The package data files (under `DATA`, neither code nor prose) that `source` can reach by name: a file
    ``.../data/NAME[/...]`` counts when NAME or its stem appears in the source (``"mask_net_small.msgpack"``
    brings in its ``.json`` too; ``"speech"`` the whole folder). A weight file the code never names, such as
    another configuration's, does not make a study's results stale."""
    out = set()
    for f in files:
        if not f.startswith(DATA) or f.endswith((".py", ".md")) or "/data/" not in f:
            continue
        name = f.split("/data/", 1)[1].split("/")[0]
        if name in source or name.split(".")[0] in source:
            out.add(f)
    return out


def imported_modules(source: str, path: str) -> set[str]:
    """Dotted names that the Python `source` of the file at `path` (relative to the repository root) imports,
    anywhere in it; ``from X import Y`` gives X and X.Y (Y may be a submodule). Relative imports are resolved
    against `path`'s package. A file that does not parse imports nothing."""
    try:
        tree = ast.parse(source, filename=path)
    except SyntaxError:
        return set()
    package = path.removesuffix(".py").split("/")
    package = package[:-1]  # the package of a module, and of a package's __init__ the package itself
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            parts = package[: len(package) - node.level + 1] if node.level else []
            base = ".".join(parts + ([node.module] if node.module else []))
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names if alias.name != "*")
    return {name for name in names if name}


def changed_code(root, base: str, paths) -> list[str]:
    """Those of `paths` whose content differs between `base` and HEAD: a Python file when its syntax tree
    without docstrings differs (comments and formatting never reach the tree), any other file on any change."""
    root = Path(root)
    if not paths:
        return []
    diff = _git(root, "diff", "--name-only", base, "HEAD", "--", *paths)
    if diff.returncode != 0:
        raise subprocess.SubprocessError(diff.stderr.strip())
    changed = []
    for path in diff.stdout.splitlines():
        if path.endswith(".py"):
            before, after = _code(_show(root, base, path)), _code(_show(root, "HEAD", path))
            if before is not None and before == after:
                continue
        changed.append(path)
    return changed


def _code(source: str | None) -> str | None:
    """`source`'s syntax tree without docstrings, as text; None when it is missing or does not parse."""
    if source is None:
        return None
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return None
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(
                    first.value.value, str):
                node.body = node.body[1:] or [ast.Pass()]
    return ast.dump(tree)


def _module_file(parts: list[str], files: set[str]) -> str | None:
    stem = "/".join(parts)
    return next((f for f in (f"{stem}.py", f"{stem}/__init__.py") if f in files), None)


def _show(root: Path, commit: str, path: str) -> str | None:
    shown = _git(root, "show", f"{commit}:{path}")
    return shown.stdout if shown.returncode == 0 else None


def _reproduced_commit(folder, base: str, root: Path) -> str | None:
    """The commit in `folder`/reproduced.json (`studies.reproduce`) when it is in this repository, descends
    from `base` (the commit that made the results) and is an ancestor of HEAD; else None."""
    try:
        commit = str(json.loads((Path(folder) / "reproduced.json").read_text()).get("commit", "")).strip()
    except (OSError, ValueError, AttributeError):
        return None
    if not re.fullmatch(r"[0-9a-fA-F]{4,40}", commit):
        return None
    if _git(root, "merge-base", "--is-ancestor", base, commit).returncode != 0:
        return None
    if _git(root, "merge-base", "--is-ancestor", commit, "HEAD").returncode != 0:
        return None  # made after this checkout's HEAD (an older checkout): it vouches for code not here
    return commit


def summary_target(results, out, study: str) -> tuple[Path, str | None]:
    """``(out, reason)`` for a summary of the `results` file: the output folder (made) and the results'
    `staleness` (None when current); a summary of stale results starts with `stale_header` and makes no claim
    checks unless asked to."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return out, staleness(Path(results).parent, study)


def stale_header(reason: str | None) -> str:
    """The line a summary starts with when its results are stale ("" when current)."""
    return f"**Stale:** {reason}" if reason else ""


def not_checked(reason: str) -> str:
    """What a claim-check list says instead of its verdicts when the results are stale."""
    return f"- not checked: results are stale ({reason})"
