"""Pose scoring through MJX kinematics and the room model, and the safe multi-start optimiser."""

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armear_jax import arm as A
from armear_jax import pose_optimisation as O
from armear_jax import simulation as S
from armear_jax.pose_optimisation.optimiser import _run_adam
from armear_jax.pose_optimisation.proxies import _model_scms, _transfer_functions
from armear_jax.pose_optimisation.scene import _diffuse_power
from tests import reference


@pytest.fixture(scope="module")
def setting():
    world = S.make_world(talker_doa=60.0, noise_doa=250.0, noise_kind="drill", snr_db=0.0)
    model = A.build_arm()
    environment = A.Environment(talker=world.face, room_min=world.environment.room_min,
                                room_max=world.environment.room_max)
    return world, O.pose_scene(world.scene), model, environment


def _look(face):
    q = A.named_pose("face_detection").copy()
    q[0] = -np.arctan2(face[1], face[0])
    return q


@pytest.mark.parametrize("objective", O.OBJECTIVES)
def test_gradient_through_the_whole_chain_matches_finite_differences(setting, objective):
    _, scene, _, _ = setting
    model = A.build_arm(dtype=jnp.float64)
    scene64 = jax.tree_util.tree_map(lambda x: x.astype(jnp.float64) if jnp.issubdtype(x.dtype, jnp.floating) else x,
                                     scene)
    q = jnp.asarray(A.named_pose("home") + np.array([0.1, -0.2, 0.3, 0.2, -0.1, 0.15, 0.05]))
    score = jax.jit(lambda q: O.score_pose(model, q, scene64, objective=objective))  # one compilation, 14 calls
    grad = jax.jit(jax.grad(lambda q: O.score_pose(model, q, scene64, objective=objective)))(q)
    assert np.all(np.isfinite(np.asarray(grad))) and float(jnp.linalg.norm(grad)) > 1e-3
    for i in range(7):
        e = jnp.zeros(7).at[i].set(1e-5)
        fd = (score(q + e) - score(q - e)) / 2e-5
        np.testing.assert_allclose(float(grad[i]), float(fd), rtol=2e-3, atol=2e-4)


def test_batched_scoring_equals_a_loop(setting):
    _, scene, model, _ = setting
    qs = np.stack([A.named_pose(n) for n in ("home", "vertical", "retract", "face_detection")])
    batched = np.asarray(O.score_poses(model, qs, scene))
    loop = [float(O.score_pose(model, jnp.asarray(q, jnp.float32), scene)) for q in qs]
    np.testing.assert_allclose(batched, loop, rtol=1e-5)
    assert np.all(np.isfinite(batched)) and len(set(np.round(batched, 3))) == 4


def test_free_field_moving_sub_array_d_closer_raises_the_predicted_sinr():
    world = S.make_world(talker_doa=30.0, noise_doa=200.0, noise_kind="engine", snr_db=0.0, rt60=0.05)
    scene = O.pose_scene(world.scene, order=0)  # direct paths only; the late field of an almost anechoic room
    model = A.build_arm()
    face = np.asarray(world.face)
    score = jax.jit(lambda q: O.score_pose(model, q, scene))
    scores = []
    for reach in (0.6, 0.75, 0.9):  # the end effector ever nearer the face along the shoulder-face line
        plan = A.listening_pose(model, face, _look(face), spec=A.ListeningSpec(reach=reach))
        assert plan.status == "ok", plan.reason
        scores.append(float(score(jnp.asarray(plan.q, jnp.float32))))
    assert scores[0] < scores[1] < scores[2], scores


def test_distortion_proxy_matches_the_loop_reference_and_is_the_sinr_for_rank_one_speech(setting):
    _, scene, model, _ = setting
    mics = A.forward_kinematics(model, jnp.asarray(A.named_pose("stat_1"), jnp.float32)).mic_positions
    phi_xx, phi_bb = (np.asarray(p, complex) for p in _model_scms(scene, mics))
    for phi in (phi_xx, phi_bb):  # float32 sums of a few products: Hermitian to a few 6e-8 of the largest entry
        # (np.allclose's absolute 1e-8 is 1e-3 of these 1e-5 entries); a lost conjugate is off by the entries
        assert np.allclose(phi, np.conj(np.swapaxes(phi, 1, 2)), rtol=0, atol=1e-6 * np.abs(phi).max())
    got = [np.asarray(v) for v in O.predicted_distortion(jnp.asarray(phi_xx), jnp.asarray(phi_bb), 15)]
    want = reference.mvdr_distortion(phi_xx, phi_bb, 15, 1e-4)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-6, atol=1e-9 * want[0].max())
    assert np.all(want[1] > 1e-3 * want[0])  # the late speech is distorted
    h = np.asarray(_transfer_functions(scene, mics)[0], complex)  # [F, C], with the talker's directivity
    rank_one = np.asarray(scene.speech_psd)[:, None, None] * np.einsum("fc,fd->fcd", h, np.conj(h))
    target, distortion, noise = (np.asarray(v) for v in O.predicted_distortion(jnp.asarray(rank_one),
                                                                                 jnp.asarray(phi_bb), 15, 0.0))
    np.testing.assert_array_less(distortion, 1e-6 * target)  # distortionless
    whitened = np.linalg.solve(phi_bb, h[..., None])[..., 0]  # Φ_BB⁻¹ h
    sinr = np.asarray(scene.speech_psd) * np.real(np.einsum("fc,fc->f", np.conj(h), whitened))
    np.testing.assert_allclose(target / noise, sinr, rtol=1e-4)  # the output SINR of the rank-1 MVDR


def test_distortion_proxy_rewards_proximity_in_a_reverberant_room(setting):
    world, scene, model, _ = setting
    score = jax.jit(lambda q: O.score_pose(model, q, scene, objective="sdr"))
    face = np.asarray(world.face)
    scores = []
    for reach in (0.6, 0.75, 0.9):  # reverberant room (RT60 0.4 s): nearer the face, less late speech per direct
        plan = A.listening_pose(model, face, _look(face), spec=A.ListeningSpec(reach=reach))
        assert plan.status == "ok", plan.reason
        scores.append(float(score(jnp.asarray(plan.q, jnp.float32))))
    assert scores[0] < scores[1] < scores[2], scores
    with pytest.raises(ValueError, match="objective"):
        O.OptimiseConfig(objective="snr")


def test_optimised_pose_is_safe_and_at_least_as_good_as_the_paper_pose(setting):
    world, scene, model, environment = setting
    face = np.asarray(world.face)
    paper = A.listening_pose(model, face, _look(face), environment)
    result = O.optimise_pose(model, scene, environment, paper.q[None], config=O.OptimiseConfig(starts=6, steps=120))
    assert result.q is not None and A.check_pose(model, result.q, environment).ok
    paper_score = float(O.score_pose(model, jnp.asarray(paper.q, jnp.float32), scene))
    assert result.score >= paper_score - 1e-3
    assert result.trace.shape == (120, 6) and np.all(np.isfinite(result.trace))
    assert result.trace[-1, 0] >= result.trace[0, 0] - 0.5  # the paper's start does not get worse
    with pytest.raises(ValueError, match=r"\[S, 7\]"):
        O.optimise_pose(model, scene, environment, np.zeros((2, 6)))


def test_the_optimiser_improves_a_deliberately_bad_start(setting):
    """From the retracted pose (the array folded onto the base) the predicted SINR must rise by more than 1.5 dB
    (with the training-speech spectrum and the test noise realisation: 18.5 dB, 120 steps reach 20.8 dB): an
    optimiser that does not move (zero gradient, a start that is always kept) gains exactly 0 and fails this."""
    world, scene, model, environment = setting
    bad = A.named_pose("retract")
    start = float(jax.jit(lambda q: O.score_pose(model, q, scene))(jnp.asarray(bad, jnp.float32)))
    result = O.optimise_pose(model, scene, environment, bad[None], config=O.OptimiseConfig(starts=1, steps=120))
    assert result.q is not None and A.check_pose(model, result.q, environment).ok
    assert result.score > start + 1.5, (start, result.score)


def test_a_new_talker_position_does_not_recompile_the_optimiser():
    model = A.build_arm()
    sizes = []
    for doa in (60.0, 120.0):
        world = S.make_world(talker_doa=doa, noise_doa=250.0, noise_kind="drill", snr_db=0.0)
        environment = A.Environment(talker=world.face, room_min=world.environment.room_min,
                                    room_max=world.environment.room_max)
        O.optimise_pose(model, O.pose_scene(world.scene), environment, config=O.OptimiseConfig(starts=2, steps=2))
        sizes.append(_run_adam._cache_size())
    assert sizes[1] == sizes[0]  # the talker and the room are data, not compile-time constants


@pytest.mark.parametrize("case", ["talker very close", "noise behind the arm", "unreachable talker"])
def test_the_optimiser_never_returns_an_unsafe_pose(case):
    face = {"talker very close": (0.45, 0.1, 0.5), "noise behind the arm": (1.3, 0.4, 0.85),
            "unreachable talker": (2.3, -1.9, 0.85)}[case]
    noise_doa = 180.0 + np.rad2deg(np.arctan2(face[1], face[0])) if case == "noise behind the arm" else 120.0
    world = S.make_world(talker_doa=float(np.rad2deg(np.arctan2(face[1], face[0]))), noise_doa=float(noise_doa),
                         noise_kind="vacuum_pump", snr_db=0.0,
                         talker_distance=float(np.hypot(face[0], face[1])), face_height=face[2], noise_distance=1.0)
    model = A.build_arm()
    environment = A.Environment(talker=world.face, room_min=world.environment.room_min,
                                room_max=world.environment.room_max)
    result = O.optimise_pose(model, O.pose_scene(world.scene), environment,
                             config=O.OptimiseConfig(starts=4, steps=60, seed=1))
    assert result.q is None or A.check_pose(model, result.q, environment).ok
    assert result.safe.shape == (4,)
    for q, ok in zip(np.asarray(result.final_scores), result.safe):
        assert np.isfinite(q) or not ok


def test_pose_scene_refuses_a_diffuse_noise():
    from armear_jax import room as R

    scene = R.Scene(R.Talker((1.0, 0.0, 0.8)), (R.NoiseSource("drill"),))
    with pytest.raises(ValueError, match="diffuse"):
        O.pose_scene(scene)


def test_the_proxies_model_the_talkers_directivity(setting):
    """The rendered talker is a loudspeaker facing the base: turned away, both proxies must drop."""
    import dataclasses

    from armear_jax import room as R

    world, scene, model, _ = setting
    talker = world.scene.talker
    away = tuple(-np.asarray(talker.facing()))
    scene = O.pose_scene(world.scene, directivity=True)
    turned_scene = dataclasses.replace(world.scene, talker=dataclasses.replace(talker, axis=away))
    turned = O.pose_scene(turned_scene, directivity=True)
    assert scene.talker_pattern == talker.pattern and O.pose_scene(world.scene).talker_pattern == R.OMNI
    q = jnp.asarray(A.named_pose("stat_1"), jnp.float32)
    order = {"expected": O.EXPECTED_ORDER}  # the expected SDR at the renderer's order (at order 2 its tail dominates)
    for objective in O.OBJECTIVES:
        facing, back = (float(O.score_pose(model, q, O.pose_scene(w, directivity=True, order=order.get(objective, 2)),
                                           objective=objective)) for w in (world.scene, turned_scene))
        assert back < facing - 0.2, (objective, facing, back)  # speech is mostly below the driver's beaming
    assert float(jnp.sum(turned.late_speech)) == pytest.approx(float(jnp.sum(scene.late_speech)))  # same power
    omni_late = _diffuse_power(world.scene.room()) * np.asarray(scene.speech_psd)
    ratio = np.asarray(scene.late_speech) / omni_late  # a loudspeaker's mean-square gain: 1 at low f, less above
    assert ratio[0] == pytest.approx(1.0, abs=0.05) and ratio[-1] < 0.7 and np.all(np.diff(ratio) <= 1e-6)
    noise = world.scene.noises[0]
    mixed = dataclasses.replace(world.scene, noises=(noise, dataclasses.replace(noise, pattern=R.OMNI)))
    with pytest.raises(ValueError, match="one directivity"):
        O.pose_scene(mixed, directivity=True)


def test_pose_files_round_trip_and_refuse_bad_content(tmp_path):
    q = A.named_pose("home")
    path = A.save_pose_file(tmp_path / "p.json", q, score_db=1.5)
    np.testing.assert_allclose(A.load_pose_file(path), q, atol=1e-9)
    (tmp_path / "bad.json").write_text('{"q_deg": [0, 1, 2], "note": "short"}')
    with pytest.raises(ValueError, match="7 finite numbers"):
        A.load_pose_file(tmp_path / "bad.json")
    (tmp_path / "clash.json").write_text('{"q_deg": [0, 0, 0, 0, 0, 0, 0], "q_rad": [0.1, 0, 0, 0, 0, 0, 0]}')
    with pytest.raises(ValueError, match="disagree"):
        A.load_pose_file(tmp_path / "clash.json")
    with pytest.raises(ValueError, match="7 finite joint angles"):
        A.save_pose_file(tmp_path / "nan.json", np.full(7, np.nan))


@pytest.mark.xdist_group("user_data")
def test_optimise_pose_command_refines_and_writes_a_safe_pose(optimised_pose):
    """`armear optimise-pose` (the shared run, tests/conftest.py; score-pose reads its file in
    tests/test_pose_files.py) and its refusal of an unknown noise."""
    import os
    import subprocess
    import sys

    stdout, out, written = optimised_pose
    assert "paper's IK pose: ok" in stdout and out.with_suffix(".png").stat().st_size > 10_000
    assert "optimising 2 starts x 4 steps" in stdout and "refining 2 poses x 2 steps" in stdout
    assert re.search(r"selected the (given|start|perturbed) pose among [345] safe candidates", stdout), stdout
    q = A.load_pose_file(out)
    # score_db is the refinement's best safe iterate (the paper's pose is one of its starts), paper_pose_score_db
    # the paper pose's rendered SI-SDR compiled alone: at its ~8.7 dB a relative change d of the MVDR output moves
    # it by about 8.7 d · 10^(8.7/20) ≈ 24 d dB, ≲ 0.01 dB for d up to a few 1e-4 (the loaded solve's cond times
    # eps): the bound is 0.05 dB, as in the refinement test below; losing the start costs more.
    assert written["objective"] == "expected+selected+rendered" and written["score_db"] >= written["paper_pose_score_db"] - 0.05
    environment = A.Environment(talker=(0.75, 1.3, 0.85))
    assert A.check_pose(A.build_arm(), q, environment).ok
    env = dict(os.environ, JAX_PLATFORMS="cpu", MUJOCO_GL="egl")
    bad = subprocess.run([sys.executable, "-m", "armear_jax.cli", "optimise-pose", "--talker", "1,1,0.8",
                          "--noise", "1,2,0.3,jackhammer"], capture_output=True, text=True, env=env)
    assert bad.returncode == 2 and "jackhammer" in bad.stderr


def test_rendered_si_sdr_is_a_differentiable_batched_second_objective(setting):
    from armear_jax import datasets as D

    world, scene, model, _ = setting
    speech = np.concatenate([u.load() for u in D.embedded_speech("test")[:2]])
    objective = O.rendered_objective(world.scene, scene, speech, seconds=1.0, order=1, tail=False)
    qs = jnp.asarray(np.stack([A.named_pose(n) for n in ("home", "retract")]), jnp.float32)
    batched = np.asarray(jax.jit(jax.vmap(lambda q: O.rendered_si_sdr(model, q, objective)))(qs))
    single = float(jax.jit(lambda q: O.rendered_si_sdr(model, q, objective))(qs[0]))
    np.testing.assert_allclose(batched[0], single, atol=0.05)
    assert np.all(np.isfinite(batched)) and np.all(batched > 0.0)  # oracle MVDR beats 0 dB input
    grad = jax.jit(jax.grad(lambda q: O.rendered_si_sdr(model, q, objective)))(qs[0])
    assert np.all(np.isfinite(np.asarray(grad))) and float(jnp.abs(grad).max()) > 0
    with pytest.raises(ValueError, match="samples"):
        O.rendered_objective(world.scene, scene, speech[:100], seconds=1.0)


def test_rendered_objective_with_the_renderers_tail_seed_is_the_rendered_metric(setting):
    """Same scene, key and order: the objective must give the SI-SDR of `room.render` + the pipeline's MVDR."""
    import dataclasses

    import armear_jax as aj
    from armear_jax import datasets as D
    from armear_jax import pipeline as P
    from armear_jax import room as R

    world, _, model, _ = setting
    world_scene = dataclasses.replace(world.scene, order=2)
    speech = D.embedded_speech("test")[0].load()[: aj.SAMPLE_RATE]
    q = A.named_pose("stat_1")
    rendered = R.render(world_scene, {"arm": R.ArmDevice(tuple(q))}, speech)["arm"]
    spectrum = aj.stft(jnp.asarray(rendered.mixture))
    masks = P.oracle_masker(P.Recording(rendered.mixture, np.zeros(7), rendered.speech, rendered.noise), spectrum)
    out, _ = P.enhance(spectrum, masks, aj.REFERENCE_MIC, speech.shape[-1])
    want = float(aj.si_sdr(out, rendered.speech[aj.REFERENCE_MIC]))
    pose = O.pose_scene(world_scene, directivity=True)
    objective = O.rendered_objective(world_scene, pose, speech, seconds=1.0, order=2, seed=world_scene.seed)
    score = jax.jit(lambda q, objective: O.rendered_si_sdr(model, q, objective))  # objectives as arguments
    got = float(score(jnp.asarray(q, jnp.float32), objective))
    assert got == pytest.approx(want, abs=0.3)
    other = O.rendered_objective(world_scene, pose, speech, seconds=1.0, order=2, seed=world_scene.seed + 1)
    second = float(score(jnp.asarray(q, jnp.float32), other))
    assert abs(second - got) > 1e-3  # another realisation of the tail, another score
    both = O.rendered_objective(world_scene, pose, speech, seconds=1.0, order=2, seed=world_scene.seed,
                                realisations=2)  # the noise gain from the first realisation, as for `objective`
    np.testing.assert_allclose(both.noises, objective.noises, rtol=1e-6)  # `other`'s own gain is 3 % off
    # The mean over the realisations, inside one compiled program (R = 2): each realisation's score is the same
    # float32 operations on its own key, so only the mean rounds (~5e-7 dB at 7 dB): the bound is 1e-5 dB. Across
    # programs (R = 1 against R = 2) these scores differ by up to 4e-4 dB, as much as the 0.004 dB by which a
    # repeated key would move the mean, so comparing with `got` could not have told that mistake apart.
    twice = [float(score(jnp.asarray(q, jnp.float32), dataclasses.replace(both, keys=jnp.stack([k, k]))))
             for k in both.keys]
    assert float(score(jnp.asarray(q, jnp.float32), both)) == pytest.approx(sum(twice) / 2, abs=1e-5)
    with pytest.raises(ValueError, match="realisations"):
        O.rendered_objective(world_scene, pose, speech, seconds=1.0, realisations=0)


def test_rendered_objective_refines_a_pose_and_keeps_the_best_safe_iterate(setting):
    from armear_jax import datasets as D

    world, scene, model, environment = setting
    face = np.asarray(world.face)
    paper = A.listening_pose(model, face, _look(face), environment)
    speech = D.embedded_speech("train")[0].load()
    objective = O.rendered_objective(world.scene, scene, speech, seconds=0.75, order=1, tail=False)
    config = O.OptimiseConfig(starts=2, steps=6, learning_rate=0.02, objective="rendered")
    result = O.optimise_pose(model, objective, environment, np.stack([paper.q, A.named_pose("stat_1")]),
                             config=config)
    assert result.q is not None and A.check_pose(model, result.q, environment).ok
    start = float(jax.jit(lambda q: O.rendered_si_sdr(model, q, objective))(jnp.asarray(paper.q, jnp.float32)))
    # The same SI-SDR compiled into the optimiser's loop and alone: XLA fuses the two differently, so float32
    # rounding differs. The MVDR residual here is about -18 dB of the target, so a relative change d in the
    # output moves the SI-SDR by about 8.7 d / 10^(-18/20) dB; d up to a few 1e-4 (the loaded solve's cond
    # times eps) gives up to about 0.03 dB: the bound is 0.05 dB, far below any real change of pose.
    assert result.trace[0, 0] == pytest.approx(start, abs=0.05)
    assert result.score >= start - 0.05  # the start itself is feasible, so it is never lost
    with pytest.raises(TypeError, match="RenderedObjective"):
        O.optimise_pose(model, scene, environment, paper.q[None], config=config)


def test_link_scattering_is_optional_and_differentiable(setting):
    world, scene, model, _ = setting
    q = jnp.asarray(A.named_pose("home"), jnp.float32)
    plain = float(jax.jit(lambda q: O.score_pose(model, q, scene))(q))  # jitted: eager dispatch took a minute
    scattered = float(jax.jit(lambda q: O.score_pose(model, q, scene, scattering=True))(q))
    # two programs: != would pass on rounding alone (~1e-5 dB for this proxy, float32 against float64)
    assert np.isfinite(scattered) and abs(scattered - plain) > 0.05
    grad = jax.jit(jax.grad(lambda q: O.score_pose(model, q, scene, scattering=True)))(q)
    assert np.all(np.isfinite(np.asarray(grad)))
