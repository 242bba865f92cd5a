"""`armear_jax.arm.safety`'s checks before a trajectory is sent, each against a plain loop over joints or waypoints.

Every test draws many random cases and requires the function to refuse exactly where the loop finds a fault
(or to return what the loop computes), so removing, inverting or loosening a check makes it fail.
"""

import dataclasses
import math

import numpy as np
import pytest

from armear_jax.arm.gen3 import JOINTS
from armear_jax.arm.safety import (Environment, Margins, densify, min_duration, plan_trajectory,
                                   strictest_environments, strictest_margins, validate_start, validate_straight_line,
                                   validate_trajectory, validate_turns)

CONTINUOUS = [j.limit is None for j in JOINTS]
CASES = 300
TALKERS = (None, (1.0, 0.0, 0.5), (0.5, 0.5, 0.5))


def _refuses(function, *args) -> bool:
    try:
        function(*args)
    except ValueError:
        return True
    return False


def _wrap180(x: float) -> float:
    while x >= 180.0:
        x -= 360.0
    while x < -180.0:
        x += 360.0
    return x


def test_min_duration_is_the_slowest_joints_time_at_its_capped_peak_speed():
    """Kills: the peak factor ignored, min over joints in place of max, the speed fraction ignored."""
    rng = np.random.default_rng(0)
    for _ in range(CASES):
        delta = rng.uniform(-3.0, 3.0, 7) * (rng.random(7) < 0.7)
        fraction, peak = rng.uniform(0.05, 1.0), rng.uniform(1.0, 3.0)
        expected = 0.0
        for d, joint in zip(delta, JOINTS, strict=True):
            expected = max(expected, peak * abs(d) / (fraction * joint.velocity))
        assert min_duration(delta, fraction, peak) == pytest.approx(expected, rel=1e-12, abs=0.0)
    q0, q1 = np.zeros(7), np.deg2rad([170.0, 20, -190.0, 0, 0, 0, 0])  # joint 3 continuous: the short way, 170 deg
    times, _ = plan_trajectory(q0, q1, 0.4)
    assert times[-1] == pytest.approx(np.deg2rad(170.0) / (0.4 * JOINTS[0].velocity))
    for fraction, peak in ((0.0, 1.0), (1.5, 1.0), (float("nan"), 1.0), (0.5, 0.9)):
        with pytest.raises(ValueError, match="speed_fraction|peak_factor"):
            min_duration(np.ones(7), fraction, peak)
    with pytest.raises(ValueError, match=r"`delta` must be \[7\] joint values; got shape \(6,\)"):
        min_duration(np.ones(6), 0.5)


def _trajectory_is_valid(times, waypoints) -> bool:
    times, waypoints = np.asarray(times, float), np.asarray(waypoints, float)
    if waypoints.ndim != 2 or waypoints.shape[1] != 7 or waypoints.shape[0] < 1 or times.shape != (len(waypoints),):
        return False
    for k in range(len(times)):
        if not math.isfinite(times[k]) or not all(math.isfinite(v) for v in waypoints[k]):
            return False
        if k and times[k] < times[k - 1]:
            return False
    return True


def test_validate_trajectory_refuses_exactly_the_trajectories_a_loop_finds_bad():
    """Equal times pass (a pause); kills a strict-increase mutant, an inverted or dropped order check, and a
    finiteness check dropped for either array."""
    rng = np.random.default_rng(1)
    refused = 0
    for case in range(CASES):
        k = int(rng.integers(1, 8))
        times = np.cumsum(rng.choice([0.0, 0.1, 0.5], k))
        waypoints = rng.uniform(-3, 3, (k, 7))
        fault = case % 6
        if fault == 1:
            times[rng.integers(k)] = rng.choice([np.nan, np.inf])
        elif fault == 2:
            waypoints[rng.integers(k), rng.integers(7)] = np.nan
        elif fault == 3 and k > 1:
            j = int(rng.integers(1, k))
            times[j] = times[j - 1] - 0.05
        elif fault == 4:
            times = times[:-1]
        elif fault == 5:
            waypoints = waypoints[:, :6]
        valid = _trajectory_is_valid(times, waypoints)
        refused += not valid
        assert _refuses(validate_trajectory, times, waypoints) == (not valid), (case, times, waypoints)
        if valid:
            out_times, out_waypoints = validate_trajectory(times, waypoints)
            np.testing.assert_array_equal(out_waypoints, waypoints)
            assert out_times.dtype == np.float64
    assert 0.3 * CASES < refused < 0.95 * CASES
    with pytest.raises(ValueError, match=r"times\[3\] = 0.2 s comes after times\[2\] = 0.3 s"):
        validate_trajectory([0.0, 0.1, 0.3, 0.2], np.zeros((4, 7)))


def test_validate_start_refuses_exactly_a_joint_further_off_than_the_tolerance_around_the_circle():
    """A first waypoint a whole turn from the measured angle is the same pose. Kills: no wrapping, one joint
    checked, the comparison inverted."""
    rng = np.random.default_rng(2)
    for case in range(CASES):
        measured = rng.uniform(-np.pi, np.pi, 7)
        offset_deg = rng.uniform(-0.9, 0.9, 7)
        joint = int(rng.integers(7))
        offset_deg[joint] = rng.choice([rng.uniform(-3, 3), 360.0 + rng.uniform(-3, 3), -360.0])
        first = measured + np.deg2rad(offset_deg)
        tolerance = 1.0
        off = [abs(_wrap180(math.degrees(f - m))) for f, m in zip(first, measured, strict=True)]
        expected = any(o > tolerance for o in off)
        assert _refuses(validate_start, measured, first, tolerance) == expected, (case, off)
    with pytest.raises(ValueError, match=r"joint 4 is 2.00 deg off; tolerance 1.0 deg"):
        validate_start(np.zeros(7), np.deg2rad([0, 0, 0, 2.0, 0, 0, 0]), 1.0)


def _off_line_deg(waypoints) -> float:
    """The most any waypoint lies from the segment first-last: max over waypoints of the smallest (over 20001
    points along the segment) largest joint difference, in degrees."""
    start, end = waypoints[0], waypoints[-1]
    along = start + np.linspace(0.0, 1.0, 20001)[:, None] * (end - start)
    worst = 0.0
    for row in waypoints:
        worst = max(worst, float(np.min(np.max(np.abs(np.rad2deg(row - along)), axis=1))))
    return worst


def test_validate_straight_line_refuses_a_waypoint_a_sampled_search_finds_off_the_line():
    """The function measures at the projection onto the line, within sqrt(7) of the sampled minimum: cases
    between the two are not drawn. Kills: the off-line check dropped or inverted, the tolerance ignored."""
    rng = np.random.default_rng(3)
    tolerance, checked = 0.5, 0
    while checked < 60:
        start = rng.uniform(-2, 2, 7)
        delta = np.deg2rad(rng.uniform(-170, 170, 7))
        s = np.sort(rng.uniform(0, 1, 5))
        waypoints = np.concatenate([start[None], start + s[:, None] * delta, (start + delta)[None]])
        waypoints[1 + int(rng.integers(5))] += np.deg2rad(rng.choice([-1, 1], 7) * rng.uniform(0, 2.0 * tolerance))
        off = _off_line_deg(waypoints)
        if off * math.sqrt(7) < tolerance:
            expected = False
        elif off > tolerance * 1.01:
            expected = True
        else:
            continue
        checked += 1
        assert _refuses(validate_straight_line, waypoints, tolerance) == expected, off
        if not expected:
            np.testing.assert_allclose(validate_straight_line(waypoints, tolerance), waypoints[-1] - waypoints[0])


def test_validate_straight_line_refuses_a_continuous_joint_the_long_way_round_only():
    """Kills: the long-way check dropped, or applied to the limited joints (whose 190 deg is the literal way)."""
    for joint in range(7):
        for turn in (179.0, 181.0, -181.0):
            waypoints = np.linspace(np.zeros(7), np.deg2rad(turn) * np.eye(7)[joint], 50)
            assert _refuses(validate_straight_line, waypoints, 0.5) == (CONTINUOUS[joint] and abs(turn) > 180.0)


def _turns_ok(target, measured, delta, tolerance, max_turn) -> bool:
    for j in range(7):
        if CONTINUOUS[j]:
            turn = target[j] - measured[j]
        else:
            turn = _wrap180(target[j]) - _wrap180(measured[j])
        if abs(turn - delta[j]) > tolerance or (CONTINUOUS[j] and abs(turn) > max_turn):
            return False
    return True


def test_validate_turns_refuses_exactly_what_a_loop_over_joints_refuses():
    """A continuous joint's value counts literally (a whole turn more is another turn), a limited joint's
    modulo 360. Kills: continuous joints taken modulo 360, the max-turn cap dropped, the tolerance inverted."""
    rng = np.random.default_rng(4)
    tolerance, max_turn, outcomes = 1.0, 150.0, set()
    for case in range(CASES):
        measured = rng.uniform(0, 360, 7)
        delta = rng.uniform(-160, 160, 7)
        target = measured + delta + rng.uniform(-0.5, 0.5, 7)
        joint = int(rng.integers(7))
        target[joint] += rng.choice([0.0, 360.0, -360.0, 2.0])
        expected = _turns_ok(target, measured, delta, tolerance, max_turn)
        outcomes.add(expected)
        assert _refuses(validate_turns, target, measured, delta, tolerance, max_turn) == (not expected), case
    assert outcomes == {True, False}


def test_densify_keeps_every_waypoint_and_steps_at_most_step_with_the_fewest_rows():
    """Kills: a coarser or finer step, a dropped segment end, points off the segments."""
    rng = np.random.default_rng(5)
    for _ in range(100):
        waypoints = rng.uniform(-2, 2, (int(rng.integers(1, 6)), 7))
        step = rng.uniform(0.01, 0.5)
        dense = densify(waypoints, step)
        expected_rows, row = 1, 0
        for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
            n = max(1, math.ceil(max(abs(b - a)) / step))
            expected_rows += n
            for i in range(1, n + 1):
                np.testing.assert_allclose(dense[row + i], a + (b - a) * i / n, atol=1e-12)
                assert max(abs(dense[row + i] - dense[row + i - 1])) <= step + 1e-12
            row += n
        assert len(dense) == expected_rows
        np.testing.assert_array_equal(dense[0], waypoints[0])
    with pytest.raises(ValueError, match=r"`step_rad` must be > 0; got 0.0"):
        densify(np.zeros((2, 7)), 0.0)


def test_the_strictest_bounds_are_each_the_stricter_of_the_two():
    """Kills: max and min swapped for any bound, a talker of either side dropped, a margin taken from one side."""
    rng = np.random.default_rng(6)
    for _ in range(100):
        own, given = (Environment(table_z=rng.uniform(-0.1, 0.1), floor_z=rng.uniform(-1, -0.5),
                                  room_min=tuple(rng.uniform(-3, -1, 3)), room_max=tuple(rng.uniform(1, 3, 3)),
                                  talker=TALKERS[rng.integers(len(TALKERS))],
                                  workspace_radius=rng.uniform(0.5, 1.2)) for _ in range(2))
        merged = strictest_environments(own, given)
        talkers = []
        for talker in (given.talker, own.talker):
            if talker is not None and talker not in talkers:
                talkers.append(talker)
        assert [m.talker for m in merged] == (talkers or [None])
        for m in merged:
            assert m.table_z == max(own.table_z, given.table_z) and m.floor_z == max(own.floor_z, given.floor_z)
            assert m.workspace_radius == min(own.workspace_radius, given.workspace_radius)
            for i in range(3):
                assert m.room_min[i] == max(own.room_min[i], given.room_min[i])
                assert m.room_max[i] == min(own.room_max[i], given.room_max[i])
        mine, theirs = (Margins(**{f.name: rng.uniform(0, 0.3) for f in dataclasses.fields(Margins)}) for _ in range(2))
        stricter = strictest_margins(mine, theirs)
        for f in dataclasses.fields(Margins):
            assert getattr(stricter, f.name) == max(getattr(mine, f.name), getattr(theirs, f.name))
    assert strictest_environments(Environment(), None) == [Environment()]
    assert strictest_margins(Margins(), None) == Margins()
