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
    scale = face_px / 100.0  # the face spans about 100 px of the 150 px wide poster, centred
    poster = np.asarray(poster.resize((int(150 * scale), int(200 * scale))))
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
            scale = face_px / 100.0  # the face centre is the poster's centre, (75, 100) of 150 x 200 px
            assert abs(u - (200 + 75 * scale)) < 0.25 * face_px and abs(v - (60 + 100 * scale)) < 0.3 * face_px
            assert result.best.box[2] == pytest.approx(face_px, rel=0.5)
        empty = detector.detect(np.full((480, 640, 3), 150, np.uint8))
        assert not empty.found and empty.best is None
    with pytest.raises(ValueError, match=r"\[H, W, 3\] uint8"):
        V.FaceDetector("haar").detect(np.zeros((480, 640), np.uint8))
    with pytest.raises(ValueError, match="backend"):
        V.FaceDetector("yolo")


CAMERA_X = 0.414  # the colour camera's x in the face-detection pose looking along +x (base frame)


def _scene_camera(talker):
    from armear_jax import arm as A

    environment = A.Environment(talker=talker)
    return environment, V.SimulatedCamera(A.build_scene(environment), seed=1)


def _poster_surface(talker):
    """The talker point moved 5 mm toward the base: the poster's printed face."""
    t = np.asarray(talker, float)
    facing = -np.array([t[0], t[1], 0.0]) / np.hypot(t[0], t[1])
    return t + 0.005 * facing


@pytest.mark.parametrize("distance,off_axis_deg,tolerance", [(0.6, 0, 0.02), (1.0, 0, 0.02), (1.5, 0, 0.04),
                                                             (2.0, 0, 0.04), (1.0, 15, 0.02)])
def test_rendered_poster_is_found_and_located_in_3d(distance, off_axis_deg, tolerance):
    _models_or_skip()
    a = np.deg2rad(off_axis_deg)
    talker = (CAMERA_X + distance * np.cos(a), distance * np.sin(a), 0.85)
    _, camera = _scene_camera(talker)
    with camera, V.FaceDetector() as detector:
        capture = camera.capture(V.look_pose(0.0), frames=5)
        assert capture.rgb.shape == (480, 640, 3) and capture.depth.shape == (5, 270, 480)
        near = capture.depth[capture.depth > 0]
        assert 0.0 < np.mean(capture.depth == 0) < 1.0 and near.size and near.max() <= 6.5  # dropouts, range
        result = detector.detect(capture.rgb)
        assert result.found, (distance, off_axis_deg)
        position = V.face_position(capture, result.best.box)
    error = np.linalg.norm(position - _poster_surface(talker))
    assert error < tolerance, error
    if distance == 1.0 and off_axis_deg == 0:  # a capture carries its intrinsics: face_position uses them
        import dataclasses

        shifted = dataclasses.replace(V.COLOR, cx=V.COLOR.cx + 40.0)
        moved = V.face_position(dataclasses.replace(capture, color_intrinsics=shifted), result.best.box)
        np.testing.assert_allclose(moved, V.face_position(capture, result.best.box, color=shifted))
        assert np.linalg.norm(moved - position) > 0.03


def test_empty_scene_shows_no_face():
    _models_or_skip()
    _, camera = _scene_camera(None)
    with camera, V.FaceDetector() as detector:
        assert not detector.detect(camera.capture(V.look_pose(0.0), frames=1).rgb).found


def test_look_pose_points_the_camera_at_the_azimuth():
    import jax.numpy as jnp

    from armear_jax import arm as A

    arm = A.build_arm()
    for azimuth in (0.0, 20.0, -75.0, 160.0):
        frames = A.forward_kinematics(arm, jnp.asarray(V.look_pose(np.deg2rad(azimuth)), jnp.float32))
        forward = np.asarray(frames.color_rotation)[:, 2]
        assert np.rad2deg(np.arctan2(forward[1], forward[0])) == pytest.approx(azimuth, abs=1e-3)


def test_intrinsics_round_trip_and_scan_order():
    uv = np.array([[10.0, 20.0], [320.0, 240.0]])
    points = V.COLOR.back_project(uv[:, 0], uv[:, 1], np.array([0.7, 2.0]))
    np.testing.assert_allclose(V.COLOR.project(points), uv, atol=1e-9)
    assert V.scan_azimuths(350.0, 20.0, 2) == [350.0, 10.0, 330.0, 30.0, 310.0]


def test_scan_finds_a_talker_away_from_the_first_look():
    from armear_jax import arm as A

    _models_or_skip()
    for offset_deg in (25.0, 45.0):
        a = np.deg2rad(offset_deg)
        talker = (1.3 * np.cos(a), 1.3 * np.sin(a), 0.85)
        environment, camera = _scene_camera(talker)
        moves = []
        with camera, V.FaceDetector() as detector:
            result = V.find_talker(camera.arm, camera, detector, azimuth_deg=0.0,
                                   q_start=A.named_pose("home"), environment=environment,
                                   move=lambda times, waypoints: moves.append(len(waypoints)))
        assert result.found, (offset_deg, result.tried, result.skipped)
        assert np.linalg.norm(result.position - _poster_surface(talker)) < 0.04
        assert len(moves) == len(result.tried) and result.tried[0] == 0.0
        assert len(result.tried) >= 2 and abs(result.tried[-1] - offset_deg) <= 26.0  # found by scanning toward it
        assert 20.0 in result.tried
