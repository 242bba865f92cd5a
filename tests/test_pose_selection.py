"""The rendered check after the search (`pose_optimisation.selection`): safe neighbours, the argmax of the
rendered SI-SDR over safe candidates only, the given poses always in, and an objective apart from the scene."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armear_jax import arm as A
from armear_jax import datasets as D
from armear_jax import pose_optimisation as O
from armear_jax import simulation as S


@pytest.fixture(scope="module")
def setting():
    world = S.make_world(talker_doa=60.0, noise_doa=250.0, noise_kind="drill", snr_db=0.0)
    model = A.build_arm()
    environment = A.Environment(talker=world.face, room_min=world.environment.room_min,
                                room_max=world.environment.room_max)
    paper = A.listening_pose(model, np.asarray(world.face), _look(world.face), environment)
    assert paper.q is not None
    return world, model, environment, paper.q


def _look(face):
    q = A.named_pose("face_detection").copy()
    q[0] = -np.arctan2(face[1], face[0])
    return q


@pytest.fixture(scope="module")
def cheap_objective(setting):
    """Half a second of test speech, first-order images, no tail: a cheap but real rendered SI-SDR."""
    world = setting[0]
    speech = np.concatenate([u.load() for u in D.embedded_speech("test")[:1]])
    return O.rendered_objective(world.scene, O.pose_scene(world.scene, directivity=True), speech, seconds=0.5,
                                order=1, tail=False)


def test_perturbed_poses_are_safe_reproducible_and_round_robin(setting):
    """Kills: an unchecked neighbour, a draw that ignores `seed`, neighbours all around the first centre."""
    _, model, environment, paper = setting
    centres = np.stack([paper, A.named_pose("stat_1")])
    poses = O.perturbed_poses(model, centres, environment, 6, seed=3)
    assert poses.shape == (6, 7)
    assert all(A.check_pose(model, q, environment).ok for q in poses)
    np.testing.assert_array_equal(poses, O.perturbed_poses(model, centres, environment, 6, seed=3))
    assert not np.allclose(poses, O.perturbed_poses(model, centres, environment, 6, seed=4))
    nearest = np.argmin(np.linalg.norm(poses[:, None] - centres[None], axis=-1), axis=1)
    assert set(nearest[0::2]) == {0} and set(nearest[1::2]) == {1}  # 0.35 rad per joint: ~0.9 rad, centres ~3 apart
    with pytest.raises(ValueError, match=r"\[S, 7\]"):
        O.perturbed_poses(model, np.zeros((2, 6)), environment, 2)


def test_select_pose_takes_the_best_safe_candidate_by_the_rendered_si_sdr(setting, cheap_objective):
    """The scores are `rendered_si_sdr` pose by pose (5 candidates in batches of 2: the padded last batch), the
    unsafe candidate is not rendered and never chosen. Kills: argmin, a padding row's score kept, scores shifted
    between batches, an unsafe pose chosen."""
    _, model, environment, paper = setting
    unsafe = paper.copy()
    unsafe[3] = 10.0  # far outside joint 4's limits
    candidates = np.stack([paper, A.named_pose("stat_1"), unsafe, A.named_pose("stat_2"),
                           *O.perturbed_poses(model, paper[None], environment, 1, seed=1)])
    chosen = O.select_pose(model, candidates, cheap_objective, environment, batch=2)
    single = jax.jit(lambda q: O.rendered_si_sdr(model, q, cheap_objective))
    alone = np.array([np.nan if k == 2 else float(single(jnp.asarray(q, jnp.float32)))
                      for k, q in enumerate(candidates)])
    assert list(chosen.safe) == [True, True, False, True, True] and np.isnan(chosen.scores[2])
    # the same float32 chain, batched or alone: agreement to ~1e-4 relative of the output, << the 1 dB spread
    np.testing.assert_allclose(chosen.scores[[0, 1, 3, 4]], alone[[0, 1, 3, 4]], atol=0.05)
    assert np.ptp(alone[[0, 1, 3, 4]]) > 1.0
    assert chosen.index == int(np.nanargmax(alone)) and chosen.score == chosen.scores[chosen.index]
    np.testing.assert_array_equal(chosen.q, candidates[chosen.index])
    assert chosen.report.ok
    none = O.select_pose(model, unsafe[None], cheap_objective, environment)
    assert none.q is None and none.index == -1
    with pytest.raises(TypeError, match="RenderedObjective"):
        O.select_pose(model, candidates, O.pose_scene(setting[0].scene), environment)


def test_search_pose_keeps_the_given_pose_as_a_candidate_and_never_loses_to_it(setting, cheap_objective):
    """Kills: the given pose left out, a choice worse than it on the check's own objective, labels out of step."""
    _, model, environment, paper = setting
    config = O.OptimiseConfig(starts=2, steps=3, objective="sinr")
    chosen, search = O.search_pose(model, O.pose_scene(setting[0].scene), cheap_objective, environment, paper[None],
                                   config=config, perturbations=2, seed=0)
    assert search.finals.shape == (2, 7)
    np.testing.assert_array_equal(chosen.candidates[0], paper)
    labels = chosen.labels
    assert labels[0] == "given" and labels.count("perturbed") == 2 and labels.count("start") == int(search.safe.sum())
    assert len(labels) == len(chosen.candidates)
    assert chosen.score >= chosen.scores[0] and chosen.score == np.nanmax(chosen.scores)


def test_selection_objective_hears_its_own_noise_speech_and_draws(setting):
    """Kills: the scene's own noise realisation reused (what the evaluation plays), test speech, draws that
    ignore `seed`, the wrong number of draws."""
    world = setting[0]
    pose = O.pose_scene(world.scene, directivity=True)
    objective = O.selection_objective(world.scene, pose, realisations=3, seed=5)
    assert objective.keys.shape == (3, 2) and objective.speech.shape == (int(O.SELECTION_SECONDS * 16000),)
    own = O.rendered_objective(world.scene, pose, np.asarray(objective.speech), seconds=O.SELECTION_SECONDS)
    a, b = np.asarray(objective.noises[0]), np.asarray(own.noises[0])
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.2  # another realisation of the same kind, not the scene's
    first = D.embedded_speech("validation")[0].load()  # under `ideal` the dry talker signal is the speech itself
    np.testing.assert_array_equal(np.asarray(objective.speech)[:4000], first[:4000])
    assert all(not np.array_equal(u.load()[:4000], first[:4000]) for u in D.embedded_speech("test"))
    other = O.selection_objective(world.scene, pose, realisations=3, seed=6)
    assert not np.array_equal(np.asarray(other.keys), np.asarray(objective.keys))
    assert not np.allclose(np.asarray(other.noises), np.asarray(objective.noises))
