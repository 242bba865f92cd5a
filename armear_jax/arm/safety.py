"""Safety and validity checks for any caller that will move an arm.

`clearances` is pure JAX (jit, vmap, grad: pose optimisation uses it as penalties);
`check_pose` and `check_trajectory` turn it into a pass/fail report with readable reasons.
Distances are metres, positive = clear. Link capsules come from `forward_kinematics`.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax.arm.gen3 import JOINTS, LINKS, SHOULDER
from armear_jax.arm.kinematics import ArmModel, forward_kinematics, joint_limits
from armear_jax.grids import wrap_radians
from armear_jax.numerics import safe_norm, segment_distance

__all__ = ["Environment", "Margins", "SafetyReport", "clearances", "check_pose",
           "plan_trajectory", "check_trajectory", "SELF_COLLISION_PAIRS"]

# Non-adjacent link capsules (indices into LINKS). Pairs two apart share a short link and
# touch by construction around the spherical wrist, so only pairs at least two links apart are tested,
# except the wrist pairs (5, 7) and (4, 6), whose capsules overlap at every angle within limits.
SELF_COLLISION_PAIRS = tuple((i, j) for i in range(len(LINKS)) for j in range(i + 2, len(LINKS))
                             if (i, j) not in ((4, 6), (5, 7)))


@dataclasses.dataclass(frozen=True)
class Environment:
    """What the arm must keep clear of, in the base frame (metres).

    Attributes:
      table_z: the table top the base stands on (links above the shoulder must stay above it).
      floor_z: the floor.
      room_min, room_max: the room's walls and ceiling as an axis-aligned box.
      talker: the talker's face centre ``[3]``, or None.
      workspace_radius: the end effector stays within this distance of the shoulder.
    """

    table_z: float = 0.0
    floor_z: float = -0.75
    room_min: tuple[float, float, float] = (-2.5, -2.5, -0.75)
    room_max: tuple[float, float, float] = (2.5, 2.5, 2.0)
    talker: tuple[float, float, float] | None = None
    workspace_radius: float = 1.0


# A pytree as well as hashable: jitted optimisers take it as data (one compilation for every talker position).
jax.tree_util.register_dataclass(Environment, data_fields=[f.name for f in dataclasses.fields(Environment)],
                                 meta_fields=[])


@dataclasses.dataclass(frozen=True)
class Margins:
    """Minimum clearances for a pose to pass `check_pose`."""

    joint: float = float(np.deg2rad(1.0))  # rad inside each limit (Kinova's Retract is 1.8 deg from joint 4's hard limit)
    self_collision: float = 0.01  # m between non-adjacent capsules
    table: float = 0.03  # m above the table (links beyond the shoulder)
    walls: float = 0.10  # m from walls, floor and ceiling
    standoff: float = 0.25  # m from the talker's face to any link or mic


class SafetyReport(NamedTuple):
    ok: bool
    violations: list[str]
    minimum: dict[str, float]  # smallest clearance of each kind


def _point_segment_distance(p, a0, a1):
    p = jnp.broadcast_to(p, a0.shape)
    u = a1 - a0
    t = jnp.clip(jnp.sum((p - a0) * u, -1) / jnp.maximum(jnp.sum(u * u, -1), 1e-12), 0.0, 1.0)
    return safe_norm(p - a0 - t[..., None] * u, axis=-1)


def clearances(arm: ArmModel, q: jax.Array, environment: Environment = Environment()) -> dict[str, jax.Array]:
    """All clearances of pose `q` ``[7]`` (metres, or radians for joints); positive = clear.

    Returns a dict: ``joint_lower``/``joint_upper`` ``[7]`` (inf for continuous joints), ``self``
    ``[P]`` over `SELF_COLLISION_PAIRS`, ``table`` ``[L-2]``, ``walls`` ``[L, 6]``, ``standoff``
    ``[L + C]`` (if a talker is set) and ``workspace`` ``[]``.
    """
    frames = forward_kinematics(arm, q)
    start, end = frames.capsule_start, frames.capsule_end
    radius = jnp.asarray(arm.capsule_radius, start.dtype)
    lower, upper = joint_limits()
    out = {"joint_lower": q - jnp.asarray(lower, q.dtype), "joint_upper": jnp.asarray(upper, q.dtype) - q}
    i, j = np.asarray(SELF_COLLISION_PAIRS).T
    out["self"] = segment_distance(start[i], end[i], start[j], end[j]) - radius[i] - radius[j]
    lowest = jnp.minimum(start[:, 2], end[:, 2]) - radius
    out["table"] = lowest[2:] - environment.table_z  # base and shoulder stand on the table
    room_min, room_max = jnp.asarray(environment.room_min, start.dtype), jnp.asarray(environment.room_max, start.dtype)
    low_corner = jnp.minimum(start, end) - radius[:, None] - room_min[None, :]
    high_corner = room_max[None, :] - jnp.maximum(start, end) - radius[:, None]
    out["walls"] = jnp.concatenate([low_corner, high_corner], axis=-1)
    if environment.talker is not None:
        face = jnp.asarray(environment.talker, start.dtype)
        links = _point_segment_distance(face, start, end) - radius
        mics = safe_norm(frames.mic_positions - face[None, :], axis=-1)
        out["standoff"] = jnp.concatenate([links, mics])
    shoulder = jnp.asarray(SHOULDER, start.dtype)
    out["workspace"] = environment.workspace_radius - safe_norm(frames.end_effector_position - shoulder)
    return out


def check_pose(arm: ArmModel, q, environment: Environment = Environment(), margins: Margins = Margins()) -> SafetyReport:
    """Pass/fail for one pose with the reason for each violation (host-side; q ``[7]`` radians)."""
    q = jnp.asarray(q, arm.chain.body_pos.dtype)
    values = {k: np.asarray(v) for k, v in clearances(arm, q, environment).items()}
    required = {"joint_lower": margins.joint, "joint_upper": margins.joint, "self": margins.self_collision,
                "table": margins.table, "walls": margins.walls, "standoff": margins.standoff, "workspace": 0.0}
    violations = []
    for kind, value in values.items():
        bad = np.argwhere(value < required[kind])
        for index in bad[:3]:
            violations.append(_describe(kind, tuple(index), float(value[tuple(index)]), required[kind]))
    if not np.all(np.isfinite(np.asarray(q))):
        violations.append("joint angles contain NaN or Inf")
    minimum = {k: float(np.min(v)) for k, v in values.items()}
    return SafetyReport(not violations, violations, minimum)


def _describe(kind: str, index: tuple, value: float, required: float) -> str:
    if kind.startswith("joint"):
        j = JOINTS[index[0]]
        side = "lower" if kind == "joint_lower" else "upper"
        return (f"{j.name} is {np.rad2deg(value):.1f} deg from its {side} limit (need >= "
                f"{np.rad2deg(required):.1f} deg)")
    if kind == "self":
        a, b = SELF_COLLISION_PAIRS[index[0]]
        return f"self-collision: {LINKS[a].name} and {LINKS[b].name} are {value * 100:.1f} cm apart (need >= " \
               f"{required * 100:.1f} cm)"
    if kind == "table":
        return f"{LINKS[index[0] + 2].name} is {value * 100:.1f} cm above the table (need >= {required * 100:.1f} cm)"
    if kind == "walls":
        side = ["-x wall", "-y wall", "floor", "+x wall", "+y wall", "ceiling"][index[1]]
        return f"{LINKS[index[0]].name} is {value * 100:.1f} cm from the {side} (need >= {required * 100:.1f} cm)"
    if kind == "standoff":
        n = len(LINKS)
        what = LINKS[index[0]].name if index[0] < n else f"mic {index[0] - n + 1}"
        return f"{what} is {value * 100:.1f} cm from the talker's face (need >= {required * 100:.1f} cm)"
    return f"the end effector is {-value * 100:.1f} cm outside the workspace"


def plan_trajectory(q_start, q_goal, speed_fraction: float = 0.3, step_rad: float = np.deg2rad(2.0)):
    """Straight joint-space move timed by the joint-speed limits.

    The duration is ``max_i |Δq_i| / (speed_fraction · v_i)`` (the slowest joint sets the pace,
    all joints arrive together); continuous joints take the short way round.

    Returns:
      ``(times [K], waypoints [K, 7])`` with waypoints at most `step_rad` apart per joint.
    """
    if not 0.0 < speed_fraction <= 1.0:
        raise ValueError(f"`speed_fraction` must be in (0, 1]; got {speed_fraction}.")
    q_start, q_goal = np.asarray(q_start, float), np.asarray(q_goal, float)
    continuous = np.array([j.limit is None for j in JOINTS])
    delta = q_goal - q_start
    delta = np.where(continuous, wrap_radians(delta), delta)
    velocity = speed_fraction * np.array([j.velocity for j in JOINTS])
    duration = float(np.max(np.abs(delta) / velocity))
    steps = max(2, int(np.ceil(np.max(np.abs(delta)) / step_rad)) + 1)
    fraction = np.linspace(0.0, 1.0, steps)
    return fraction * duration, q_start[None, :] + fraction[:, None] * delta[None, :]


def check_trajectory(arm: ArmModel, waypoints, environment: Environment = Environment(),
                     margins: Margins = Margins()) -> SafetyReport:
    """`check_pose` at every waypoint ``[K, 7]``; the first failing waypoint is named."""
    report = None
    for k, q in enumerate(np.asarray(waypoints)):
        report = check_pose(arm, q, environment, margins)
        if not report.ok:
            return SafetyReport(False, [f"waypoint {k} of {len(waypoints)}: {v}" for v in report.violations],
                                report.minimum)
    if report is None:
        raise ValueError("`waypoints` must be [K, 7] with K >= 1; got none.")
    return report
