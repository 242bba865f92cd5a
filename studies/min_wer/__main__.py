"""python -m studies.min_wer --grid quick|paper [--realism lab|ideal] [--out DIR] [--batch 1] [--limit N]

Runs (or resumes) the minimum-WER-over-references experiment, then writes summary.md and its plot."""

import argparse
import os
from pathlib import Path

from studies import folders
from studies.min_wer.run import GRIDS, run
from studies.min_wer.summary import summarise


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(prog="python -m studies.min_wer", description=__doc__)
    parser.add_argument("--grid", choices=sorted(GRIDS), default="quick")
    folders.add_argument(parser)
    parser.add_argument("--out", type=Path, default=None,
                        help="default studies/min_wer/results/GRID (ideal) or GRID-lab")
    parser.add_argument("--batch", type=int, default=1,
                        help="mixtures per jitted call (every reference of a 25 s mixture: several GB each)")
    parser.add_argument("--limit", type=int, default=None, help="only the first N groups")
    args = parser.parse_args()
    out = args.out or folders.results_dir(Path(__file__).parent, args.grid, args.realism)
    print(summarise(run(args.grid, out, batch=args.batch, limit=args.limit, realism=args.realism), out))


if __name__ == "__main__":
    main()
