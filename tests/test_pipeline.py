"""The whole system in simulation: SSL, face, IK, move, MVDR; and every failure path ends in a report."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

import armear_jax as aj
from armear_jax import arm as A
from armear_jax import datasets as D
from armear_jax import pipeline as P
from armear_jax import simulation as S

pytest.importorskip("mediapipe")
from armear_jax.vision import FaceDetector  # noqa: E402


@pytest.fixture(scope="module")
def speech():
    items = [u for u in D.embedded_speech("validation") if u.voice == "flite:rms"][:2]
    return np.concatenate([items[0].load(), np.zeros(4800, np.float32), items[1].load()])


@pytest.fixture(scope="module")
def detector():
    with FaceDetector() as d:
        yield d


@pytest.fixture(scope="module")
def masker():
    return P.dnn_masker()


def _run(world, speech, detector, masker, config=None, **backend):
    config = config or P.PipelineConfig(environment=world.environment)
    arm, mics, camera, model = S.simulated_backends(world, speech, config.start_q(), **backend)
    with camera:
        result = P.run_pipeline(arm, mics, camera, detector, model, masker, config)
    return result, arm, model


@pytest.fixture(scope="module")
def small_room_run(speech, detector, masker):
    world = S.make_world(talker_doa=130.0, noise_doa=20.0, noise_kind="engine", snr_db=0.0, seed=3,
                         size=(4.0, 4.5, 2.75), rt60=0.3)
    return (world, *_run(world, speech, detector, masker))


def test_the_whole_pipeline_at_0_db_in_a_small_room(small_room_run):
    world, result, arm, model = small_room_run
    assert result.status == "ok", result.message
    truth = P.talker_azimuth_deg(world.scene.talker.position)
    assert abs((result.ssl.azimuth_deg - truth + 180) % 360 - 180) < 5.0  # measured 1.6 deg
    assert np.linalg.norm(result.face - np.asarray(world.face)) < 0.05
    environment = dataclasses.replace(world.environment, talker=world.face)
    assert A.check_pose(model, result.second.q, environment).ok
    for times, waypoints in arm.log:  # every executed move was safe and timed by the speed limits
        assert A.check_trajectory(model, waypoints, environment).ok and np.all(np.diff(times) > 0)
    np.testing.assert_allclose(arm.joint_angles(), result.second.q)
    ref = aj.REFERENCE_MIC
    start = float(aj.si_sdr(result.first.audio[ref], result.first.speech[ref]))
    listening = float(aj.si_sdr(result.second.audio[ref], result.second.speech[ref]))
    enhanced = float(aj.si_sdr(result.enhanced, result.second.speech[ref]))
    # moving helps (measured 1.1 -> 4.8 dB at mic 16 with the first masker and noise seed; the margins were kept
    # for the retrained masker and the test-split noise) and the MVDR helps at the same pose (4.8 -> 10.8 dB); an
    # MVDR that passes mic 16 through, or a masker that gives up, fails the second margin. (At 10 dB input the
    # MVDR sits below mic 16 at the listening pose here, 12.7 against 14.9 dB: the reference is the reverberant
    # image, which a 32 ms STFT cannot reproduce, so that level cannot show the beamformer at work.)
    assert listening > start + 1.0 and enhanced > listening + 2.0, (start, listening, enhanced)
    # the end-effector group is closer to the face than at the start
    d_start = np.linalg.norm(np.asarray(A.mic_positions(model, jnp.asarray(result.first.q, jnp.float32)))[12:]
                             - np.asarray(world.face), axis=1).mean()
    d_listen = np.linalg.norm(np.asarray(A.mic_positions(model, jnp.asarray(result.second.q, jnp.float32)))[12:]
                              - np.asarray(world.face), axis=1).mean()
    assert d_listen < d_start - 0.3
    assert set(result.stage_seconds) >= {"record at the start pose", "IK: listening pose", "move to the listening pose"}


def test_no_face_where_ssl_points_ends_in_a_report(speech, detector, masker):
    world = S.make_world(talker_doa=60.0, noise_doa=250.0, noise_kind="drill", snr_db=10.0, seed=1,
                         face_doa=160.0)  # the voice at 60 deg, the poster at 160: the camera finds nothing
    result, arm, _ = _run(world, speech, detector, masker)
    assert result.status == "no_face" and "no face seen" in result.message
    assert result.second is None and result.enhanced_at == "start" and result.enhanced.shape == speech.shape
    assert len(result.search.tried) == 5  # the SSL azimuth and +-20, +-40 deg
    assert np.isfinite(result.enhanced).all()


def test_unreachable_and_too_close_listening_poses_end_in_a_report(speech, detector, masker):
    world = S.make_world(talker_doa=100.0, noise_doa=300.0, noise_kind="engine", snr_db=10.0, seed=2)
    config = P.PipelineConfig(environment=world.environment, listening=A.ListeningSpec(max_distance=0.2))
    result, arm, _ = _run(world, speech, detector, masker, config)
    assert result.status == "unreachable" and "could get no closer" in result.message
    assert result.enhanced_at == "start" and result.face is not None
    assert len(arm.log) == 1  # the look, and nothing after it


def test_listening_target_points_the_tool_axis_at_the_face():
    face = np.array([1.2, -0.6, 0.8])
    position, rotation, distance = A.listening_target(face)
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(rotation[:, 2], (face - position) / np.linalg.norm(face - position), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(face - position), distance)
    shoulder = np.asarray(A.gen3.SHOULDER)
    np.testing.assert_allclose(np.linalg.norm(position - shoulder), A.ListeningSpec().reach, atol=1e-9)
    near = np.array([0.7, 0.0, 0.5])  # within reach: the stand-off rules
    assert A.listening_target(near)[2] == pytest.approx(A.ListeningSpec().standoff)
    with pytest.raises(ValueError, match="finite"):
        A.listening_target([1.0, np.nan, 0.3])


def test_listening_pose_is_safe_or_says_why():
    model = A.build_arm()
    face = np.array([1.1, 0.9, 0.85])
    look = A.named_pose("face_detection").copy()
    look[0] = -np.arctan2(face[1], face[0])
    plan = A.listening_pose(model, face, look)
    assert plan.status == "ok" and plan.position_error < 0.01
    frames = A.forward_kinematics(model, jnp.asarray(plan.q, jnp.float32))
    np.testing.assert_allclose(np.asarray(frames.end_effector_position), plan.target, atol=0.01)
    assert A.check_pose(model, plan.q, A.Environment(talker=tuple(face))).ok
    too_close = A.listening_pose(model, np.array([0.25, 0.1, 0.45]), look)
    assert too_close.status == "too_close" and too_close.q is None and "from the shoulder" in too_close.reason
    far = A.listening_pose(model, np.array([3.5, 0.0, 0.9]), look)
    assert far.status == "unreachable" and far.q is None
    walled = A.listening_pose(model, face, look, A.Environment(room_max=(2.5, 0.2, 2.0)))
    assert walled.status in ("unsafe", "unreachable") and walled.q is None and walled.reason


def test_simulated_arm_refuses_a_move_that_does_not_start_where_it_is():
    arm = S.SimulatedArm(A.named_pose("home"))
    times, waypoints = A.plan_trajectory(A.named_pose("vertical"), A.named_pose("home"))
    with pytest.raises(ValueError, match="starting at the current pose"):
        arm.move(times, waypoints)
    times, waypoints = A.plan_trajectory(A.named_pose("home"), A.named_pose("vertical"))
    arm.move(times, waypoints)
    np.testing.assert_allclose(arm.joint_angles(), A.named_pose("vertical"))
    assert arm.seconds_moving == pytest.approx(times[-1])


def test_enhance_and_localise_check_their_inputs():
    spectrum = jnp.zeros((4, 257, 20), jnp.complex64)
    with pytest.raises(ValueError, match=r"\[C, F, T\]"):
        P.enhance(spectrum, jnp.zeros((4, 257, 19)))
    with pytest.raises(ValueError, match="reference"):
        P.enhance(spectrum, jnp.zeros((4, 257, 20)), reference=7)
    with pytest.raises(ValueError, match=r"\[C, 3\]"):
        P.localise(spectrum, jnp.zeros((4, 257, 20)), jnp.zeros((3, 3)))
    with pytest.raises(ValueError, match="only a simulated recording"):
        P.oracle_masker(P.Recording(np.zeros((16, 100)), np.zeros(7)), spectrum)
    with pytest.raises(ValueError, match=r"one of \('auto', 'auto-sdr'\) or a channel index 0..3; got 'best'"):
        P.enhance(spectrum, jnp.zeros((4, 257, 20)), reference="best")
    for auto in ("auto", "auto-sdr"):  # silence: finite, a valid mic
        out, chosen = P.enhance(spectrum, jnp.zeros((4, 257, 20)), auto, 2400)
        assert out.shape == (2400,) and np.isfinite(out).all() and 0 <= chosen < 4
