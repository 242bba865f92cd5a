"""Face detection on RGB images: MediaPipe's Tasks `FaceDetector` (BlazeFace), OpenCV's Haar cascade as fallback.

Images are ``[H, W, 3]`` uint8 RGB; boxes are pixels ``(x, y, width, height)`` from the top-left
corner (OpenCV's convention). "No face" is a result (`FaceResult.found` False), not an error.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import sys

import numpy as np

from armear_jax.vision.models import model_path

__all__ = ["Face", "FaceResult", "FaceDetector"]


@dataclasses.dataclass(frozen=True)
class Face:
    """One detection: pixel box ``(x, y, w, h)``, a confidence (MediaPipe: probability; Haar: level weight)."""

    box: tuple[float, float, float, float]
    score: float

    @property
    def centre(self) -> tuple[float, float]:
        x, y, w, h = self.box
        return (x + w / 2, y + h / 2)


@dataclasses.dataclass(frozen=True)
class FaceResult:
    """The most confident face of an image, or none; `faces` are all detections, best first."""

    faces: tuple[Face, ...]
    backend: str

    @property
    def found(self) -> bool:
        return bool(self.faces)

    @property
    def best(self) -> Face | None:
        return self.faces[0] if self.faces else None


def _check_image(image) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"`image` must be [H, W, 3] uint8 RGB; got shape {image.shape}, dtype {image.dtype}.")
    return np.ascontiguousarray(image)


@contextlib.contextmanager
def _native_stderr_to_null():
    """Silence LiteRT's C++ start-up chatter on fd 2 (Python exceptions still propagate)."""
    sys.stderr.flush()
    saved = os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)


class FaceDetector:
    """Detect faces with ``backend="mediapipe"`` (model ``full_range`` or ``short_range``) or ``"haar"``.

    The full-range model finds the poster's life-size face from 0.6 to 2 m in a 640 x 480 frame
    (about 45 px at 2 m, scored 0.45-0.5 there, hence `min_score` 0.4); the short-range one misses
    faces under about 60 px (about 1 m). Use as a context manager or
    call `close`.
    """

    def __init__(self, backend: str = "mediapipe", model: str = "full_range", min_score: float = 0.4,
                 cache=None):
        if backend not in ("mediapipe", "haar"):
            raise ValueError(f"`backend` must be 'mediapipe' or 'haar'; got {backend!r}.")
        self.backend, self.min_score = backend, min_score
        if backend == "mediapipe":
            import mediapipe as mp
            from mediapipe.tasks.python import BaseOptions, vision

            options = vision.FaceDetectorOptions(base_options=BaseOptions(model_asset_path=str(model_path(model, cache))),
                                                 min_detection_confidence=min_score)
            self._mp = mp
            with _native_stderr_to_null():
                self._detector = vision.FaceDetector.create_from_options(options)
            self._first = True
        else:
            import cv2

            self._cv2 = cv2
            self._detector = cv2.CascadeClassifier(cv2.data.haarcascades + "haarcascade_frontalface_default.xml")
            if self._detector.empty():
                raise FileNotFoundError("OpenCV's haarcascade_frontalface_default.xml could not be loaded.")

    def detect(self, image) -> FaceResult:
        """All faces in `image` ``[H, W, 3]`` uint8 RGB, most confident first."""
        image = _check_image(image)
        if self.backend == "mediapipe":
            frame = self._mp.Image(image_format=self._mp.ImageFormat.SRGB, data=image)
            if self._first:  # the first call logs a memory-alignment note from C++
                with _native_stderr_to_null():
                    result = self._detector.detect(frame)
                self._first = False
            else:
                result = self._detector.detect(frame)
            faces = [Face((b.origin_x, b.origin_y, b.width, b.height), float(d.categories[0].score))
                     for d in result.detections for b in [d.bounding_box]]
        else:
            gray = self._cv2.cvtColor(image, self._cv2.COLOR_RGB2GRAY)
            boxes, _, weights = self._detector.detectMultiScale3(gray, scaleFactor=1.1, minNeighbors=5,
                                                                 minSize=(16, 16), outputRejectLevels=True)
            faces = [Face(tuple(float(v) for v in b), float(w)) for b, w in zip(boxes, np.ravel(weights))]
        faces = sorted((f for f in faces if self.backend == "haar" or f.score >= self.min_score),
                       key=lambda f: -f.score)
        return FaceResult(tuple(faces), self.backend)

    def close(self) -> None:
        if self.backend == "mediapipe":
            self._detector.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
