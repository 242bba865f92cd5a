"""python -m studies.overall --grid quick|paper [--out DIR] [--limit N]

Runs (or resumes) the whole pipeline over the paper's six configurations, then writes summary.md and plots."""

import argparse
import os
from pathlib import Path

from studies.overall.run import GRIDS, run
from studies.overall.summary import summarise


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("GLOG_minloglevel", "2")
    parser = argparse.ArgumentParser(prog="python -m studies.overall", description=__doc__)
    parser.add_argument("--grid", choices=GRIDS, default="quick")
    parser.add_argument("--out", type=Path, default=None, help="default studies/overall/results/GRID")
    parser.add_argument("--limit", type=int, default=None, help="only the first N runs")
    args = parser.parse_args()
    out = args.out or Path(__file__).parent / "results" / args.grid
    print(summarise(run(args.grid, out, args.limit), out))


if __name__ == "__main__":
    main()
