"""python -m studies.overall --grid quick|paper [--realism lab|ideal] [--out DIR] [--limit N]

Runs (or resumes) the whole pipeline over the paper's six configurations, then writes summary.md and plots."""

import argparse
import os
from pathlib import Path

from studies import folders
from studies.overall.run import GRIDS, run
from studies.overall.summary import summarise


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("GLOG_minloglevel", "2")
    parser = argparse.ArgumentParser(prog="python -m studies.overall", description=__doc__)
    parser.add_argument("--grid", choices=GRIDS, default="quick")
    folders.add_argument(parser)
    parser.add_argument("--out", type=Path, default=None,
                        help="default studies/overall/results/GRID (ideal) or GRID-lab")
    parser.add_argument("--limit", type=int, default=None, help="only the first N runs")
    args = parser.parse_args()
    out = args.out or folders.results_dir(Path(__file__).parent, args.grid, args.realism)
    print(summarise(run(args.grid, out, args.limit, realism=args.realism), out))


if __name__ == "__main__":
    main()
