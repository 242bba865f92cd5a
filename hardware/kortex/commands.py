"""What is sent for one part of a move: the joint values in Kortex degrees and the Base messages carrying them.

A continuous joint is sent as measured + the planned change (it may then lie outside [0, 360)), since Kinova's
simulation drives a continuous joint to the literal value; a limited joint as its goal in [0, 360).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from armear_jax.arm.gen3 import JOINTS
from armear_jax.grids import wrap_radians
from hardware.kortex.errors import enum_name

__all__ = ["CONTINUOUS", "Command", "wrap_angle", "joint_targets_deg", "part_targets_deg", "waypoint_list",
           "reach_action", "describe_trajectory_error"]

CONTINUOUS = np.array([j.limit is None for j in JOINTS])
# Kinova's enum values (kortex api_python/doc/markdown/enums), used where the module lacks the names.
REACH_JOINT_ANGLES, EXECUTE_WAYPOINT_LIST = 7, 41  # Base.ActionType
JOINT_CONSTRAINT_DURATION, JOINT_CONSTRAINT_SPEED = 1, 2  # Base.JointTrajectoryConstraintType


@dataclasses.dataclass(frozen=True)
class Command:
    """What is sent for one part: the Base call's name and bound method, its message, the action type its
    notifications carry, and the joint values (deg)."""

    name: str
    call: object
    message: object
    action_type: int
    target_deg: np.ndarray


def wrap_angle(angle):
    """Angles (rad, any shape) wrapped to [-π, π), as float64."""
    return wrap_radians(np.asarray(angle, float))


def joint_targets_deg(measured_deg, delta, goal) -> np.ndarray:
    """The Kortex joint values ``[7]`` (deg) to send for a move by `delta` ``[7]`` rad from `measured_deg`
    ``[7]`` to `goal` ``[7]`` rad.

    A continuous joint gets the goal's representative (goal + k·360°) nearest measured + delta, so that
    the value sent minus the measured angle is the planned change even where Kortex drives to the literal
    value, as Kinova's arm simulation does (it may then lie outside [0, 360)). A limited joint gets the
    goal in [0, 360), the way Kortex reports it.
    """
    measured, goal_deg = np.asarray(measured_deg, float), np.rad2deg(np.asarray(goal, float))
    aim = measured + np.rad2deg(np.asarray(delta, float))
    nearest = goal_deg + 360.0 * np.round((aim - goal_deg) / 360.0)
    return np.where(CONTINUOUS, nearest, np.mod(goal_deg, 360.0))


def part_targets_deg(measured_deg, delta, goal, parts: int) -> np.ndarray:
    """The Kortex joint values ``[parts, 7]`` (deg) a move by `delta` ``[7]`` rad from `measured_deg` to `goal`
    ``[7]`` rad sends when split into `parts` equal parts, each from where the last one would arrive (as
    Kortex would report it, in [0, 360))."""
    measured, delta, goal = np.asarray(measured_deg, float), np.asarray(delta, float), np.asarray(goal, float)
    rows = []
    for k in range(parts):
        arrived = np.mod(measured + np.rad2deg(delta) * (k / parts), 360.0)
        rows.append(joint_targets_deg(arrived, delta / parts, goal - delta * (1 - (k + 1) / parts)))
    return np.array(rows)


def waypoint_list(pb, target_deg, duration: float):
    """A Base_pb2 WaypointList of one angular waypoint, the goal `target_deg` ``[7]`` reached in `duration` s
    (as in Kinova's 110-Waypoints example)."""
    waypoints = pb.WaypointList()
    waypoints.duration, waypoints.use_optimal_blending = 0.0, False
    waypoint = waypoints.waypoints.add()
    waypoint.name = "armear goal"
    waypoint.angular_waypoint.angles.extend([float(v) for v in target_deg])
    waypoint.angular_waypoint.duration = float(duration)
    return waypoints


def reach_action(pb, target_deg, delta, duration: float, constraint: str):
    """A Base_pb2 reach_joint_angles Action to `target_deg` ``[7]`` for a move by `delta` ``[7]`` rad, constrained
    by its `duration` (``constraint="duration"``) or by the fastest joint's mean speed (``"speed"``, °/s)."""
    action = pb.Action()
    action.name = "armear move"
    action.application_data = ""
    action.handle.action_type = getattr(pb, "REACH_JOINT_ANGLES", REACH_JOINT_ANGLES)
    target = action.reach_joint_angles
    for i, value in enumerate(target_deg):
        angle = target.joint_angles.joint_angles.add()
        angle.joint_identifier, angle.value = i, float(value)
    if constraint == "duration":
        target.constraint.type = getattr(pb, "JOINT_CONSTRAINT_DURATION", JOINT_CONSTRAINT_DURATION)
        target.constraint.value = float(duration)
    else:
        target.constraint.type = getattr(pb, "JOINT_CONSTRAINT_SPEED", JOINT_CONSTRAINT_SPEED)
        target.constraint.value = float(np.max(np.abs(np.rad2deg(delta))) / duration)
    return action


def describe_trajectory_error(pb, element) -> str:
    """One element of ValidateWaypointList's trajectory_error_report as a sentence."""
    kind = enum_name(getattr(pb, "TrajectoryErrorType", None), element.error_type, {})
    text = (f"{kind} at joint {element.index + 1}: {element.error_value:g} (allowed {element.min_value:g} to "
            f"{element.max_value:g})")
    return text + (f": {element.message}" if element.message else "")
