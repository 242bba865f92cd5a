"""python -m studies.ssl --grid quick|paper [--realism lab|ideal|ideal+EFFECT] [--snrs -5,0] [--out DIR] [--batch 16]

Runs (or resumes) the SSL experiment, then writes summary.md and ssl_vs_snr.png."""

import argparse
import os
from pathlib import Path

from studies import folders
from armear_jax.localisation import LOCALISERS
from studies.ssl.run import GRIDS, run
from studies.ssl.summary import summarise


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(prog="python -m studies.ssl", description=__doc__)
    parser.add_argument("--grid", choices=sorted(GRIDS), default="quick")
    folders.add_argument(parser)
    parser.add_argument("--out", type=Path, default=None,
                        help="default studies/ssl/results/GRID (ideal) or GRID-lab")
    parser.add_argument("--batch", type=int, default=16, help="mixtures per jitted call (GPU: 64-256)")
    parser.add_argument("--snrs", type=lambda t: tuple(float(v) for v in t.split(",")), default=None,
                        help="only these SNRs of the grid, e.g. -5,0 (default: all)")
    parser.add_argument("--localiser", choices=tuple(LOCALISERS), default="whitened-srp-phat",
                        help="the masked localiser (default: the paper's whitened SRP-PHAT); others get their own "
                             "folder, GRID-lab-NAME")
    args = parser.parse_args()
    out = args.out or Path(str(folders.results_dir(Path(__file__).parent, args.grid, args.realism))
                           + folders.method_suffix(args.localiser, "whitened-srp-phat"))
    print(summarise(run(args.grid, out, args.batch, realism=args.realism, snrs=args.snrs, localiser=args.localiser),
                    out))


if __name__ == "__main__":
    main()
