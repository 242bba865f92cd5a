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
from armear_jax.vision.camera import COLOR as COLOR
from armear_jax.vision.camera import DEPTH as DEPTH
from armear_jax.vision.camera import Capture as Capture
from armear_jax.vision.camera import DepthNoise as DepthNoise
from armear_jax.vision.camera import Intrinsics as Intrinsics
from armear_jax.vision.camera import SimulatedCamera as SimulatedCamera
from armear_jax.vision.camera import face_position as face_position
from armear_jax.vision.search import SearchResult as SearchResult
from armear_jax.vision.search import find_talker as find_talker
from armear_jax.vision.search import look_pose as look_pose
from armear_jax.vision.search import scan_azimuths as scan_azimuths
