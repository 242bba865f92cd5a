"""What every benchmark's JSON holds: where it was measured, and one row per comparison.

    from benchmarks.record import provenance, row, write_results

A results file is ``{"benchmark": NAME, **provenance(), "rows": [row(...), ...], ...}``: the commit
(``git rev-parse HEAD``, "+dirty" when tracked files differ from it, and which), the device (CPU model, cores,
accelerator), the versions of Python, jax and numpy, the command, the date and the machine's load average
when the file was written (a shared CPU's other jobs slow every figure). Each row says what was measured
(``measured``: the work and its shapes), our time ``ours_s``, the peer's ``peer_s`` (named by ``peer``) and
``ratio = peer_s / ours_s`` (above 1: ours is faster). `benchmarks.tables` renders the README tables from these
files; the times there, never the stored ratio, make the ratio column.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
RATIO = "peer_s / ours_s (above 1: ours is faster)"


def git_commit() -> tuple[str, list[str]]:
    """(full commit of the checkout, with "+dirty" when tracked files differ; those files). Read-only git."""
    env = dict(os.environ, GIT_OPTIONAL_LOCKS="0")  # never take the index lock or rewrite the index
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=HERE, capture_output=True, text=True, check=True,
                                env=env).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=HERE,
                                capture_output=True, text=True, check=True, env=env).stdout
    except (OSError, subprocess.CalledProcessError):
        return "unknown", []
    dirty = sorted(line[3:] for line in status.splitlines() if line.strip())
    return commit + ("+dirty" if dirty else ""), dirty


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            return next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def provenance() -> dict:
    """Commit, device and versions of this process, for the top of a results file."""
    import jax
    import numpy as np

    commit, dirty = git_commit()
    backend = jax.default_backend()
    accelerator = None if backend == "cpu" else ", ".join(sorted({d.device_kind for d in jax.devices()}))
    return {
        "commit": commit, "dirty_files": dirty,
        "device": {"cpu": cpu_model(), "cores": os.cpu_count(), "backend": backend, "accelerator": accelerator},
        "versions": {"python": platform.python_version(), "jax": jax.__version__, "numpy": np.__version__},
        "command": "python -m " + _module() + "".join(f" {a}" for a in sys.argv[1:]),
        "date": datetime.date.today().isoformat(),
        "load_average": [round(x, 2) for x in os.getloadavg()],  # 1, 5, 15 min, when written: other jobs' load
        "ratio": RATIO,
    }


def _module() -> str:
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    return spec.name if spec is not None else os.path.basename(sys.argv[0])


def row(task: str, measured: str, ours_s: float | None, peer_s: float | None = None, peer: str | None = None,
        **extra) -> dict:
    """One comparison: `task` (the table's row label), `measured` (the work and shapes), the two times in seconds."""
    ratio = peer_s / ours_s if ours_s and peer_s is not None else None
    return {"task": task, "measured": measured, "ours_s": ours_s, "peer": peer, "peer_s": peer_s, "ratio": ratio,
            **extra}


def write_results(path: str, benchmark: str, rows: list[dict], **extra) -> dict:
    """The results file at `path`, atomically (a temporary file, then a rename); returns what it wrote."""
    results = {"benchmark": benchmark, **provenance(), **extra, "rows": rows}
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(results, f, indent=2)
        f.write("\n")
    os.replace(tmp, path)
    print(f"wrote {path}", flush=True)
    return results
