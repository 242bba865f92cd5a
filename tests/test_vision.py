"""Face detection: offline, digest-checked models; MediaPipe and Haar on the talker's poster; no face is a result."""

import shutil
from importlib import resources

import numpy as np
import pytest

from armear_jax import vision as V

PIL = pytest.importorskip("PIL.Image")
pytest.importorskip("mediapipe")


def _models_or_skip():
    try:
        return {name: V.model_path(name) for name in V.FACE_MODELS}
    except FileNotFoundError as error:  # the README's test command runs `armear fetch-models` first
        pytest.skip(f"face models not fetched: {error}")


def _poster_on_canvas(face_px: int, size=(480, 640), offset=(60, 200)):
    """The shipped poster scaled so its face is about `face_px` wide, on a grey 640 x 480 frame."""
    poster = PIL.open(resources.files("armear_jax") / "data" / "talker_face.png").convert("RGB")
    scale = face_px / 95.0  # the face spans about 95 px of the 210 px wide poster
    poster = np.asarray(poster.resize((int(210 * scale), int(280 * scale))))
    canvas = np.full(size + (3,), 150, np.uint8)
    h, w = min(poster.shape[0], size[0] - offset[0]), min(poster.shape[1], size[1] - offset[1])
    canvas[offset[0]:offset[0] + h, offset[1]:offset[1] + w] = poster[:h, :w]
    return canvas


def test_missing_and_corrupt_models_get_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="armear fetch-models"):
        V.model_path("full_range", cache=tmp_path)
    paths = _models_or_skip()
    bad = tmp_path / paths["full_range"].name
    shutil.copy(paths["full_range"], bad)
    with open(bad, "r+b") as f:
        f.seek(1000)
        f.write(b"\x00\x01\x02")
    with pytest.raises(ValueError, match="corrupt or not the official file"):
        V.model_path("full_range", cache=tmp_path)
    with pytest.raises(ValueError, match="corrupt"):
        V.FaceDetector("mediapipe", cache=tmp_path)
    with pytest.raises(ValueError, match="name"):
        V.model_path("long_range")


@pytest.mark.parametrize("backend", ["mediapipe", "haar"])
def test_detects_the_poster_face_and_nothing_in_an_empty_frame(backend):
    _models_or_skip()
    with V.FaceDetector(backend) as detector:
        for face_px in (60, 90, 140):
            image = _poster_on_canvas(face_px)
            result = detector.detect(image)
            assert result.found, (backend, face_px)
            u, v = result.best.centre
            # the face centre in the poster: about (105, 120) px of 210 x 280, scaled and offset
            scale = face_px / 95.0
            assert abs(u - (200 + 105 * scale)) < 0.25 * face_px and abs(v - (60 + 120 * scale)) < 0.3 * face_px
            assert result.best.box[2] == pytest.approx(face_px, rel=0.5)
        empty = detector.detect(np.full((480, 640, 3), 150, np.uint8))
        assert not empty.found and empty.best is None
    with pytest.raises(ValueError, match=r"\[H, W, 3\] uint8"):
        V.FaceDetector("haar").detect(np.zeros((480, 640), np.uint8))
    with pytest.raises(ValueError, match="backend"):
        V.FaceDetector("yolo")
