"""`armear fetch-models`: put the official face-detection models into the model cache (a set-up step)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cache", type=Path, default=None, help="target folder (default: $ARMEAR_MODELS or "
                        "~/.cache/armear_jax/models)")
    parser.add_argument("--wheel", type=Path, default=None, help="a local mediapipe-0.10.21 wheel instead of pip")


def run(args: argparse.Namespace) -> int:
    from armear_jax.vision import fetch_models, model_cache, model_path

    cache = args.cache or model_cache()
    try:
        paths = {name: model_path(name, cache) for name in ("full_range", "short_range")}
        print(f"face models already in {cache} (digests checked)")
    except (FileNotFoundError, ValueError):
        paths = fetch_models(cache, args.wheel)
        print(f"fetched the face models from the official mediapipe 0.10.21 wheel into {cache} (digests checked)")
    for name, path in paths.items():
        print(f"  {name}: {path}")
    return 0
