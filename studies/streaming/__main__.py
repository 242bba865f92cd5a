"""python -m studies.streaming [--part ssl|enhancement|moving|all] [--realism lab] [--out DIR] [--limit N]

Streams the SSL and enhancement quick grids and the moving-arm scenes (`studies.streaming.run`), resumably, then
writes summary.md, the tables and the plot."""

import argparse
import os
from pathlib import Path

from studies import folders
from studies.streaming.run import enhancement_part, moving_part, ssl_part, write_masker_record
from studies.streaming.summary import summarise

PARTS = ("ssl", "enhancement", "moving")


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(prog="python -m studies.streaming", description=__doc__)
    parser.add_argument("--part", choices=PARTS + ("all",), default="all")
    folders.add_argument(parser)
    parser.add_argument("--masks", nargs="+", choices=("oracle", "dnn"), default=["oracle", "dnn"])
    parser.add_argument("--out", type=Path, default=None, help="default studies/streaming/results/quick-REALISM")
    parser.add_argument("--limit", type=int, default=None, help="only the first N mixtures (ssl) or groups")
    parser.add_argument("--cache", type=Path, default=None,
                        help="keep the moving-arm renders here and reuse them (they do not depend on the masks)")
    parser.add_argument("--summary-only", action="store_true", help="write the summary of what has run")
    args = parser.parse_args()
    out = args.out or folders.results_dir(Path(__file__).parent, "quick", args.realism)
    if not args.summary_only:
        write_masker_record(out)
        parts = PARTS if args.part == "all" else (args.part,)
        if "ssl" in parts:
            ssl_part(out, args.realism, limit=args.limit, masks=tuple(args.masks))
        if "enhancement" in parts:
            enhancement_part(out, args.realism, limit=args.limit, masks=tuple(args.masks))
        if "moving" in parts:
            moving_part(out, args.realism, masks=tuple(args.masks), cache=args.cache)
    print(summarise(out))


if __name__ == "__main__":
    main()
