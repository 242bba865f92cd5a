"""Thin entry point (as flax's examples/mnist/main.py): parse, then `train.train_and_evaluate`.

    armear train --config small --workdir runs/small [--set num_steps=8000 batch_size=64] [--distributed]
    python -m training.main --config tiny --workdir /tmp/tiny
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", default="small", help="paper | small | causal | tiny (default small)")
    parser.add_argument("--workdir", type=Path, required=True, help="checkpoints, metrics and the trained weights")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="override config fields, e.g. num_steps=8000 speech_dir=/data/LibriSpeech/train-clean-100")
    parser.add_argument("--distributed", action="store_true", help="call jax.distributed.initialize() (multi-host)")
    parser.add_argument("--time-limit", type=float, default=None, metavar="S",
                        help="stop cleanly after S seconds (checkpoint and weights written; run again to resume)")
    parser.add_argument("--fit-to-time", action="store_true",
                        help="with --time-limit: shorten num_steps to what the measured step rate allows, so the "
                             "learning-rate decay completes in time")


def run(args: argparse.Namespace) -> int:
    import jax

    if args.distributed:
        jax.distributed.initialize()
    from training.train import config_from_args, train_and_evaluate

    try:
        train_and_evaluate(config_from_args(args.config, args.set), args.workdir, time_limit_s=args.time_limit,
                           fit_to_time=args.fit_to_time)
    except KeyboardInterrupt:
        return 130
    except ValueError as error:
        print(f"armear train: {error}", file=sys.stderr)
        return 2
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Train the mask network.")
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
