"""Safety and validity checks for any caller that will move an arm.

`clearances` is pure JAX (jit, vmap, grad: pose optimisation uses it as penalties);
`check_pose` and `check_trajectory` turn it into a pass/fail report with readable reasons.
Distances are metres, positive = clear. Link capsules come from `forward_kinematics`.

Before a trajectory is sent (host-side NumPy, radians ``[7]`` unless a name ends in ``_deg``):
`validate_trajectory` (shapes, finite, time order), `validate_start` (it starts where the arm is),
`validate_straight_line` (one straight joint-space line, continuous joints the short way),
`validate_turns` (the values sent turn each joint by the planned change), `densify` (points to
check between waypoints), `min_duration` (the joint-speed limits) and `strictest_environments` /
`strictest_margins` (a caller's bounds made no weaker than the arm's). The ``validate_*`` functions
raise ValueError naming what came and what was expected.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax.arm.gen3 import JOINTS, LINKS, SHOULDER
from armear_jax.arm.kinematics import ArmModel, forward_kinematics, joint_limits
from armear_jax.grids import wrap_degrees, wrap_radians
from armear_jax.numerics import safe_norm, segment_distance

__all__ = ["Environment", "Margins", "SafetyReport", "clearances", "check_pose", "plan_trajectory",
           "check_trajectory", "SELF_COLLISION_PAIRS", "min_duration", "validate_trajectory", "validate_start",
           "validate_straight_line", "validate_turns", "densify", "strictest_environments", "strictest_margins"]

# Non-adjacent link capsules (indices into LINKS). Pairs two apart share a short link and
# touch by construction around the spherical wrist, so only pairs at least two links apart are tested,
# except the wrist pairs (5, 7) and (4, 6), whose capsules overlap at every angle within limits.
SELF_COLLISION_PAIRS = tuple((i, j) for i in range(len(LINKS)) for j in range(i + 2, len(LINKS))
                             if (i, j) not in ((4, 6), (5, 7)))
_CONTINUOUS = np.array([j.limit is None for j in JOINTS])
_VELOCITY = np.array([j.velocity for j in JOINTS])  # rad/s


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
    q_start, q_goal = np.asarray(q_start, float), np.asarray(q_goal, float)
    delta = q_goal - q_start
    delta = np.where(_CONTINUOUS, wrap_radians(delta), delta)
    duration = min_duration(delta, speed_fraction)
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


# ------------------------------------------------------------------------------------------ before sending a move


def min_duration(delta, speed_fraction: float, peak_factor: float = 1.0) -> float:
    """Shortest duration (s) of a move by `delta` ``[7]`` rad in which no joint's *peak* speed exceeds
    `speed_fraction` of its limit, for a velocity profile peaking at `peak_factor` times its mean speed
    (1: constant speed; 2: a triangular profile). The slowest joint sets it: ``peak · max_i |Δq_i| / (f · v_i)``."""
    if not 0.0 < speed_fraction <= 1.0:
        raise ValueError(f"`speed_fraction` must be in (0, 1]; got {speed_fraction}.")
    if not peak_factor >= 1.0:
        raise ValueError(f"`peak_factor` must be >= 1 (a peak is at least the mean speed); got {peak_factor}.")
    delta = _joints(delta, "delta")
    return peak_factor * float(np.max(np.abs(delta) / (speed_fraction * _VELOCITY)))


def validate_trajectory(times, waypoints) -> tuple[np.ndarray, np.ndarray]:
    """``times [K]`` s and ``waypoints [K, 7]`` rad as float64, checked: shapes, all finite, `times`
    non-decreasing. Raises ValueError naming the first bad entry."""
    waypoints, times = np.asarray(waypoints, float), np.asarray(times, float)
    if waypoints.ndim != 2 or waypoints.shape[1] != len(JOINTS) or len(waypoints) < 1:
        raise ValueError(f"`waypoints` must be [K, 7] radians with K >= 1; got shape {waypoints.shape}.")
    if times.shape != (len(waypoints),):
        raise ValueError(f"`times` must be [K] = [{len(waypoints)}] for waypoints {waypoints.shape}; "
                         f"got {times.shape}.")
    bad = np.flatnonzero(~np.isfinite(times))
    if bad.size:
        raise ValueError(f"`times` must be finite; times[{bad[0]}] is {times[bad[0]]}.")
    back = np.flatnonzero(np.diff(times) < 0)
    if back.size:
        k = int(back[0])
        raise ValueError(f"`times` must be non-decreasing; times[{k + 1}] = {times[k + 1]:g} s comes after "
                         f"times[{k}] = {times[k]:g} s.")
    bad = np.flatnonzero(~np.all(np.isfinite(waypoints), axis=1))
    if bad.size:
        raise ValueError(f"`waypoints` must be finite; waypoint {bad[0]} is {waypoints[bad[0]].tolist()}.")
    return times, waypoints


def validate_start(q_measured, q_first, tolerance_deg: float) -> None:
    """ValueError unless the first waypoint `q_first` ``[7]`` is within `tolerance_deg` of the measured
    angles `q_measured` ``[7]`` on every joint (differences wrapped to [-180°, 180°))."""
    q_measured, q_first = _joints(q_measured, "q_measured"), _joints(q_first, "q_first")
    off = np.rad2deg(np.abs(wrap_radians(q_first - q_measured)))
    if np.max(off) > tolerance_deg:
        raise ValueError(
            f"a move must start at the current pose: waypoint 0 is {np.round(np.rad2deg(q_first), 2).tolist()} deg, "
            f"the arm is at {np.round(np.rad2deg(q_measured), 2).tolist()} deg (joint {int(np.argmax(off)) + 1} is "
            f"{np.max(off):.2f} deg off; tolerance {tolerance_deg} deg). Re-plan from the measured angles.")


def validate_straight_line(waypoints, tolerance_deg: float) -> np.ndarray:
    """The displacement ``[7]`` rad from the first of `waypoints` ``[K, 7]`` to the last. ValueError if a
    waypoint lies more than `tolerance_deg` (any joint) from the segment between them, or a continuous joint
    turns more than 180° (the long way round to its goal)."""
    waypoints = np.asarray(waypoints, float)
    delta = waypoints[-1] - waypoints[0]
    long_way = np.flatnonzero(_CONTINUOUS & (np.abs(delta) > np.pi + 1e-9))
    if long_way.size:
        j = int(long_way[0])
        raise ValueError(f"joint {j + 1} (continuous) turns {np.rad2deg(delta[j]):+.1f} deg from waypoint 0 "
                         f"({np.rad2deg(waypoints[0, j]):.1f} deg) to the last ({np.rad2deg(waypoints[-1, j]):.1f} "
                         "deg), the long way round: at most 180 deg is accepted. Plan with plan_trajectory "
                         "(short way).")
    norm = float(delta @ delta)
    s = np.clip((waypoints - waypoints[0]) @ delta / norm, 0.0, 1.0) if norm > 0 else np.zeros(len(waypoints))
    off = np.rad2deg(np.abs(waypoints - waypoints[0] - s[:, None] * delta[None, :])).max(axis=1)
    if np.max(off) > tolerance_deg:
        k = int(np.argmax(off))
        raise ValueError(f"a move must be one straight joint-space line from the first waypoint to the last; "
                         f"waypoint {k} is {off[k]:.2f} deg off that line (tolerance {tolerance_deg} deg). Pass a "
                         "straight trajectory (plan_trajectory) or split the move.")
    return delta


def validate_turns(target_deg, measured_deg, delta_deg, tolerance_deg: float, max_turn_deg: float) -> None:
    """ValueError unless the joint values to send `target_deg` ``[7]`` turn each joint from `measured_deg`
    ``[7]`` by the planned `delta_deg` ``[7]`` to `tolerance_deg` (literally for a continuous joint, within
    [-180, 180) for a limited one), and no continuous joint by more than `max_turn_deg` (up to there, a
    controller taking the short way round and one taking the literal value turn it alike)."""
    target, measured = _joints(target_deg, "target_deg"), _joints(measured_deg, "measured_deg")
    delta = _joints(delta_deg, "delta_deg")
    turn = np.where(_CONTINUOUS, target - measured, wrap_degrees(target) - wrap_degrees(measured))
    off = np.abs(turn - delta)
    if np.max(off) > tolerance_deg:
        j = int(np.argmax(off))
        raise ValueError(f"joint {j + 1} would be sent {target[j]:.2f} deg from a measured {measured[j]:.2f} deg, "
                         f"a turn of {turn[j]:+.2f} deg where the plan turns it {delta[j]:+.2f} deg (tolerance "
                         f"{tolerance_deg} deg): did the arm move since the checks? Re-plan from where it is.")
    big = np.flatnonzero(_CONTINUOUS & (np.abs(turn) > max_turn_deg))
    if big.size:
        j = int(big[0])
        raise ValueError(f"joint {j + 1} would be sent {target[j]:.2f} deg from a measured {measured[j]:.2f} deg, "
                         f"a turn of {turn[j]:+.2f} deg: one command turns a continuous joint at most "
                         f"{max_turn_deg} deg (a controller taking the short way might go the other way round). "
                         "Split the move.")


def densify(waypoints, step_rad: float) -> np.ndarray:
    """`waypoints` ``[K, 7]`` with points added on each segment so that no joint moves more than `step_rad`
    between rows ``[K', 7]`` (K' >= K; every input row is kept, in order)."""
    if not step_rad > 0.0:
        raise ValueError(f"`step_rad` must be > 0; got {step_rad}.")
    waypoints = np.asarray(waypoints, float)
    rows = [waypoints[:1]]
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step_rad)))
        rows.append(a[None] + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a)[None])
    return np.concatenate(rows)


def strictest_environments(own: Environment, given: Environment | None) -> list[Environment]:
    """`given` made no weaker than `own`: each bound the stricter of the two (higher table and floor, smaller
    room and workspace), one environment per distinct talker of either (`check_pose` keeps one stand-off each)."""
    if given is None:
        return [own]
    merged = dataclasses.replace(
        given, table_z=max(own.table_z, given.table_z), floor_z=max(own.floor_z, given.floor_z),
        room_min=tuple(np.maximum(own.room_min, given.room_min).tolist()),
        room_max=tuple(np.minimum(own.room_max, given.room_max).tolist()),
        workspace_radius=min(own.workspace_radius, given.workspace_radius))
    talkers = []
    for talker in (given.talker, own.talker):
        if talker is not None and tuple(talker) not in talkers:
            talkers.append(tuple(talker))
    return [dataclasses.replace(merged, talker=t) for t in talkers] or [merged]


def strictest_margins(own: Margins, given: Margins | None) -> Margins:
    """`given` made no weaker than `own`: each margin the larger of the two."""
    if given is None:
        return own
    return Margins(**{f.name: max(getattr(own, f.name), getattr(given, f.name)) for f in dataclasses.fields(Margins)})


def _joints(x, name: str) -> np.ndarray:
    x = np.asarray(x, float)
    if x.shape != (len(JOINTS),):
        raise ValueError(f"`{name}` must be [{len(JOINTS)}] joint values; got shape {x.shape}.")
    return x
