"""python -m studies.pose_optimisation --grid quick|wide|full [--realism lab|ideal] [--out DIR]
                                   [--no-asr | --transcribe] [--start K] [--limit N]

Runs (or resumes) the study, then writes summary.md, metrics_vs_snr.png and proxy_vs_rendered.png.
--transcribe adds Whisper WER to a run made with --no-asr, at the poses it recorded (transcripts.csv)."""

import argparse
import os
from pathlib import Path

from studies import folders
from studies.pose_optimisation.run import GRIDS, run, transcribe
from studies.pose_optimisation.summary import summarise


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(prog="python -m studies.pose_optimisation", description=__doc__)
    parser.add_argument("--grid", choices=sorted(GRIDS), default="quick")
    folders.add_argument(parser)
    parser.add_argument("--out", type=Path, default=None,
                        help="default studies/pose_optimisation/results/GRID (ideal) or GRID-lab")
    asr = parser.add_mutually_exclusive_group()
    asr.add_argument("--no-asr", action="store_true", help="skip Whisper (no WER)")
    asr.add_argument("--transcribe", action="store_true",
                     help="WER for an earlier --no-asr run: re-render at its recorded poses and transcribe")
    parser.add_argument("--limit", type=int, default=None, help="only the first N geometries")
    parser.add_argument("--start", type=int, default=0, help="skip the first K geometries (another machine's)")
    args = parser.parse_args()
    out = args.out or folders.results_dir(Path(__file__).parent, args.grid, args.realism)
    if args.transcribe:
        transcribe(args.grid, out, limit=args.limit, start=args.start, realism=args.realism)
        path = out / "results.csv"
    else:
        path = run(args.grid, out, asr=not args.no_asr, limit=args.limit, start=args.start, realism=args.realism)
    print(summarise(path, out))


if __name__ == "__main__":
    main()
