"""python -m studies.enhancement --grid quick|paper [--realism lab|ideal|ideal+EFFECT] [--snrs -5,0] [--out DIR]
[--no-asr] [--batch 2] [--limit N] [--beamformer mvdr|gev|mwf]

Runs (or resumes) the enhancement experiment, then writes summary.md and its plots."""

import argparse
import os
from pathlib import Path

from armear_jax.beamforming import BEAMFORMERS
from studies import folders
from studies.enhancement.run import GRIDS, run
from studies.enhancement.summary import summarise


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(prog="python -m studies.enhancement", description=__doc__)
    parser.add_argument("--grid", choices=GRIDS, default="quick")
    folders.add_argument(parser)
    parser.add_argument("--out", type=Path, default=None,
                        help="default studies/enhancement/results/GRID (ideal) or GRID-lab")
    parser.add_argument("--no-asr", action="store_true", help="skip Whisper (no WER)")
    parser.add_argument("--batch", type=int, default=2,
                        help="mixtures per jitted call: each 25 s mixture holds about 1.4 GB (GPU, 80 GB: 32)")
    parser.add_argument("--limit", type=int, default=None, help="only the first N groups")
    parser.add_argument("--snrs", type=lambda t: tuple(float(v) for v in t.split(",")), default=None,
                        help="only these SNRs of the grid, e.g. -5,0 (default: all)")
    parser.add_argument("--beamformer", choices=tuple(BEAMFORMERS), default="mvdr",
                        help="the filter (default: the paper's MVDR); others get their own folder, GRID-lab-NAME")
    args = parser.parse_args()
    out = args.out or Path(str(folders.results_dir(Path(__file__).parent, args.grid, args.realism))
                           + folders.method_suffix(args.beamformer, "mvdr"))
    path = run(args.grid, out, asr=not args.no_asr, batch=args.batch, limit=args.limit, realism=args.realism,
               snrs=args.snrs, beamformer=args.beamformer)
    print(summarise(path, out))


if __name__ == "__main__":
    main()
