"""`KortexSettings`: how `KortexArm` connects and moves, every field range-checked on construction."""

from __future__ import annotations

import dataclasses
import numbers

import numpy as np

__all__ = ["KortexSettings", "MAX_TURN_DEG"]

MAX_TURN_DEG = 150.0  # the most one command turns a continuous joint: well short of 180 (see `max_turn_deg`)


@dataclasses.dataclass(frozen=True)
class KortexSettings:
    """How `KortexArm` connects and moves; every field is checked on construction (ValueError naming it).

    Attributes:
      max_speed_fraction: ceiling on each joint's *peak* speed as a share of its limit (gen3.JOINTS
        velocity); a planned trajectory faster than this is slowed down, never sped up.
      profile_peak_factor: the most the arm's velocity profile is assumed to peak above its mean speed
        (2: a triangular profile; Kinova's simulation uses a trapezoid, a quintic peaks at 1.875 times).
      constraint: for the ``reach_joint_angles`` fallback only: ``"duration"`` (JOINT_CONSTRAINT_DURATION,
        seconds) or ``"speed"`` (JOINT_CONSTRAINT_SPEED, °/s of the fastest joint's mean speed).
      min_duration_s: shortest duration sent (very short Kortex actions get refused).
      max_turn_deg: the most one command turns a continuous joint; longer moves are split, so that no command
        turns one near 180° (where a firmware taking the short way round and one taking the literal value part).
      timeout_factor, timeout_margin_s: wait at most ``factor * duration + margin`` for our ACTION_END.
      start_tolerance_deg: the waypoints' first row (and each part's start) must be this close to the
        measured angles.
      path_tolerance_deg: the waypoints must lie this close to the straight joint-space line.
      turn_tolerance_deg: just before sending, each joint's value minus its latest measured angle must equal
        the planned change to this much (continuous joints: literally, not modulo 360).
      track_tolerance_deg: while moving, each joint must stay this close to the range between its start
        and its goal (measured every `monitor_s`); after ACTION_END, within `goal_tolerance_deg` of the goal.
      check_step_deg: the trajectory is checked at least every this many degrees per joint.
      read_timeout_s: a joint-angle reading not answered in this time fails (and stops a moving arm).
      stop_timeout_s: each Base.Stop() call waits this long for its answer.
      stop_attempts, stop_retry_s: Base.Stop() is tried this many times, this far apart, until it is accepted.
      stop_grace_s: after every Stop of a move, listen this long for an ACTION_START of our action type
        (longer while the arm is still preprocessing ours) and stop again if one comes.
      session_inactivity_timeout_ms, connection_inactivity_timeout_ms: CreateSessionInfo fields.
      poll_s: how often the wait wakes (keeps Ctrl-C responsive).
    """

    max_speed_fraction: float = 0.3
    profile_peak_factor: float = 2.0
    constraint: str = "duration"
    min_duration_s: float = 1.0
    max_turn_deg: float = MAX_TURN_DEG
    timeout_factor: float = 2.0
    timeout_margin_s: float = 10.0
    start_tolerance_deg: float = 1.0
    path_tolerance_deg: float = 0.5
    turn_tolerance_deg: float = 1.0
    track_tolerance_deg: float = 3.0
    goal_tolerance_deg: float = 1.0
    check_step_deg: float = 2.0
    monitor_s: float = 0.1
    read_timeout_s: float = 0.5
    stop_timeout_s: float = 1.0
    stop_attempts: int = 3
    stop_retry_s: float = 0.2
    stop_grace_s: float = 1.0
    session_inactivity_timeout_ms: int = 60_000
    connection_inactivity_timeout_ms: int = 2_000
    poll_s: float = 0.05

    def __post_init__(self):
        for name, (low, high) in _SETTING_RANGES.items():
            _check_range(name, getattr(self, name), low, high, integer=name in _INTEGER_SETTINGS)
        if self.constraint not in ("duration", "speed"):
            raise ValueError(f"KortexSettings.constraint must be 'duration' or 'speed'; got {self.constraint!r}.")
        for smaller, larger, why in _SETTING_ORDER:
            if getattr(self, smaller) > getattr(self, larger):
                raise ValueError(f"KortexSettings.{smaller} ({getattr(self, smaller)}) must not exceed {larger} "
                                 f"({getattr(self, larger)}): {why}.")


# name: (low, high), high included; a low of 0 is excluded unless the name is in _INCLUSIVE_ZERO, others included.
_SETTING_RANGES = {
    "max_speed_fraction": (0.0, 1.0), "profile_peak_factor": (1.0, 4.0), "min_duration_s": (0.0, 60.0),
    "max_turn_deg": (10.0, 170.0), "timeout_factor": (0.0, 100.0), "timeout_margin_s": (0.0, 600.0),
    "start_tolerance_deg": (0.0, 5.0), "path_tolerance_deg": (0.0, 5.0), "turn_tolerance_deg": (0.0, 5.0),
    "track_tolerance_deg": (0.0, 10.0), "goal_tolerance_deg": (0.0, 5.0), "check_step_deg": (0.0, 5.0),
    "monitor_s": (0.0, 1.0), "read_timeout_s": (0.0, 10.0), "stop_timeout_s": (0.0, 10.0),
    "stop_attempts": (1, 10), "stop_retry_s": (0.0, 5.0), "stop_grace_s": (0.0, 10.0),
    "session_inactivity_timeout_ms": (0, 3_600_000), "connection_inactivity_timeout_ms": (0, 60_000),
    "poll_s": (0.0, 1.0)}
_INCLUSIVE_ZERO = {"min_duration_s", "timeout_factor", "stop_retry_s"}
_INTEGER_SETTINGS = {"stop_attempts", "session_inactivity_timeout_ms", "connection_inactivity_timeout_ms"}
_SETTING_ORDER = (
    ("goal_tolerance_deg", "start_tolerance_deg", "each part of a split move starts where the last one arrived"),
    ("start_tolerance_deg", "turn_tolerance_deg", "a move may start that far off, and is sent from there"),
    ("connection_inactivity_timeout_ms", "session_inactivity_timeout_ms", "the connection lives in the session"))


def _check_range(name: str, value, low, high, integer: bool = False) -> None:
    kind = numbers.Integral if integer else numbers.Real
    if isinstance(value, bool) or not isinstance(value, kind) or not np.isfinite(value):
        raise ValueError(f"KortexSettings.{name} must be a finite {'integer' if integer else 'number'}; "
                         f"got {value!r}.")
    closed = low != 0 or name in _INCLUSIVE_ZERO
    if not ((value >= low if closed else value > low) and value <= high):
        raise ValueError(f"KortexSettings.{name} must be in {'[' if closed else '('}{low}, {high}]; got {value!r}.")
