"""The eyes: face-detection models (resolved offline, digest-checked) and detectors.

Images ``[H, W, 3]`` uint8 RGB; boxes in pixels ``(x, y, w, h)`` from the top-left corner.
"""

from armear_jax.vision.detect import Face as Face
from armear_jax.vision.detect import FaceDetector as FaceDetector
from armear_jax.vision.detect import FaceResult as FaceResult
from armear_jax.vision.models import FACE_MODELS as FACE_MODELS
from armear_jax.vision.models import fetch_models as fetch_models
from armear_jax.vision.models import model_cache as model_cache
from armear_jax.vision.models import model_path as model_path
