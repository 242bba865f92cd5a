"""python -m studies.pose_optimisation.heldout_main [--split heldout|development] [--count N] [--realism lab]
                                                [--out DIR] [--no-asr] [--no-gains]

Runs (or resumes) the held-out pose study (`studies/pose_optimisation/heldout.py`), then writes its summary
(`heldout_summary.py`): summary.md and the figures. Scenes run in order, so a stopped run holds a prefix."""

from pathlib import Path


def main() -> None:
    import argparse
    import os

    from studies import folders
    from studies.pose_optimisation.heldout import SPLITS, run
    from studies.pose_optimisation.heldout_summary import summarise

    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(prog="python -m studies.pose_optimisation.heldout_main", description=__doc__)
    parser.add_argument("--split", choices=sorted(SPLITS), default="heldout")
    parser.add_argument("--count", type=int, default=24, help="scenes (default 24)")
    parser.add_argument("--start", type=int, default=0, help="skip the first K scenes (another process's span)")
    parser.add_argument("--no-summary", action="store_true", help="run only (a span whose CSVs are merged later)")
    folders.add_argument(parser)
    parser.add_argument("--out", type=Path, default=None, help="default results/SPLIT-lab")
    parser.add_argument("--no-asr", action="store_true", help="skip Whisper (no WER)")
    parser.add_argument("--no-gains", action="store_true", help="rank agreement only")
    args = parser.parse_args()
    out = args.out or folders.results_dir(Path(__file__).parent, args.split, args.realism)
    run(out, args.split, args.count, args.realism, asr=not args.no_asr, gains=not args.no_gains, start=args.start)
    if not args.no_summary:
        print(summarise(out))


if __name__ == "__main__":
    main()
