"""python -m studies.reference_selection [--realism lab|ideal] [--out DIR] [--limit N]

Runs (or resumes) the reference-mic comparison on the pose study's wide-grid poses, then writes summary.md and
si_sdr_vs_snr.png."""

import argparse
import os
from pathlib import Path

from studies import folders
from studies.reference_selection.run import results_dir, run
from studies.reference_selection.summary import summarise


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(prog="python -m studies.reference_selection", description=__doc__)
    folders.add_argument(parser)
    parser.add_argument("--out", type=Path, default=None,
                        help="default studies/reference_selection/results (ideal) or results-lab")
    parser.add_argument("--limit", type=int, default=None, help="only the first N geometries")
    args = parser.parse_args()
    out = args.out or results_dir(args.realism)
    print(summarise(run(out, limit=args.limit, realism=args.realism), out))


if __name__ == "__main__":
    main()
