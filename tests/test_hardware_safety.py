"""The real arm safe on every path, against the strict fake of kortex_api (tests/fake_kortex.py).

Over 350 lines because it walks every motion path of the real arm against the one strict fake with
shared fixtures; split by path, each file would rebuild them.

Continuous joints across 0/360 deg, our own action's END only, the same checks as the planner (and the
arm's ValidateWaypointList), Stop on every signal and exception (one subprocess for the signals), device
errors a user can act on, no public low-level client, and the fake's own strictness.
"""

import argparse
import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from armear_jax.arm.kinematics import build_arm, forward_kinematics
from armear_jax.arm.poses import named_pose
from armear_jax.arm import safety
from armear_jax.arm.safety import Environment, Margins, plan_trajectory, validate_turns
from hardware.kortex_arm import (MAX_TURN_DEG, KortexArm, KortexDeviceError, KortexError, KortexSettings,
                                 MotionAborted, MotionFailed, UnsafeMotionError, device_error, joint_targets_deg,
                                 part_targets_deg)
from tests import fake_kortex as fk
from tests.fake_kortex import FakeRobot, server_error

ROOT = Path(__file__).resolve().parents[1]
HOME_DEG = [0.0, 15.0, 180.0, 230.0, 0.0, 55.0, 90.0]


@pytest.fixture(scope="module")
def model():
    return build_arm()


@pytest.fixture(autouse=True)
def credentials_env(monkeypatch):
    monkeypatch.setenv("ARMEAR_KORTEX_USER", "admin")
    monkeypatch.setenv("ARMEAR_KORTEX_PASSWORD", "admin")


def _robot(monkeypatch, **kwargs) -> FakeRobot:
    return FakeRobot(**kwargs).install(monkeypatch)


def _to_face_detection(arm):
    return plan_trajectory(arm.joint_angles(), named_pose("face_detection"), 0.3)


# ----------------------------------------------------------------------------------- 1. continuous joints

QUICK = KortexSettings(check_step_deg=5.0, stop_grace_s=0.2)  # fewer collision checks on long sparse moves


@pytest.fixture
def turns_only(monkeypatch):
    """For tests of how joints are turned: skip the geometric checks (30 ms a pose; tested in section 3)."""
    monkeypatch.setattr(KortexArm, "_check_safety", lambda arm, goal, waypoints, environment=None, margins=None: None)


def _plan_joint(arm, joint, goal_deg, offset_deg=0.0):
    """Start (the measured angles, joint `joint` `offset_deg` further) and goal (home, joint `joint` at
    `goal_deg`), as two waypoints: the checks then walk the line every `check_step_deg`."""
    goal = named_pose("home")
    goal[joint] = np.deg2rad(goal_deg)
    start = arm.joint_angles() + np.eye(7)[joint] * np.deg2rad(offset_deg)
    times, waypoints = plan_trajectory(start, goal, 0.3)
    return times[[0, -1]], waypoints[[0, -1]]


@pytest.mark.parametrize("joint, start, goal, sent, turn", [
    (0, 350.0, 10.0, 370.0, 20.0),  # joint 1 up through 360
    (0, 10.0, 350.0, -10.0, -20.0),  # joint 1 down through 0
    (6, 355.0, 15.0, 375.0, 20.0),  # joint 7 up through 360
    (6, 5.0, 340.0, -20.0, -25.0),  # joint 7 down through 0
])
def test_a_move_across_zero_turns_a_continuous_joint_by_the_planned_change(monkeypatch, model, joint, start, goal,
                                                                           sent, turn):
    """The fake drives continuous joints to the literal value (as Kinova's simulation does): a goal sent
    modulo 360 would swing the joint the other way round."""
    q_deg = np.array(HOME_DEG)
    q_deg[joint] = start
    robot = _robot(monkeypatch, q_deg=q_deg)
    goal_q = named_pose("home")
    goal_q[joint] = np.deg2rad(goal)
    with KortexArm(model=model) as arm:
        arm.move(*plan_trajectory(arm.joint_angles(), goal_q, 0.3))
        q_end = arm.joint_angles_deg()
    assert robot.sent()[joint] == pytest.approx(sent)
    np.testing.assert_allclose(robot.travel[-1], np.eye(7)[joint] * turn, atol=1e-9)  # the planned change, no swing
    assert q_end[joint] == pytest.approx(goal % 360.0) and "Stop" not in robot.names()


@pytest.mark.parametrize("firmware", ["relative", "short"])
@pytest.mark.parametrize("joint, start, goal, sent, turn", [
    (0, 170.0, 190.0, [190.0], 20.0),  # ros_kortex #196: across the library's +-180, not back through 0
    (0, 190.0, 170.0, [170.0], -20.0),
    (2, 100.0, 270.0, [185.0, 270.0], 170.0),  # ~170 deg across +-180: two parts of 85
    (0, 350.0, 160.0, [435.0, 160.0], 170.0),  # ~170 deg across 0/360: part 1 sent past 360
    (6, 10.0, 190.0, [-80.0, 190.0], -180.0),  # exactly 180 (the planner's short way is -180)
])
def test_a_long_turn_is_split_so_no_command_turns_a_joint_near_180(monkeypatch, model, turns_only, firmware, joint,
                                                                   start, goal, sent, turn):
    """Each part is sent as measured + its planned change, at most 150 deg, so a firmware taking the short way
    and one turning by the value sent minus the measured angle both turn the joint as planned; the parts add
    up to the planned turn. (A firmware holding a multi-turn position, as Kinova's simulation does, would turn
    the part after a crossing of 0/360 the other way: the monitor stops it, see the hidden-turn test.)"""
    q_deg = np.array(HOME_DEG)
    q_deg[joint] = start
    robot = _robot(monkeypatch, q_deg=q_deg, firmware=firmware)
    with KortexArm(model=model, settings=QUICK) as arm:
        times, waypoints = _plan_joint(arm, joint, goal)
        predicted = part_targets_deg(arm.joint_angles_deg(), waypoints[-1] - waypoints[0], waypoints[-1],
                                     arm.parts_for(waypoints[-1] - waypoints[0]))
        arm.move(times, waypoints)
        q_end = arm.joint_angles_deg()
    sent_now = np.array([robot.sent(k) for k in range(len(robot.actions))])
    np.testing.assert_allclose(sent_now[:, joint], sent, atol=1e-9)
    np.testing.assert_allclose(sent_now, predicted, atol=1e-9)  # what the dry run shows
    np.testing.assert_allclose(np.sum(robot.travel, axis=0), np.eye(7)[joint] * turn, atol=1e-9)
    assert all(abs(t[joint]) <= MAX_TURN_DEG for t in robot.travel) and q_end[joint] == pytest.approx(goal % 360)
    assert robot.executed() == len(sent) and "Stop" not in robot.names()


def test_a_turn_of_almost_180_plus_the_start_offset_goes_the_planned_way_on_a_short_way_firmware(monkeypatch, model,
                                                                                                 turns_only):
    """The plan starts 0.9 deg past the measured joint 1 and turns it +179.1 deg: sent as one command, the
    turn from the measured angle would be 180.0 deg, which a short-way firmware takes as -180."""
    robot = _robot(monkeypatch, q_deg=[10.0, *HOME_DEG[1:]], firmware="short")
    with KortexArm(model=model, settings=QUICK) as arm:
        arm.move(*_plan_joint(arm, 0, 190.0, offset_deg=0.9))
    assert robot.executed() == 2 and "Stop" not in robot.names()
    np.testing.assert_allclose(np.sum(robot.travel, axis=0)[0], 180.0, atol=1e-9)  # 179.1 + the 0.9 offset
    assert all(t[0] > 0 for t in robot.travel)


def test_a_sent_goal_must_differ_from_the_latest_measured_angle_by_the_planned_change():
    measured = np.array([350.0, 15.0, 180.0, 230.0, 0.0, 55.0, 90.0])
    delta = np.deg2rad([20.0, 0, 0, -10.0, 0, 0, 0])
    goal = np.deg2rad(measured - [360, 0, 0, 360, 0, 0, 0]) + delta  # the library's angles: -10 -> +10, -130 -> -140
    target = joint_targets_deg(measured, delta, goal)
    np.testing.assert_allclose(target, [370.0, 15.0, 180.0, 220.0, 0.0, 55.0, 90.0], atol=1e-9)
    validate_turns(target, measured, np.rad2deg(delta), 1.0, 150.0)  # passes
    modulo = np.mod(target, 360.0)  # joint 1 sent as 10: a -340 deg turn for an arm that takes the literal value
    with pytest.raises(ValueError, match=r"joint 1 would be sent 10.00 deg from a measured 350.00 deg, a turn of "
                                         r"-340.00 deg where the plan turns it \+20.00 deg"):
        validate_turns(modulo, measured, np.rad2deg(delta), 1.0, 150.0)
    moved = measured + [0, 0, 0, 0, 0, 2.0, 0]  # joint 6 moved 2 deg after the target was built
    with pytest.raises(ValueError, match=r"joint 6 would be sent 55.00 deg from a measured 57.00 deg.*"
                                         r"did the arm move since the checks"):
        validate_turns(target, moved, np.rad2deg(delta), 1.0, 150.0)
    far = np.deg2rad([151.0, 0, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match=r"joint 1 would be sent 501.00 deg from a measured 350.00 deg, a turn of "
                                         r"\+151.00 deg: one command turns a continuous joint at most 150.0 deg"):
        validate_turns(joint_targets_deg(measured, far, np.deg2rad(measured) + far), measured,
                       151.0 * np.eye(7)[0], 1.0, 150.0)


def test_the_angles_are_read_again_just_before_sending(monkeypatch, model):
    """The target was built and validated from an earlier reading; if the arm moved meanwhile, nothing is sent."""
    robot = _robot(monkeypatch)
    robot.on_validate = lambda: setattr(robot, "position", robot.position + [0, 0, 0, 0, 0, 2.0, 0])
    with KortexArm(model=model) as arm:
        with pytest.raises(ValueError, match=r"refused, nothing sent: joint 6 would be sent 80.00 deg from a measured "
                                             r"57.00 deg, a turn of \+23.00 deg where the plan turns it \+25.00 deg"):
            arm.move(*_to_face_detection(arm))
    assert robot.executed() == 0 and robot.names()[-4:-2] == ["ValidateWaypointList", "GetMeasuredJointAngles"]


def test_a_reading_that_crossed_0_360_before_sending_is_sent_from_there_and_validated_again(monkeypatch, model):
    robot = _robot(monkeypatch, q_deg=[359.95, *HOME_DEG[1:]])
    robot.on_validate = lambda: robot.validated[1:] or setattr(robot, "q_deg", robot.q_deg + np.eye(7)[0] * 0.1)
    with KortexArm(model=model) as arm:
        arm.move(*_to_face_detection(arm))
    assert len(robot.validated) == 2 and robot.actions == [robot.validated[1]]
    assert [robot.sent(0)[0], list(robot.validated[0].waypoints[0].angular_waypoint.angles)[0]] == [0.0, 360.0]
    assert abs(robot.travel[0][0]) < 0.1 and "Stop" not in robot.names()


@pytest.mark.parametrize("fake, turned", [
    (dict(turns={0: 1}), r"-\d+\.\d"),  # reported 350, physically 710: the literal 370 swings it -340 deg
    (dict(turns={0: -1}), r"\+\d+\.\d"),  # reported 350, physically -10: the literal 370 turns it +380 deg
    (dict(firmware="modulo"), r"-\d+\.\d"),  # a firmware taking 370 as 10 within the turn: -340 deg
])
def test_a_joint_going_the_other_way_round_is_stopped_within_degrees(monkeypatch, model, fake, turned):
    """The library cannot see a continuous joint's turn count (the arm reports angles modulo 360); the monitor
    sees joint 1 leave its planned 0..+20 deg range and stops the arm."""
    q_deg = np.array(HOME_DEG)
    q_deg[0] = 350.0
    robot = _robot(monkeypatch, q_deg=q_deg, steps=40, delay_s=0.02, **fake)
    goal = named_pose("home")
    goal[0] = np.deg2rad(10.0)
    with pytest.raises(MotionFailed, match=rf"joint 1 turned {turned} deg where the plan turns it \+20.0 deg "
                                           r"\(tolerance 3.0 deg\).*Base.Stop\(\) was sent"):
        with KortexArm(model=model, settings=QUICK) as arm:
            arm.move(*plan_trajectory(arm.joint_angles(), goal, 0.3))
    robot.join()
    assert 3.0 < abs(robot.travel[-1][0]) < 120.0  # stopped early in the wrong swing, not 340 deg later
    assert robot.names().index("ExecuteWaypointTrajectory") < robot.names().index("Stop")


def test_a_later_part_refused_by_the_arm_stops_between_parts(monkeypatch, model, turns_only):
    robot = _robot(monkeypatch, q_deg=[5.0, *HOME_DEG[1:]])
    error = dict(error_type=11, index=0, error_value=175.0, min_value=0.0, max_value=170.0, message="zone")
    robot.on_execute = lambda: robot.validation_errors.append(error)
    with pytest.raises(MotionFailed, match=r"part 2 of 2: refused after 1 of 2 parts were executed: refused, nothing "
                                           r"sent: the arm's ValidateWaypointList rejects the move.*Base.Stop"):
        with KortexArm(model=model, settings=QUICK) as arm:
            arm.move(*_plan_joint(arm, 0, 175.0))
    assert robot.executed() == 1 and robot.q_deg[0] == pytest.approx(90.0)


# ----------------------------------------------------------------------------------- 2. action bookkeeping


def test_other_sessions_notifications_do_not_end_our_move(monkeypatch, model):
    """A stale END at subscription, another session's END before ours starts, and another session's END and
    ABORT of the same action type in the middle of our motion: the move returns after *our* END."""
    robot = _robot(monkeypatch, others=True, steps=10, delay_s=0.01)
    with KortexArm(model=model) as arm:
        arm.move(*_to_face_detection(arm))
        at_return = robot.position.copy()
    foreign = [n for n in robot.notifications if n.handle.identifier != 10001]
    ours = fk.ACTION_TYPES["EXECUTE_WAYPOINT_LIST"]
    assert len(foreign) == 4 and {n.handle.action_type for n in foreign[1:]} == {ours}
    timeline = robot.timeline
    ours_started = timeline.index("ACTION_START:10001")
    assert ours_started < timeline.index(f"ACTION_END:{fk.OTHER_SESSION_ACTION}", ours_started)  # during our motion
    np.testing.assert_allclose(np.mod(at_return, 360.0), [0, 15, 180, 230, 0, 80, 90], atol=1e-9)
    assert "Stop" not in robot.names()


def test_another_action_starting_during_our_move_stops_the_arm(monkeypatch, model):
    robot = _robot(monkeypatch, behaviour="silent")
    joint_speeds = fk.ACTION_TYPES["SEND_JOINT_SPEEDS"]
    robot.on_execute = lambda: threading.Timer(0.05, robot.publish, (fk.ACTION_EVENTS["ACTION_START"], 777,
                                                                     joint_speeds)).start()
    with pytest.raises(MotionFailed, match=r"another action \(SEND_JOINT_SPEEDS #777\) started during our move.*"
                                           r"Base.Stop\(\) was sent"):
        with KortexArm(model=model, settings=QUICK) as arm:
            arm.move(*_to_face_detection(arm))
    assert robot.names().index("ExecuteWaypointTrajectory") < robot.names().index("Stop")


WAYPOINTS = "EXECUTE_WAYPOINT_LIST"


def _drift_back(robot):
    robot.position = robot.position - [0, 0, 0, 0, 0, 10.0, 0]  # joint 6 against the plan: off track at once


@pytest.mark.parametrize("before_start, on_execute, error, match", [
    ([("ACTION_START", 777, "SEND_JOINT_SPEEDS")], None, MotionFailed, r"another action \(SEND_JOINT_SPEEDS #777\)"),
    ([("ACTION_ABORT", 4243, WAYPOINTS)], None, MotionAborted, r"ACTION_ABORT, SUB_ERROR_NONE = 0"),
    ([("ACTION_START", 4244, WAYPOINTS), ("ACTION_END", 4244, WAYPOINTS)], None, MotionFailed,
     r"reported ACTION_END but joint 6 is 25.00 deg from the planned goal"),  # another list taken for ours
    ([], _drift_back, MotionFailed, r"joint 6 turned -10.0 deg where the plan turns it \+25.0 deg"),
])
def test_our_action_starting_after_a_stop_is_stopped_again(monkeypatch, model, before_start, on_execute, error, match):
    """Something ends the move before our ACTION_START (which the fake sends 0.15 s late): the Stop then comes
    before our action starts, and a Stop before ACTION_START does not stop it; the start is caught and stopped."""
    robot = _robot(monkeypatch, before_start=before_start, start_delay_s=0.15, steps=20, delay_s=0.02)
    robot.on_execute = on_execute and (lambda: on_execute(robot))
    with pytest.raises(error, match=match + r".*Base.Stop\(\) was sent \(again: an action of ours started after "
                                            r"the Stop\)"):
        with KortexArm(model=model, settings=KortexSettings(stop_grace_s=0.4)) as arm:
            arm.move(*_to_face_detection(arm))
    robot.join()
    after_start = robot.timeline[robot.timeline.index("ACTION_START:10001"):]
    assert robot.timeline.index("Stop") < robot.timeline.index("ACTION_START:10001")
    assert after_start.count("Stop") == 2  # stopped again, then once more on leaving the session
    assert abs(robot.travel[-1][5]) < 20.0  # halted, not run to the end unwatched


@pytest.mark.parametrize("validation, refusal", [("check", "ACTION_PREPROCESS_ABORT"), ("missing", "ACTION_ABORT")])
def test_an_abort_before_our_start_is_our_action_refused(monkeypatch, model, validation, refusal):
    robot = _robot(monkeypatch, behaviour="refuse", validation=validation,
                   abort_details=fk.SUB["CONTROL_WRONG_STARTING_POINT"])
    with pytest.raises(MotionAborted, match=r"ACTION_ABORT, CONTROL_WRONG_STARTING_POINT = 69: The arm moved between "
                                            r"planning and execution"):
        with KortexArm(model=model, settings=KortexSettings(timeout_factor=0.0, timeout_margin_s=2.0,
                                                            stop_grace_s=0.1)) as arm:
            arm.move(*_to_face_detection(arm))
    assert robot.timeline.count(f"{refusal}:10001") == 1 and "ACTION_START:10001" not in robot.timeline


def test_a_missed_goal_is_an_error_and_stops(monkeypatch, model):
    robot = _robot(monkeypatch, behaviour="short")  # ACTION_END with the joints 10 % short
    with pytest.raises(MotionFailed, match=r"reported ACTION_END but joint 6 is 2.50 deg from the planned goal "
                                           r"\(tolerance 1.0 deg\); Base.Stop\(\) was sent.*re-plan from there"):
        with KortexArm(model=model, settings=QUICK) as arm:
            arm.move(*_to_face_detection(arm))
    names = robot.names()
    assert names.index("ExecuteWaypointTrajectory") < names.index("Stop") < names.index("CloseSession")


def test_a_joint_reading_that_hangs_stops_the_arm(monkeypatch, model):
    """The monitor's first reading (the fourth) hangs 5 s: it times out after read_timeout_s and the arm stops."""
    robot = _robot(monkeypatch, behaviour="silent", delays={"GetMeasuredJointAngles": [0, 0, 0, 5.0]})
    settings = KortexSettings(read_timeout_s=0.2, timeout_factor=0.0, timeout_margin_s=3.0, stop_grace_s=0.1)
    started = time.monotonic()
    with pytest.raises(MotionFailed, match=r"move failed: reading the joint angles \(GetMeasuredJointAngles, 0.2 s "
                                           r"timeout\): no answer from the arm.*Base.Stop\(\) was sent"):
        with KortexArm(model=model, settings=settings) as arm:
            arm.move(*_to_face_detection(arm))
    # well under the 5 s hang (an unenforced timeout waits it out); the margin is the planning's first compile
    assert time.monotonic() - started < 4.0
    assert robot.names().index("ExecuteWaypointTrajectory") < robot.names().index("Stop")


@pytest.mark.parametrize("kwargs, match", [
    (dict(track_tolerance_deg=0.0), r"track_tolerance_deg must be in \(0.0, 10.0\]; got 0.0"),
    (dict(track_tolerance_deg=float("nan")), r"track_tolerance_deg must be a finite number; got nan"),
    (dict(turn_tolerance_deg=30.0), r"turn_tolerance_deg must be in \(0.0, 5.0\]; got 30.0"),
    (dict(max_speed_fraction=1.5), r"max_speed_fraction must be in \(0.0, 1.0\]; got 1.5"),
    (dict(max_turn_deg=180.0), r"max_turn_deg must be in \[10.0, 170.0\]; got 180.0"),
    (dict(read_timeout_s=0.0), r"read_timeout_s must be in \(0.0, 10.0\]; got 0.0"),
    (dict(stop_grace_s=-1.0), r"stop_grace_s must be in \(0.0, 10.0\]; got -1.0"),
    (dict(stop_attempts=True), r"stop_attempts must be a finite integer; got True"),
    (dict(goal_tolerance_deg=2.0), r"goal_tolerance_deg \(2.0\) must not exceed start_tolerance_deg \(1.0\)"),
    (dict(session_inactivity_timeout_ms=1000), r"connection_inactivity_timeout_ms \(2000\) must not exceed "
                                               r"session_inactivity_timeout_ms \(1000\)"),
    (dict(constraint="fast"), r"constraint must be 'duration' or 'speed'; got 'fast'"),
])
def test_every_safety_setting_is_checked(kwargs, match):
    with pytest.raises(ValueError, match=r"KortexSettings\." + match):
        KortexSettings(**kwargs)


# ----------------------------------------------------------------------------------- 3. one check, the same everywhere


def test_the_arm_checks_with_the_planners_environment_and_margins_never_weaker(monkeypatch, model):
    robot = _robot(monkeypatch)
    middle = named_pose("home") + np.deg2rad([0, 0, 0, 0, 0, 12.5, 0])
    tool = np.asarray(forward_kinematics(model, jnp.asarray(middle, model.chain.body_pos.dtype)).end_effector_position)
    face = tuple((tool + [0.0, 0.0, 0.15]).tolist())
    with KortexArm(model=model) as arm:
        times, waypoints = _to_face_detection(arm)
        with pytest.raises(UnsafeMotionError, match="from the talker's face"):
            arm.move(times, waypoints, environment=Environment(talker=face))
        with pytest.raises(UnsafeMotionError, match="above the table"):
            arm.move(times, waypoints, margins=Margins(table=0.5))
    with KortexArm(model=model, environment=Environment(talker=face)) as arm:  # a weaker caller cannot loosen it
        with pytest.raises(UnsafeMotionError, match="from the talker's face"):
            arm.move(times, waypoints, environment=Environment(), margins=Margins(standoff=0.0))
    assert robot.motion_calls() == [] and "ValidateWaypointList" not in robot.names()


MOVE_CHECKS = ("validate_trajectory", "validate_start", "validate_straight_line", "check_pose", "check_trajectory",
               "validate_turns")


class Refused(Exception):
    pass


@pytest.mark.parametrize("check", MOVE_CHECKS)
def test_a_move_cannot_reach_the_arm_without_each_safety_check(monkeypatch, model, check):
    """Each `armear_jax.arm.safety` check `move` relies on, made to refuse: the move raises that refusal and
    nothing is sent. Kills the mutant that drops any one of these calls from the motion path."""
    robot = _robot(monkeypatch)

    def refuse(*args, **kwargs):
        raise Refused(check)

    monkeypatch.setattr(f"hardware.kortex.motion.{check}", refuse)
    with KortexArm(model=model) as arm:
        times, waypoints = _to_face_detection(arm)
        with pytest.raises(Refused, match=check):
            arm.move(times, waypoints)
    assert "ExecuteWaypointTrajectory" not in robot.names() and "ExecuteAction" not in robot.names()


def test_every_part_of_a_split_move_is_checked_before_it_is_sent(monkeypatch, model, turns_only):
    """A 170 deg turn of joint 3 goes as two commands: each is preceded by its own start and turn checks, on
    angles read after the previous part arrived."""
    calls = []
    for name in ("validate_start", "validate_turns"):
        def spy(*args, _name=name, **kwargs):
            calls.append(_name)
            return getattr(safety, _name)(*args, **kwargs)
        monkeypatch.setattr(f"hardware.kortex.motion.{name}", spy)
    q_deg = np.array(HOME_DEG)
    q_deg[2] = 100.0
    robot = _robot(monkeypatch, q_deg=q_deg)
    robot.on_execute = lambda: calls.append("execute")
    with KortexArm(model=model, settings=QUICK) as arm:
        arm.move(*_plan_joint(arm, 2, 270.0))
    assert calls == ["validate_start", "validate_turns", "execute", "validate_start", "validate_turns", "execute"]


def test_the_pipeline_hands_its_environment_and_margins_to_the_arm(model):
    from armear_jax import pipeline as P

    class Spy:
        def __init__(self):
            self.q, self.calls = named_pose("home"), []

        def joint_angles(self):
            return self.q

        def move(self, times, waypoints, environment=None, margins=None):
            self.calls.append((environment, margins))

    config = P.PipelineConfig(margins=Margins(standoff=0.3))
    environment = Environment(talker=(1.5, 0.0, 0.9))
    spy = Spy()
    assert P._move(spy, model, named_pose("face_detection"), config, environment)[0] == ""
    assert spy.calls == [(environment, config.margins)]


def test_the_arms_validate_waypoint_list_refuses_before_anything_is_sent(monkeypatch, model, caplog):
    robot = _robot(monkeypatch)
    robot.validation_errors = [dict(error_type=5, index=5, error_value=90.0, min_value=0.0, max_value=40.0,
                                    message="joint speed above its limit")]
    with KortexArm(model=model) as arm:
        with pytest.raises(UnsafeMotionError, match=r"refused, nothing sent: the arm's ValidateWaypointList rejects "
                                                    r"the move: TRAJECTORY_ERROR_TYPE_INVALID_JOINT_SPEED at joint 6: "
                                                    r"90 \(allowed 0 to 40\): joint speed above its limit"):
            arm.move(*_to_face_detection(arm))
        assert robot.motion_calls() == []
        robot.validation_errors = []
        times, waypoints = _to_face_detection(arm)
        arm.move(times, waypoints)
    assert robot.actions == [robot.validated[-1]]  # what was validated is what was executed
    caplog.set_level(logging.WARNING)
    for offered in ("missing", "unsupported"):  # an older API or firmware: a reach action, our checks alone, said once
        robot = _robot(monkeypatch, validation=offered)
        with KortexArm(model=model) as arm:
            arm.move(*_to_face_detection(arm))
        assert robot.names().count("ExecuteAction") == 1 and "ExecuteWaypointTrajectory" not in robot.names()
    assert "no ValidateWaypointList or ExecuteWaypointTrajectory" in caplog.text
    assert "does not offer ValidateWaypointList" in caplog.text


# ----------------------------------------------------------------------------------- 4. every way out stops the arm

CHILD = r"""
import json, signal, sys, time
from armear_jax.arm.kinematics import build_arm
from armear_jax.arm.poses import named_pose
from armear_jax.arm.safety import plan_trajectory
from hardware.kortex_arm import Credentials, KortexArm, KortexSettings
from tests.fake_kortex import FakeRobot

def say(*words):
    print(*words, flush=True)

model = build_arm()
for case in sys.argv[1:]:
    robot = FakeRobot(behaviour="silent", stop_delay_s=0.3 if case == "SIGINT-twice" else 0.0)
    robot.on_execute = lambda: say("MOVING", case)
    robot.on_stop = lambda: say("STOPPING", case)
    outcome = "no exception"
    try:
        with KortexArm(model=model, credentials=Credentials("admin", "admin"), api=robot.api(),
                       settings=KortexSettings(timeout_margin_s=60.0, stop_retry_s=0.01, stop_grace_s=0.1,
                                               read_timeout_s=5.0)) as arm:  # a busy machine: no watcher Stop
            if case == "SIGTERM-idle":
                say("IDLE", case)
                time.sleep(60)
            else:
                arm.move(*plan_trajectory(arm.joint_angles(), named_pose("face_detection"), 0.3))
    except BaseException as error:
        outcome = f"{type(error).__name__}: {error}"
    say("DONE", json.dumps({"case": case, "outcome": outcome, "calls": robot.names(),
                            "session_open": robot.session_open,
                            "sigterm": signal.getsignal(signal.SIGTERM) == signal.SIG_DFL}))
"""
SIGNALS = {"SIGINT-twice": signal.SIGINT, "SIGTERM": signal.SIGTERM, "SIGHUP": signal.SIGHUP,
           "SIGTERM-idle": signal.SIGTERM}


def test_every_signal_stops_the_arm_and_closes_the_session():
    """One child process, four cases in turn: a move interrupted by Ctrl-C (again while Stop is under way),
    by SIGTERM, by SIGHUP, and SIGTERM while connected but still."""
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    child = subprocess.Popen([sys.executable, "-c", CHILD, *SIGNALS], cwd=ROOT, env=env, text=True,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    timer = threading.Timer(240.0, child.kill)
    timer.start()
    results, second_sent = {}, False
    try:
        for line in child.stdout:
            word, _, rest = line.strip().partition(" ")
            if word in ("MOVING", "IDLE"):
                time.sleep(0.3)  # let the child reach its wait
                child.send_signal(SIGNALS[rest])
            elif word == "STOPPING" and rest == "SIGINT-twice" and not second_sent:
                child.send_signal(signal.SIGINT)  # while Base.Stop() is under way
                second_sent = True
            elif word == "DONE":
                result = json.loads(rest)
                results[result["case"]] = result
        child.wait(30)
    finally:
        timer.cancel()
    assert child.returncode == 0, child.stderr.read()[-3000:]
    assert set(results) == set(SIGNALS) and second_sent
    for case, result in results.items():
        calls = result["calls"]
        assert "Stop" in calls and calls[-2:] == ["CloseSession", "disconnect"], (case, calls)
        assert not result["session_open"] and result["sigterm"], case  # the handler is given back on close
        if case != "SIGTERM-idle":
            assert calls.index("ExecuteWaypointTrajectory") < calls.index("Stop"), (case, calls)
    expected = {"SIGINT-twice": "MotionInterrupted: move interrupted by Ctrl-C; Base.Stop() was sent",
                "SIGTERM": "MotionInterrupted: move interrupted by SIGTERM; Base.Stop() was sent",
                "SIGHUP": "MotionInterrupted: move interrupted by SIGHUP; Base.Stop() was sent",
                "SIGTERM-idle": "SignalInterrupt: SIGTERM received"}
    # On a busy machine the fake's ABORT (after our Stop) can be read before the interrupt is classified; the
    # arm was stopped and the session closed either way (asserted above), so that outcome is accepted too.
    raced = "MotionAborted: the controller aborted the move (ACTION_ABORT, CONTROL_MANUAL_STOP"
    for case, outcome in expected.items():
        got = results[case]["outcome"]
        assert got.startswith(outcome) or (case != "SIGTERM-idle" and got.startswith(raced)), got


def test_any_exception_stops_the_arm_retries_stop_and_closes(monkeypatch, model):
    robot = _robot(monkeypatch)
    with pytest.raises(RuntimeError, match="boom"), KortexArm(model=model):
        raise RuntimeError("boom")
    assert robot.names()[-3:] == ["Stop", "CloseSession", "disconnect"]  # the arm not moving: Stop refused, fine
    failure = server_error("METHOD_TIMEOUT", "no answer")  # the fourth reading (the monitor's) fails mid-move
    robot = _robot(monkeypatch, behaviour="silent", fail={"GetMeasuredJointAngles": [None, None, None, failure],
                                                           "Stop": [server_error("METHOD_FAILED", "busy"), None]})
    with pytest.raises(MotionFailed, match=r"move failed: reading the joint angles \(GetMeasuredJointAngles, 0.5 s "
                                           r"timeout\): .*METHOD_TIMEOUT.*; Base.Stop\(\) was sent \(attempt 2\)"):
        with KortexArm(model=model, settings=KortexSettings(stop_retry_s=0.01, stop_grace_s=0.1)) as arm:
            arm.move(*_to_face_detection(arm))
    assert robot.names().count("Stop") >= 2 and not robot.session_open


# ----------------------------------------------------------------------------------- 5. errors a user can act on


def test_kortex_errors_become_errors_with_the_code_and_a_sentence():
    server = server_error("ROBOT_IN_EMERGENCY_STOP", "Robot in emergency stop state")
    assert not isinstance(server, RuntimeError)  # the real KServerException is not one: hence the wrapping
    assert str(server) == ("Server error name=ERROR_DEVICE, sub name=ROBOT_IN_EMERGENCY_STOP => "
                           "Robot in emergency stop state \n")
    error = device_error("reading the joint angles", server)
    assert isinstance(error, KortexDeviceError) and isinstance(error, KortexError)
    assert (error.code, error.sub_code, error.sub_name) == (3, 25, "ROBOT_IN_EMERGENCY_STOP")
    assert str(error) == ("reading the joint angles: the arm refused it with ERROR_DEVICE/ROBOT_IN_EMERGENCY_STOP "
                          "(code 3, sub-code 25): Robot in emergency stop state. The emergency stop is engaged: make "
                          "the cell safe, release the e-stop, then clear the faults (--clear-faults).")
    client = fk.KClientException(fk.SUB["INVALID_SESSION"], "session expired")  # no getters, only `error`
    assert str(client) == "Clientside error encountered: Type: ERROR_PROTOCOL_CLIENT -> SUB_NAME: INVALID_SESSION -> " \
                          "session expired"
    assert "the Kortex client failed with ERROR_PROTOCOL_CLIENT/INVALID_SESSION (code 2, sub-code 12): session " \
           "expired. The session is no longer valid" in str(device_error("ExecuteAction", client))
    assert "no answer from the arm" in str(device_error("Stop", TimeoutError()))


def _cli(module, argv) -> int:
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    return module.run(parser.parse_args(argv))


def test_no_traceback_from_any_cli_on_a_device_error(monkeypatch, tmp_path, capsys):
    from hardware.cli import deploy, record
    from hardware.cli import run as run_cli
    from tests.fake_sounddevice import FakeSoundDevice

    monkeypatch.setitem(sys.modules, "sounddevice", FakeSoundDevice(np.zeros((4800, 16))))
    e_stop = server_error("ROBOT_IN_EMERGENCY_STOP", "Robot in emergency stop state")
    _robot(monkeypatch, fail={"GetMeasuredJointAngles": e_stop})
    pose = tmp_path / "pose.json"
    pose.write_text(json.dumps({"q_deg": [0, 15, 180, -130, 0, 80, 90]}))
    assert _cli(deploy, [str(pose), "--out", str(tmp_path)]) == 1
    assert _cli(record, ["--from-arm", "--seconds", "0.1", "--out", str(tmp_path / "t.wav")]) == 1
    assert _cli(run_cli, ["--backend", "real", "--no-asr", "--out", str(tmp_path)]) == 1
    robot = _robot(monkeypatch, fail={"ClearFaults": server_error("ROBOT_IN_FAULT", "actuator 4 in fault")})
    monkeypatch.setattr("builtins.input", lambda prompt: "CLEAR")
    assert _cli(deploy, [str(pose), "--out", str(tmp_path), "--execute", "--yes", "--clear-faults"]) == 1
    out = capsys.readouterr()
    assert out.out.count("ROBOT_IN_EMERGENCY_STOP (code 3, sub-code 25): Robot in emergency stop state. The "
                         "emergency stop is engaged") == 3
    assert "ClearFaults: the arm refused it with ERROR_DEVICE/ROBOT_IN_FAULT" in out.out
    assert "Traceback" not in out.out + out.err and robot.motion_calls() == ["ClearFaults", "Stop"]


def test_ctrl_c_in_record_from_arm_is_a_clean_exit_130(monkeypatch, tmp_path, capsys):
    from hardware.cli import record
    from tests.fake_sounddevice import FakeSoundDevice

    monkeypatch.setitem(sys.modules, "sounddevice", FakeSoundDevice(np.zeros((4800, 16))))
    robot = _robot(monkeypatch, fail={"GetMeasuredJointAngles": KeyboardInterrupt()})
    assert _cli(record, ["--from-arm", "--seconds", "0.1", "--out", str(tmp_path / "t.wav")]) == 130
    out = capsys.readouterr()
    assert "armear record: interrupted by Ctrl-C; nothing written" in out.out and "Traceback" not in out.out + out.err
    assert robot.names()[-3:] == ["Stop", "CloseSession", "disconnect"] and not (tmp_path / "t.wav").exists()


# ----------------------------------------------------------------------------------- 6. no bypass


def test_the_low_level_client_stays_private(monkeypatch, model):
    robot = _robot(monkeypatch)
    with KortexArm(model=model) as arm:
        modules = robot.modules()
        private = (modules["kortex_api.RouterClient"].RouterClient,
                   modules["kortex_api.autogen.client_stubs.BaseClientRpc"].BaseClient,
                   modules["kortex_api.TCPTransport"].TCPTransport, modules["kortex_api.SessionManager"].SessionManager)
        exposed = {name: type(getattr(arm, name)).__name__ for name in dir(arm) if not name.startswith("_")}
        assert not any(type_name in {t.__name__ for t in private} for type_name in exposed.values()), exposed
        assert not hasattr(arm, "router") and not hasattr(arm, "base")
        color, depth, units = arm.vision_intrinsics()  # what the router was public for
    assert (color.width, depth.width, units) == (640, 480, 0.001)


# ----------------------------------------------------------------------------------- 7. the fake itself


def test_the_fake_is_as_strict_as_the_real_api():
    m = FakeRobot().modules()
    base_pb2, device_pb2 = m["kortex_api.autogen.messages.Base_pb2"], m["kortex_api.autogen.messages.DeviceConfig_pb2"]
    assert (device_pb2.VISION, device_pb2.GRIPPER) == (2, 6)  # Common.DeviceTypes
    assert (base_pb2.ACTION_END, base_pb2.ACTION_ABORT, base_pb2.ACTION_START, base_pb2.REACH_JOINT_ANGLES) == (1, 2, 4, 7)
    assert base_pb2.ActionEvent.Name(0) == "UNSPECIFIED_ACTION_EVENT"
    with pytest.raises(ValueError, match="no name defined for value 99"):
        base_pb2.ActionEvent.Name(99)
    action = base_pb2.Action()
    angle = action.reach_joint_angles.joint_angles.joint_angles.add()
    with pytest.raises(TypeError, match="has type str"):
        angle.value = "10"
    with pytest.raises(TypeError, match="has type float"):
        angle.joint_identifier = 1.5
    with pytest.raises(AttributeError, match="Assignment not allowed to field"):
        action.reach_joint_angles = base_pb2.Action().reach_joint_angles
    with pytest.raises(AttributeError, match='no field "speed"'):
        action.speed = 1.0
    base = m["kortex_api.autogen.client_stubs.BaseClientRpc"].BaseClient(None)
    with pytest.raises(TypeError, match="ExecuteAction expects a Action; got JointAngles"):
        base.ExecuteAction(base_pb2.JointAngles())
    assert not issubclass(fk.KServerException, RuntimeError) and issubclass(fk.KServerException, fk.KException)
    with pytest.raises(fk.KServerException, match="ROBOT_NOT_MOVING"):  # a Stop with nothing moving
        base.Stop()


@pytest.mark.parametrize("firmware, turns", [("literal", (20.0, -20.0, -340.0)), ("relative", (20.0, 340.0, -340.0)),
                                             ("short", (20.0, -20.0, 20.0)), ("modulo", (-340.0, 340.0, -340.0))])
def test_the_fakes_firmwares_turn_continuous_joints_as_documented(firmware, turns):
    """From 350: sent 370, then 350, then 10 (the measured angle after each is the physical one modulo 360)."""
    robot = FakeRobot(q_deg=[350, 15, 180, 230, 0, 55, 90], firmware=firmware)
    base = robot.modules()["kortex_api.autogen.client_stubs.BaseClientRpc"].BaseClient(None)
    for value, turn in zip((370.0, 350.0, 10.0), turns, strict=True):
        waypoints = fk.WaypointList()
        angles = [value if i == 0 else float(v) for i, v in enumerate(robot.q_deg)]
        waypoints.waypoints.add().angular_waypoint.CopyFrom(fk.AngularWaypoint(duration=1.0))
        waypoints.waypoints[0].angular_waypoint.angles.extend(angles)
        base.ExecuteWaypointTrajectory(waypoints)
        robot.join()
        assert robot.travel[-1][0] == pytest.approx(turn), (firmware, value)
        assert robot.q_deg[0] == pytest.approx(np.mod(350.0 + sum(turns[:len(robot.travel)]), 360.0))


def test_the_fake_drives_continuous_joints_to_the_literal_target():
    robot = FakeRobot(q_deg=[350, 15, 180, 230, 0, 55, 90])
    base = robot.modules()["kortex_api.autogen.client_stubs.BaseClientRpc"].BaseClient(None)
    for value, turn in ((370.0, 20.0), (350.0, -20.0), (10.0, -340.0)):
        action = fk.Action()
        for i, v in enumerate(np.mod(robot.q_deg, 360.0)):
            action.reach_joint_angles.joint_angles.joint_angles.add(joint_identifier=i, value=value if i == 0 else v)
        action.reach_joint_angles.constraint.type, action.reach_joint_angles.constraint.value = 1, 1.0
        base.ExecuteAction(action)
        robot.join()
        assert robot.travel[-1][0] == pytest.approx(turn)
