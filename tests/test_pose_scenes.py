"""The held-out pose study's scenes are disjoint from its development scenes, and its summary's statistics."""

import dataclasses

import numpy as np
import pytest

from studies.pose_optimisation import heldout_summary as H
from studies.pose_optimisation import scenes as P


def test_heldout_scenes_are_disjoint_from_development_and_reproducible():
    development, heldout = P.development_scenes(16), P.heldout_scenes(24)
    P.check_disjoint(development, heldout)
    assert heldout == P.heldout_scenes(24) and heldout[:5] == P.heldout_scenes(5)
    assert len({s.size for s in heldout}) == 24  # a new room per scene
    distances = [s.distance for s in heldout]
    assert min(distances) < 1.3 and max(distances) > 2.0  # inside and beyond the arm's reach
    assert {len(s.noises) for s in heldout} == {1, 2}
    for s in heldout:
        world = s.world(0.0)  # every source inside its room, as the renderer requires
        assert world.scene.size == s.size and len(world.scene.noises) == len(s.noises)
    bad = dataclasses.replace(heldout[0], noises=((P.DEVELOPMENT_NOISES[0], (1.0, 1.0, 0.5), 50_000),))
    with pytest.raises(AssertionError, match="also in development"):
        P.check_disjoint(development, [bad])
    near = dataclasses.replace(heldout[0], size=(5.3, 4.8, 2.9), rt60=0.45)
    with pytest.raises(AssertionError, match="near the development room"):
        P.check_disjoint(development, [near])


def _scene(values, reference, draws=8, spread=0.0, seed=0):
    rng = np.random.default_rng(seed)
    poses = {}
    for k, (v, r) in enumerate(zip(values, reference)):
        d = r + spread * rng.standard_normal(draws)
        poses[f"p{k}"] = {"expected_db": v, "sdr_db": -v, "sinr_db": 0.0 * v + k % 2,
                          "draws_db": " ".join(map(str, d))}
    return poses


def test_agreement_statistics_reward_the_right_order_and_punish_the_reverse():
    reference = np.arange(10.0)
    scenes = {"h000": _scene(reference * 2 + 1, reference), "h001": _scene(reference ** 3, reference)}
    _, numbers = H.agreement_table(scenes)
    rho, pairwise, total = numbers[("all ten poses", "expected_db")]
    assert rho[0] == pytest.approx(1.0) and pairwise == 1.0 and total == 90
    rho, pairwise, _ = numbers[("all ten poses", "sdr_db")]
    assert rho[0] == pytest.approx(-1.0) and pairwise == 0.0
    assert H._pairwise([1, 2, 3], [1, 1, 2]) == (2, 2)  # a tie in the reference is not a pair


def test_reliability_of_a_noisy_reference_is_below_one_and_of_an_exact_one_is_one():
    exact = {"h000": _scene(np.arange(10.0), np.arange(10.0))}
    noisy = {f"h{k:03d}": _scene(np.arange(10.0), np.arange(10.0) * 0.2, spread=1.0, seed=k) for k in range(6)}
    assert H.reliability(exact)["split_half"] == pytest.approx(1.0)
    stats = H.reliability(noisy)
    assert stats["single_draw"] < stats["split_half"] < stats["spearman_brown"] < 1.0
    assert stats["draw_std_db"] == pytest.approx(1.0, rel=0.25)
