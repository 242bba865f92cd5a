"""python -m studies.reference_selection [--out DIR] [--limit N]

Runs (or resumes) the reference-mic comparison on the pose study's wide-grid poses, then writes summary.md and
si_sdr_vs_snr.png."""

import argparse
import os
from pathlib import Path

from studies.reference_selection.run import run
from studies.reference_selection.summary import summarise


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(prog="python -m studies.reference_selection", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    parser.add_argument("--limit", type=int, default=None, help="only the first N geometries")
    args = parser.parse_args()
    print(summarise(run(args.out, limit=args.limit), args.out))


if __name__ == "__main__":
    main()
