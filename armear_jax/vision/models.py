"""The face-detection models: MediaPipe's official BlazeFace files, resolved offline and checked.

Current `mediapipe` (Tasks API) ships no model files. Its `FaceDetector` loads the BlazeFace
tflite files of the official ``mediapipe==0.10.21`` wheel unchanged. `fetch_models` gets that
wheel from PyPI with pip (a set-up step, like installing a package), extracts the two files into
the model cache and checks their SHA-256; at run time `model_path` only reads the cache (or
``$ARMEAR_MODELS``) and refuses a missing or altered file with a message that says what to run.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from armear_jax._files import file_sha256, model_cache

__all__ = ["FACE_MODELS", "model_cache", "model_path", "fetch_models"]

# name -> (path inside the mediapipe 0.10.21 wheel, size in bytes, sha256)
FACE_MODELS = {
    "full_range": ("mediapipe/modules/face_detection/face_detection_full_range_sparse.tflite", 676_746,
                   "2c3728e6da56f21e21a320433396fb06d40d9088f2247c05e5635a688d45dfe1"),
    "short_range": ("mediapipe/modules/face_detection/face_detection_short_range.tflite", 229_714,
                    "bbff11cebd1eb27a1e004cae0b0e63ec8c551cbf34a4451148b4908b8db3eca8"),
}
SOURCE_WHEEL = "mediapipe==0.10.21"


def model_path(name: str = "full_range", cache: Path | None = None) -> Path:
    """The checked local file of face model `name` (``full_range`` or ``short_range``)."""
    if name not in FACE_MODELS:
        raise ValueError(f"`name` must be one of {sorted(FACE_MODELS)}; got {name!r}.")
    inner, size, sha = FACE_MODELS[name]
    path = (model_cache() if cache is None else Path(cache)) / Path(inner).name
    how = f"run `armear fetch-models` (pip downloads the official {SOURCE_WHEEL} wheel and extracts it)"
    if not path.is_file():
        raise FileNotFoundError(f"face model {name!r} not found at {path}; {how}, or set $ARMEAR_MODELS to a "
                                f"folder holding {Path(inner).name} (OpenCV's Haar cascade, FaceDetector('haar'), needs no "
                                "model file).")
    if path.stat().st_size != size or file_sha256(path) != sha:
        raise ValueError(f"face model {path} is corrupt or not the official file (expected {size} bytes, "
                         f"sha256 {sha}); delete it and {how}.")
    return path


def fetch_models(cache: Path | None = None, wheel: Path | None = None) -> dict[str, Path]:
    """Put both face models into the cache from the official wheel (downloaded by pip unless given)."""
    cache = model_cache() if cache is None else Path(cache)
    cache.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        if wheel is None:
            subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "--only-binary=:all:", "-q",
                            SOURCE_WHEEL, "-d", tmp], check=True)
            wheel = next(Path(tmp).glob("mediapipe-*.whl"))
        with zipfile.ZipFile(wheel) as archive:
            for name, (inner, _, _) in FACE_MODELS.items():
                target = cache / Path(inner).name
                part = target.with_name(target.name + ".part")
                with archive.open(inner) as src, open(part, "wb") as dst:
                    shutil.copyfileobj(src, dst)
                os.replace(part, target)
    return {name: model_path(name, cache) for name in FACE_MODELS}
