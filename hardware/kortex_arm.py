"""`KortexArm`: the real Gen3 behind the pipeline's `ArmBackend` (docs/gen3.md §5).

Kinova's `kortex_api` is not on PyPI (see hardware/README.md); it is imported only when a
connection is made, or injected as a `KortexApi` bundle (the tests use an in-process fake).

Connection: TCP port 10000, ``TCPTransport`` + ``RouterClient`` + ``SessionManager.CreateSession``
with credentials from ``ARMEAR_KORTEX_USER`` / ``ARMEAR_KORTEX_PASSWORD`` or a JSON config file,
never printed, logged or shown in a repr. The router and the Base client stay private: every
command goes through this class. While connected, SIGTERM and SIGHUP raise `SignalInterrupt` (a
KeyboardInterrupt, as Ctrl-C is), so every way out unwinds through ``with``; leaving the block
with any exception sends ``Base.Stop()`` (retried, signals held meanwhile) and closes the session.

Motion: `move(times, waypoints, environment, margins)` takes the straight joint-space trajectory
of `armear_jax.arm.safety.plan_trajectory` and, *before anything is sent*, checks the goal
(`check_pose`) and the densified path (`check_trajectory`) against the caller's environment and
margins made no weaker than the arm's own. A move that turns a continuous joint by more than
``max_turn_deg`` (150°) is split into equal parts along the same line, so that no single command
turns a continuous joint near 180° (where a firmware taking the short way round and one taking the
literal value would part). Each part is re-measured and started where the last one arrived, sent as
values that differ from the measured angles by exactly the planned change (Kinova's simulation drives
a continuous joint to the literal value), validated by the arm's ``ValidateWaypointList`` and
executed as that same waypoint list (``ExecuteWaypointTrajectory``; a ``reach_joint_angles`` action
where the API or firmware lacks waypoint lists), after the angles are read once more just before
sending. Durations keep each joint's peak speed within ``max_speed_fraction`` of its limit, for a
velocity profile peaking at most ``profile_peak_factor`` times its mean. It follows only its own
action on the action topic, watches the measured angles stay within the planned range while the arm
moves, and checks the final angles against the goal. Abort, timeout, another action starting,
leaving the planned range, a missed goal, a joint reading that times out, any exception and any
signal send ``Base.Stop()`` and raise; after every Stop it keeps listening for ``stop_grace_s``, and
an action of ours that starts meanwhile (Kortex may not stop one that has not started) is stopped again.

Errors: Kortex's `KServerException` / `KClientException` and client timeouts become
`KortexDeviceError` (a `KortexError`, so a RuntimeError) with the server's code, sub-code and a
sentence saying what to do.

Units: Kortex speaks degrees (measured joint angles in [0, 360)); this module speaks radians
``[7]`` in the library's convention (`armear_jax.arm.kortex`).
"""

from __future__ import annotations

import collections
import collections.abc
import contextlib
import dataclasses
import json
import logging
import numbers
import os
import signal
import stat
import threading
import time
from pathlib import Path

import numpy as np

from armear_jax.arm.gen3 import JOINTS
from armear_jax.arm.kortex import (kortex_degrees_to_radians, kortex_to_pose, pose_to_kortex,
                                   radians_to_kortex_degrees)
from armear_jax.arm.safety import Environment, Margins, check_pose, check_trajectory
from armear_jax.grids import wrap_degrees, wrap_radians

__all__ = ["DEFAULT_IP", "TCP_PORT", "Credentials", "load_credentials", "KortexApi", "load_kortex_api",
           "KortexSettings", "MAX_TURN_DEG", "KortexArm", "KortexError", "KortexConnectionError", "KortexDeviceError",
           "UnsafeMotionError", "MotionAborted", "MotionTimeout", "MotionFailed", "MotionInterrupted",
           "SignalInterrupt", "device_error", "joint_targets_deg", "part_targets_deg", "wrap_angle"]

DEFAULT_IP = "192.168.1.10"  # docs/gen3.md §5: the factory address
TCP_PORT = 10000  # configuration / high-level API port
USER_ENV, PASSWORD_ENV, CONFIG_ENV = "ARMEAR_KORTEX_USER", "ARMEAR_KORTEX_PASSWORD", "ARMEAR_KORTEX_CONFIG"
DEFAULT_CONFIG = Path("~/.config/armear/kortex.json")
NUM_JOINTS = 7
MAX_TURN_DEG = 150.0  # the most one command turns a continuous joint: well short of 180 (see the docstring)
CONTINUOUS = np.array([j.limit is None for j in JOINTS])
# Kinova's enum values (kortex api_python/doc/markdown/enums), used where the module lacks the names.
ACTION_END, ACTION_ABORT, ACTION_START = 1, 2, 4  # Base.ActionEvent
ACTION_PREPROCESS_START, ACTION_PREPROCESS_ABORT = 5, 6
REACH_JOINT_ANGLES, EXECUTE_WAYPOINT_LIST = 7, 41  # Base.ActionType
JOINT_CONSTRAINT_DURATION, JOINT_CONSTRAINT_SPEED = 1, 2  # Base.JointTrajectoryConstraintType
SINGLE_LEVEL_SERVOING = 2  # Base.ServoingMode
ERROR_CODES = {0: "ERROR_NONE", 1: "ERROR_PROTOCOL_SERVER", 2: "ERROR_PROTOCOL_CLIENT", 3: "ERROR_DEVICE",
               4: "ERROR_INTERNAL"}  # Api.ErrorCodes
NOT_OFFERED = {2: "UNIMPLEMENTED", 4: "UNSUPPORTED_SERVICE", 5: "UNSUPPORTED_METHOD"}  # Api.SubErrorCodes
ROBOT_NOT_MOVING = 19
MAX_RESTOPS = 5  # Stops after the first one, each for an ACTION_START of ours that came after a Stop
# Api.SubErrorCodes a user can act on: name and what to do.
SUB_ERRORS = {
    1: ("METHOD_FAILED", "Check the arm's state and notifications in the Kinova Web App before trying again."),
    **{code: (name, "This firmware does not offer the call: use a kortex_api wheel that matches the arm's "
                    "firmware version (hardware/README.md).") for code, name in NOT_OFFERED.items()},
    3: ("INVALID_PARAM", "The arm rejected a value in the request; please report this message."),
    12: ("INVALID_SESSION", "The session is no longer valid (it may have timed out): run the command again."),
    15: ("INVALID_PASSWORD", f"Check the Kortex login ({USER_ENV} / {PASSWORD_ENV} or the credentials file)."),
    16: ("USER_NOT_FOUND", f"Check the Kortex login ({USER_ENV} / {PASSWORD_ENV} or the credentials file)."),
    18: ("ROBOT_MOVEMENT_IN_PROGRESS", "Another motion is under way (Web App, joystick or another program): "
                                       "stop it, then try again."),
    19: ("ROBOT_NOT_MOVING", "The arm was not moving."),
    21: ("ROBOT_NOT_READY", "The arm has not finished starting up: wait, then try again."),
    22: ("ROBOT_IN_FAULT", "The arm is in fault: find the cause in the Web App's notifications, fix it, then "
                           "clear the faults (armear deploy ... --execute --clear-faults)."),
    23: ("ROBOT_IN_MAINTENANCE", "The arm is in maintenance mode: leave it in the Web App first."),
    24: ("ROBOT_IN_UPDATE_MODE", "The arm is updating its firmware: wait until it has finished."),
    25: ("ROBOT_IN_EMERGENCY_STOP", "The emergency stop is engaged: make the cell safe, release the e-stop, "
                                    "then clear the faults (--clear-faults)."),
    26: ("SINGLE_LEVEL_SERVOING", "The arm is in single-level servoing; the call needs another mode."),
    27: ("LOW_LEVEL_SERVOING", "Another program drives the arm in low-level servoing: close it first."),
    50: ("DEVICE_DISCONNECTED", "A device of the arm does not answer: check its cabling, restart the arm."),
    51: ("DEVICE_NOT_READY", "A device of the arm is not ready: wait, or restart the arm."),
    53: ("SAFETY_THRESHOLD_REACHED", "A safety threshold was reached (torque, temperature, protection zone?): "
                                     "find the cause in the Web App, then clear the faults."),
    54: ("INVALID_USER_SESSION_ACCESS", "This login may not make the call (or the session ended): check the "
                                        "user's permissions, then run the command again."),
    55: ("CONTROL_MANUAL_STOP", "The action was stopped (Stop, the e-stop or another program)."),
    56: ("CONTROL_OUTSIDE_WORKSPACE", "The target is outside the arm's workspace: re-plan the pose."),
    58: ("CONTROL_INVALID_DURATION", "The move is too fast for the arm: lower --speed-fraction."),
    60: ("CONTROL_LARGE_SPEED", "The move is too fast for the arm: lower --speed-fraction."),
    61: ("CONTROL_INVALID_ACCELERATION", "The move is too fast for the arm: lower --speed-fraction."),
    65: ("CONTROL_JOINT_POSITION_LIMIT", "A joint target is past its hard limit: re-plan the pose."),
    69: ("CONTROL_WRONG_STARTING_POINT", "The arm moved between planning and execution: re-plan from where it is."),
    75: ("WRONG_SERVOING_MODE", "The arm is in the wrong servoing mode: close any other program driving it."),
    130: ("SESSION_NOT_IN_CONTROL", "Another session has control of the arm: close it (Web App, other program)."),
    131: ("METHOD_TIMEOUT", "The arm did not finish the call in time: check it, then try again."),
    141: ("CONTROL_PERMISSION_DENIED", "This login may not move the arm: use a user with control permission."),
}
DEFAULT_ADVICE = "Check the arm's state and notifications in the Kinova Web App before trying again."

log = logging.getLogger("hardware.kortex")


class KortexError(RuntimeError):
    """Base of this module's errors."""


class KortexConnectionError(KortexError):
    """The transport, router or session could not be set up (or the API is missing)."""


class KortexDeviceError(KortexError):
    """The arm (or the Kortex client) refused a call. `code`, `sub_code` are Kortex's ErrorCodes and
    SubErrorCodes (None for a client timeout), `code_name`, `sub_name` their names, `description`
    the server's text."""

    def __init__(self, message: str, code: int | None = None, sub_code: int | None = None, code_name: str = "",
                 sub_name: str = "", description: str = ""):
        super().__init__(message)
        self.code, self.sub_code, self.code_name, self.sub_name = code, sub_code, code_name, sub_name
        self.description = description


class UnsafeMotionError(ValueError):
    """A requested motion failed the safety checks; nothing was sent. `violations` lists why."""

    def __init__(self, message: str, violations: list[str]):
        super().__init__(message)
        self.violations = list(violations)


class MotionFailed(KortexError):
    """The arm was commanded but the move did not complete as planned; Base.Stop() was sent."""


class MotionAborted(MotionFailed):
    """The controller reported ACTION_ABORT for our action."""


class MotionTimeout(MotionFailed):
    """No ACTION_END / ACTION_ABORT of our action within the timeout."""


class SignalInterrupt(KeyboardInterrupt):
    """SIGTERM or SIGHUP while connected (Ctrl-C stays a plain KeyboardInterrupt); `signum` says which."""

    def __init__(self, signum: int):
        super().__init__(f"{signal.Signals(signum).name} received")
        self.signum = int(signum)


class MotionInterrupted(KeyboardInterrupt):
    """Ctrl-C, SIGTERM or SIGHUP during a move; Base.Stop() was sent. Still a KeyboardInterrupt, so it ends
    the program; `signum` says which signal (exit status 128 + signum)."""

    def __init__(self, message: str, signum: int = signal.SIGINT):
        super().__init__(message)
        self.signum = int(signum)


def wrap_angle(angle):
    """Angles (rad, any shape) wrapped to [-π, π), as float64."""
    return wrap_radians(np.asarray(angle, float))


def _wrap180(degrees):
    return wrap_degrees(np.asarray(degrees, float))


# ------------------------------------------------------------------------------------------ credentials


@dataclasses.dataclass(frozen=True)
class Credentials:
    """Kortex login. The password never appears in repr/str (nor in logs or errors of this module)."""

    username: str
    password: str = dataclasses.field(repr=False)

    def __repr__(self) -> str:
        return f"Credentials(username={self.username!r}, password=<hidden>)"

    __str__ = __repr__


def load_credentials(config: str | os.PathLike | None = None) -> Credentials:
    """Credentials from ``$ARMEAR_KORTEX_USER`` + ``$ARMEAR_KORTEX_PASSWORD``, else a JSON file
    ``{"username": ..., "password": ...}`` at `config`, ``$ARMEAR_KORTEX_CONFIG`` or
    ``~/.config/armear/kortex.json`` (a warning if others can read it)."""
    user, password = os.environ.get(USER_ENV), os.environ.get(PASSWORD_ENV)
    if user is not None and password is not None:
        return Credentials(user, password)
    if (user is None) != (password is None):
        missing = PASSWORD_ENV if password is None else USER_ENV
        raise KortexConnectionError(f"{USER_ENV} and {PASSWORD_ENV} must be set together; {missing} is missing.")
    path = Path(config or os.environ.get(CONFIG_ENV) or DEFAULT_CONFIG).expanduser()
    if not path.is_file():
        raise KortexConnectionError(
            f"no Kortex credentials: set {USER_ENV} and {PASSWORD_ENV}, or write {path} as "
            '{"username": "...", "password": "..."} (chmod 600). The factory login is admin/admin.')
    if os.name == "posix" and path.stat().st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        log.warning("%s is readable by other users; chmod 600 it", path)
    try:
        entry = json.loads(path.read_text())
        return Credentials(str(entry["username"]), str(entry["password"]))
    except (ValueError, KeyError, TypeError) as error:  # the file's content is not echoed: it holds the password
        raise KortexConnectionError(f"{path} must be JSON with string fields 'username' and 'password' "
                                    f"({type(error).__name__}).") from None


# ------------------------------------------------------------------------------------------ the API bundle


@dataclasses.dataclass(frozen=True)
class KortexApi:
    """The pieces of `kortex_api` this package uses (the real modules, or a test fake)."""

    TCPTransport: type
    RouterClient: type
    RouterClientSendOptions: type
    SessionManager: type
    Session_pb2: object
    Base_pb2: object
    BaseClient: type
    DeviceManagerClient: type | None = None
    VisionConfigClient: type | None = None
    DeviceConfig_pb2: object | None = None
    VisionConfig_pb2: object | None = None
    KServerException: type | None = None
    KClientException: type | None = None
    Errors_pb2: object | None = None

    @property
    def errors(self) -> tuple[type, ...]:
        """The exception types a Kortex call raises: the server's and the client's errors, and timeouts."""
        return tuple(t for t in (self.KServerException, self.KClientException) if t is not None) + (TimeoutError,)


def _patch_collections() -> None:
    """kortex_api 2.x pins an old protobuf that uses `collections.MutableMapping` (gone in 3.10);
    Kinova's own examples apply this shim."""
    for name in ("MutableMapping", "MutableSequence", "Mapping", "Sequence"):
        if not hasattr(collections, name):
            setattr(collections, name, getattr(collections.abc, name))


def load_kortex_api() -> KortexApi:
    """Import `kortex_api` (Kinova's wheel) lazily; a clear error says how to install it."""
    _patch_collections()
    try:
        from kortex_api.autogen.client_stubs.BaseClientRpc import BaseClient
        from kortex_api.autogen.messages import Base_pb2, Errors_pb2, Session_pb2
        from kortex_api.Exceptions.KClientException import KClientException
        from kortex_api.Exceptions.KServerException import KServerException
        from kortex_api.RouterClient import RouterClient, RouterClientSendOptions
        from kortex_api.SessionManager import SessionManager
        from kortex_api.TCPTransport import TCPTransport
    except ImportError as error:
        raise KortexConnectionError(
            f"kortex_api could not be imported ({error}). It is not on PyPI: install Kinova's wheel "
            "(kortex_api-2.6.0.post3-py3-none-any.whl) with `pip install --no-deps` plus protobuf==3.20.* "
            "(hardware/README.md, 'Deploying to a Gen3').") from error
    vision = {}
    try:
        from kortex_api.autogen.client_stubs.DeviceManagerClientRpc import DeviceManagerClient
        from kortex_api.autogen.client_stubs.VisionConfigClientRpc import VisionConfigClient
        from kortex_api.autogen.messages import DeviceConfig_pb2, VisionConfig_pb2

        vision = dict(DeviceManagerClient=DeviceManagerClient, VisionConfigClient=VisionConfigClient,
                      DeviceConfig_pb2=DeviceConfig_pb2, VisionConfig_pb2=VisionConfig_pb2)
    except ImportError:
        log.info("kortex_api has no VisionConfig stubs; vision intrinsics fall back to the docs/gen3.md defaults")
    return KortexApi(TCPTransport, RouterClient, RouterClientSendOptions, SessionManager, Session_pb2, Base_pb2,
                     BaseClient, KServerException=KServerException, KClientException=KClientException,
                     Errors_pb2=Errors_pb2, **vision)


# ------------------------------------------------------------------------------------------ device errors


def _enum_name(enum, value, table: dict) -> str:
    try:
        return str(enum.Name(value))
    except (AttributeError, ValueError, TypeError):
        entry = table.get(value)
        return entry[0] if isinstance(entry, tuple) else entry or f"#{value}"


def _sub_code(error) -> int | None:
    """The SubErrorCodes value of a Kortex exception (both types keep an `error` Frame.Error), else None."""
    sub = getattr(getattr(error, "error", None), "error_sub_code", None)
    if sub is None and hasattr(error, "get_error_sub_code"):
        sub = error.get_error_sub_code()
    return None if sub is None else int(sub)


def _advice(sub_code: int | None) -> str:
    """What to do about a Kortex SubErrorCodes value (a sentence)."""
    return SUB_ERRORS.get(sub_code, ("", DEFAULT_ADVICE))[1]


def device_error(what: str, error: BaseException, errors_pb2=None) -> KortexDeviceError:
    """`KortexDeviceError` for a Kortex `KServerException` / `KClientException` or a client timeout raised
    while `what` (e.g. "reading the joint angles"): the server's code, sub-code, text and what to do."""
    if isinstance(error, TimeoutError):
        return KortexDeviceError(f"{what}: no answer from the arm ({error or 'timed out'}). Check the network link "
                                 "(ping the arm) and that the arm is on.", description=str(error))
    info = getattr(error, "error", None)
    code = getattr(info, "error_code", None)
    if code is None and hasattr(error, "get_error_code"):
        code = error.get_error_code()
    sub = _sub_code(error)
    description = str(getattr(info, "error_sub_string", "") or "").strip() or str(error).strip()
    code_name = _enum_name(getattr(errors_pb2, "ErrorCodes", None), code, ERROR_CODES) if code is not None else "?"
    sub_name = _enum_name(getattr(errors_pb2, "SubErrorCodes", None), sub, SUB_ERRORS) if sub is not None else "?"
    side = "the Kortex client failed" if code == 2 else "the arm refused it"
    return KortexDeviceError(f"{what}: {side} with {code_name}/{sub_name} (code {code}, sub-code {sub}): "
                             f"{description}. {_advice(sub)}", code, sub, code_name, sub_name, description)


# ------------------------------------------------------------------------------------------ signals

_HELD_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))
_EXIT_SIGNALS = tuple(s for s in _HELD_SIGNALS if s != signal.SIGINT)


def _raise_signal(signum, frame):
    raise SignalInterrupt(signum)


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _restore(handlers: dict) -> None:
    for signum, handler in handlers.items():
        signal.signal(signum, signal.SIG_DFL if handler is None else handler)


@contextlib.contextmanager
def _signals_held():
    """Hold SIGINT, SIGTERM and SIGHUP while the block runs (a Stop and a close must finish: a second Ctrl-C
    must not break them); yields the list of the signals that came meanwhile."""
    caught: list[int] = []
    previous = {}
    if _in_main_thread():
        for signum in _HELD_SIGNALS:
            previous[signum] = signal.signal(signum, lambda number, frame: caught.append(number))
    try:
        yield caught
    finally:
        _restore(previous)


# ------------------------------------------------------------------------------------------ settings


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
      max_turn_deg: the most one command turns a continuous joint; longer moves are split.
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


# ------------------------------------------------------------------------------------------ the arm


class KortexArm:
    """The Gen3 over the Kortex API; satisfies `armear_jax.pipeline.ArmBackend`.

    Args:
      ip, port: the arm (default 192.168.1.10:10000).
      credentials: `Credentials`, or None to `load_credentials()` at connect time.
      model: the `ArmModel` every motion is checked against (default `build_arm()`, built on first use).
      environment, margins: what `check_pose` / `check_trajectory` use at least (a move may pass stricter ones).
      settings: `KortexSettings`.
      api: a `KortexApi` (default: import kortex_api at connect time).

    Use as a context manager: ``with KortexArm() as arm: arm.move(*plan_trajectory(arm.joint_angles(), q))``.
    """

    def __init__(self, ip: str = DEFAULT_IP, port: int = TCP_PORT, credentials: Credentials | None = None,
                 model=None, environment: Environment = Environment(), margins: Margins = Margins(),
                 settings: KortexSettings = KortexSettings(), api: KortexApi | None = None):
        self.ip, self.port = ip, int(port)
        self.environment, self.margins, self.settings = environment, margins, settings
        self._credentials, self._model, self._api = credentials, model, api
        self._transport = self._router = self._session = self._base = None
        self._servoing_set = False
        self._signal_handlers: dict = {}
        self._waypoints_ok = True  # the API and firmware offer waypoint lists (until one says not)

    def __repr__(self) -> str:
        return f"KortexArm(ip={self.ip!r}, port={self.port}, connected={self.connected})"

    # ---------------------------------------------------------------- connection

    @property
    def connected(self) -> bool:
        return self._base is not None

    @property
    def api(self) -> KortexApi:
        if self._api is None:
            self._api = load_kortex_api()
        return self._api

    @property
    def model(self):
        if self._model is None:
            from armear_jax.arm.kinematics import build_arm

            self._model = build_arm()
        return self._model

    def connect(self) -> KortexArm:
        """Open the transport, router and session and make the Base client; undone on any failure.
        SIGTERM and SIGHUP raise `SignalInterrupt` from now until `close()`."""
        if self.connected:
            return self
        api = self.api
        credentials = self._credentials or load_credentials()
        try:
            self._transport = api.TCPTransport()
            self._router = api.RouterClient(self._transport, api.RouterClient.basicErrorCallback)
            self._transport.connect(self.ip, self.port)
            info = api.Session_pb2.CreateSessionInfo()
            info.username, info.password = credentials.username, credentials.password
            info.session_inactivity_timeout = self.settings.session_inactivity_timeout_ms
            info.connection_inactivity_timeout = self.settings.connection_inactivity_timeout_ms
            session = api.SessionManager(self._router)
            session.CreateSession(info)
            self._session = session
            self._base = api.BaseClient(self._router)
        except BaseException as error:
            self.close()
            if not isinstance(error, Exception):
                raise
            reason = (str(device_error("CreateSession", error, api.Errors_pb2)) if isinstance(error, api.errors)
                      else f"{type(error).__name__}: {error}")
            raise KortexConnectionError(f"could not connect to the Gen3 at {self.ip}:{self.port} as "
                                        f"{credentials.username!r}: {reason}") from error
        self._guard_signals()
        log.info("connected to the Gen3 at %s:%d as %r", self.ip, self.port, credentials.username)
        return self

    def close(self) -> None:
        """Close the session and disconnect (idempotent; errors are logged, not raised; signals are held
        meanwhile), then give SIGTERM and SIGHUP back their previous handlers."""
        with _signals_held() as caught:
            self._close_session()
        self._release_signals()
        if caught:
            raise SignalInterrupt(caught[0])

    def _close_session(self) -> None:
        if self._session is not None:
            try:
                options = self.api.RouterClientSendOptions()
                options.timeout_ms = 1000
                self._session.CloseSession(options)
            except Exception as error:  # closing must not mask the original error
                log.warning("CloseSession failed: %s", self._describe(error))
        if self._transport is not None:
            try:
                self._transport.disconnect()
            except Exception as error:
                log.warning("transport disconnect failed: %s", self._describe(error))
        self._transport = self._router = self._session = self._base = None
        self._servoing_set = False

    def __enter__(self) -> KortexArm:
        return self.connect()

    def __exit__(self, exc_type, exc, tb) -> bool:
        """Any exception leaving the block (a signal included) sends Base.Stop() first; the session is closed
        on every path, with signals held until it is."""
        with _signals_held() as caught:
            if exc_type is not None and self.connected:
                ok, message = self._send_stop(self._base)
                log.log(logging.INFO if ok else logging.ERROR, "leaving the session on %s: %s",
                        exc_type.__name__, message)
            self._close_session()
        self._release_signals()
        if caught and exc_type is None:
            raise SignalInterrupt(caught[0])
        return False

    def _guard_signals(self) -> None:
        if self._signal_handlers or not _in_main_thread():
            return
        for signum in _EXIT_SIGNALS:
            self._signal_handlers[signum] = signal.signal(signum, _raise_signal)

    def _release_signals(self) -> None:
        if _in_main_thread():
            _restore(self._signal_handlers)
            self._signal_handlers = {}

    def _require_connection(self):
        if not self.connected:
            raise KortexConnectionError("KortexArm is not connected; use `with KortexArm(...) as arm:` or connect().")
        return self._base

    def _rpc(self, what: str, call, *args, **kwargs):
        """One Kortex call; its errors become `KortexDeviceError` saying `what` failed."""
        try:
            return call(*args, **kwargs)
        except self.api.errors as error:
            raise device_error(what, error, self.api.Errors_pb2) from error

    def _options(self, timeout_s: float):
        """RouterClientSendOptions answering within `timeout_s` (Kortex's default waits 10 s)."""
        options = self.api.RouterClientSendOptions()
        options.timeout_ms = max(1, int(round(timeout_s * 1000)))
        return options

    def _describe(self, error: BaseException) -> str:
        if self._api is not None and isinstance(error, self._api.errors):
            return str(device_error(type(error).__name__, error, self._api.Errors_pb2))
        return f"{type(error).__name__}: {error}"

    # ---------------------------------------------------------------- state and kinematics

    def joint_angles_deg(self) -> np.ndarray:
        """Measured joint angles ``[7]`` in Kortex degrees ([0, 360)), ordered by joint identifier."""
        return self._read_deg(self._require_connection())

    def _read_deg(self, base) -> np.ndarray:
        """The measured angles, or `KortexDeviceError` if the arm does not answer within `read_timeout_s`."""
        timeout = self.settings.read_timeout_s
        measured = self._rpc(f"reading the joint angles (GetMeasuredJointAngles, {timeout:g} s timeout)",
                             base.GetMeasuredJointAngles, options=self._options(timeout))
        entries = sorted(measured.joint_angles, key=lambda a: a.joint_identifier)
        if [a.joint_identifier for a in entries] != list(range(NUM_JOINTS)):
            raise KortexError(f"GetMeasuredJointAngles returned joints {[a.joint_identifier for a in entries]}; "
                              f"expected identifiers 0-{NUM_JOINTS - 1} (Gen3 7-DoF).")
        return np.array([float(a.value) for a in entries])

    def joint_angles(self) -> np.ndarray:
        """Measured joint angles ``[7]`` in radians, wrapped to [-π, π) (the library's convention)."""
        return kortex_degrees_to_radians(self.joint_angles_deg())

    def _joint_angles_message(self, q):
        message = self.api.Base_pb2.JointAngles()
        for i, value in enumerate(radians_to_kortex_degrees(_as_q(q, "q"))):
            angle = message.joint_angles.add()
            angle.joint_identifier, angle.value = i, float(value)
        return message

    def kinova_forward_kinematics(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Kinova's ComputeForwardKinematics at `q` ``[7]`` rad -> tool (position ``[3]`` m, rotation ``[3, 3]``).
        The tool pose includes the arm's configured tool_transform."""
        base = self._require_connection()
        pose = self._rpc("ComputeForwardKinematics", base.ComputeForwardKinematics, self._joint_angles_message(q))
        return kortex_to_pose({k: float(getattr(pose, k)) for k in ("x", "y", "z", "theta_x", "theta_y", "theta_z")})

    def kinova_inverse_kinematics(self, position, rotation, guess) -> np.ndarray:
        """Kinova's ComputeInverseKinematics: tool pose (``[3]`` m, ``[3, 3]``) near `guess` ``[7]`` rad
        -> q ``[7]`` rad."""
        base = self._require_connection()
        data = self.api.Base_pb2.IKData()
        for key, value in pose_to_kortex(position, rotation).items():
            setattr(data.cartesian_pose, key, float(value))
        for i, value in enumerate(radians_to_kortex_degrees(_as_q(guess, "guess"))):
            angle = data.guess.joint_angles.add()
            angle.joint_identifier, angle.value = i, float(value)
        result = self._rpc("ComputeInverseKinematics", base.ComputeInverseKinematics, data)
        degrees = [a.value for a in sorted(result.joint_angles, key=lambda a: a.joint_identifier)]
        return kortex_degrees_to_radians(degrees)

    def forward_kinematics(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Our FK (`armear_jax.arm.forward_kinematics`): end_effector_link (position ``[3]``, rotation ``[3, 3]``)."""
        import jax.numpy as jnp

        from armear_jax.arm.kinematics import forward_kinematics

        frames = forward_kinematics(self.model, jnp.asarray(_as_q(q, "q"), self.model.chain.body_pos.dtype))
        return np.asarray(frames.end_effector_position, float), np.asarray(frames.end_effector_rotation, float)

    def inverse_kinematics(self, position, rotation, guess) -> np.ndarray:
        """Our IK (`armear_jax.arm.solve_ik`, full orientation, one start at `guess` ``[7]``) -> q ``[7]`` rad;
        `KortexError` if it does not converge."""
        import jax.numpy as jnp

        from armear_jax.arm.ik import IkStatus, IkTarget, solve_ik

        dtype = self.model.chain.body_pos.dtype
        result = solve_ik(self.model, IkTarget(jnp.asarray(position, dtype), jnp.asarray(rotation, dtype)),
                          jnp.asarray(_as_q(guess, "guess"), dtype)[None])
        if int(result.status) != IkStatus.SUCCESS:
            raise KortexError(f"our IK did not converge ({IkStatus(int(result.status)).name}, "
                              f"{float(result.position_error) * 1000:.1f} mm off).")
        return np.asarray(result.q, float)

    def fk_discrepancy(self, q=None) -> dict[str, float]:
        """Kinova's tool pose against our end_effector_link at `q` (default: the measured angles):
        ``{"position_m", "rotation_deg"}``. Near zero with no tool_transform set; check it first."""
        q = self.joint_angles() if q is None else _as_q(q, "q")
        (p_kinova, r_kinova), (p_ours, r_ours) = self.kinova_forward_kinematics(q), self.forward_kinematics(q)
        cos = np.clip((np.trace(r_kinova.T @ r_ours) - 1) / 2, -1.0, 1.0)
        return {"position_m": float(np.linalg.norm(p_kinova - p_ours)),
                "rotation_deg": float(np.degrees(np.arccos(cos)))}

    def vision_intrinsics(self):
        """(colour, depth `Intrinsics`, depth units in m) from the vision module's VisionConfig service
        (`hardware.vision_streams.read_intrinsics`; reads only)."""
        from hardware.vision_streams import read_intrinsics

        self._require_connection()
        return self._rpc("reading the vision intrinsics (VisionConfig)", read_intrinsics, self.api, self._router)

    # ---------------------------------------------------------------- faults and stop

    def clear_faults(self) -> None:
        """Base.ClearFaults(): clears the arm's faults *and releases an emergency stop* (Kinova: "Clears robot
        stop. Robot is permitted to move again."). Only once the cause is fixed and the cell is safe."""
        base = self._require_connection()
        self._rpc("ClearFaults", base.ClearFaults)
        log.warning("ClearFaults sent: faults cleared and any emergency stop released")

    def stop(self) -> None:
        """Base.Stop() now, retried (`KortexSettings.stop_attempts`); `KortexDeviceError` if it never got through."""
        ok, message = self._send_stop(self._require_connection())
        if not ok:
            raise KortexDeviceError(message)

    def _send_stop(self, base) -> tuple[bool, str]:
        """Base.Stop(), tried until accepted; a refusal because the arm is not moving counts as stopped."""
        failures = []
        for attempt in range(self.settings.stop_attempts):
            try:
                base.Stop(options=self._options(self.settings.stop_timeout_s))
                return True, "Base.Stop() was sent" + (f" (attempt {attempt + 1})" if attempt else "")
            except Exception as error:  # we are already failing: try again, then say so
                if self._api is not None and isinstance(error, self._api.errors) and \
                        _sub_code(error) == ROBOT_NOT_MOVING:
                    return True, "Base.Stop() was sent (the arm was not moving)"
                failures.append(self._describe(error))
                log.error("Base.Stop() failed (attempt %d): %s", attempt + 1, failures[-1])
                if attempt + 1 < self.settings.stop_attempts:
                    time.sleep(self.settings.stop_retry_s)
        return False, (f"Base.Stop() FAILED {len(failures)} times ({failures[-1]}): USE THE EMERGENCY STOP")

    def _stop_motion(self, base, tracker: _ActionTracker | None = None) -> str:
        """Base.Stop() with signals held. With a `tracker` whose action may still start, listen `stop_grace_s`
        after each Stop (longer while the arm is still preprocessing one of ours): an ACTION_START of our
        action type that comes meanwhile is stopped again, since Kortex may not stop an action that has not
        started yet (ros_kortex's trajectory server sends Stop only after ACTION_START)."""
        with _signals_held():
            seen = tracker.starts_seen() if tracker is not None else 0
            ok, message = self._send_stop(base)
            if tracker is None or not tracker.may_start:
                return message
            for _ in range(MAX_RESTOPS):
                if not self._a_start_comes(tracker, seen):
                    break
                seen = tracker.starts_seen()
                ok, message = self._send_stop(base)
                message += " (again: an action of ours started after the Stop)"
        return message

    def _a_start_comes(self, tracker: _ActionTracker, seen: int) -> bool:
        """Whether more than `seen` ACTION_STARTs of our action type come within `stop_grace_s`, or while the arm
        still preprocesses one of ours (at most `timeout_margin_s`)."""
        now = time.monotonic()
        end, longest = now + self.settings.stop_grace_s, now + max(self.settings.stop_grace_s,
                                                                   self.settings.timeout_margin_s)
        while True:
            if tracker.wait_for_start(seen, max(0.0, end - time.monotonic())):
                return True
            if not tracker.preprocessing() or time.monotonic() >= longest:
                return False
            end = min(longest, time.monotonic() + self.settings.poll_s)

    # ---------------------------------------------------------------- motion

    def move(self, times, waypoints, environment: Environment | None = None, margins: Margins | None = None) -> None:
        """Execute a checked straight joint-space trajectory ``times [K]``, ``waypoints [K, 7]`` (rad).

        `environment`, `margins`: what the caller planned against (the pipeline passes its own, the talker
        included); they are checked again here, made no weaker than the arm's `environment` / `margins`.
        A continuous joint turning more than ``max_turn_deg`` splits the move into `parts_for(delta)` parts.

        Raises:
          ValueError: bad shapes, waypoints not starting at the measured pose, or not a straight line.
          UnsafeMotionError: a ValueError whose `violations` say which check failed; nothing was sent.
          KortexDeviceError: a Kortex call failed before anything was sent.
          MotionAborted / MotionTimeout / MotionFailed: the arm was commanded and Base.Stop() was sent.
          MotionInterrupted: Ctrl-C, SIGTERM or SIGHUP during the move (Base.Stop() was sent).
        """
        base = self._require_connection()
        times, waypoints = _as_trajectory(times, waypoints)
        measured = self._read_deg(base)
        self._check_start(kortex_degrees_to_radians(measured), waypoints[0])
        delta = _straight_line_delta(waypoints, self.settings.path_tolerance_deg)
        self._check_safety(waypoints[-1], waypoints, environment, margins)
        if np.max(np.abs(np.rad2deg(delta))) < 1e-3:
            log.info("move: already at the goal; nothing sent")
            return
        parts = self.parts_for(delta)
        planned_s = float(times[-1] - times[0]) / parts
        for k in range(parts):
            start = waypoints[0] + delta * (k / parts)
            self._move_part(base, start, delta / parts, self.duration_for(delta / parts, planned_s), k, parts,
                            measured if k == 0 else None)

    def parts_for(self, delta) -> int:
        """How many commands a move by `delta` ``[7]`` rad is split into: enough that no continuous joint turns
        more than ``max_turn_deg - turn_tolerance_deg`` per part (the value sent adds at most the start offset,
        within `turn_tolerance_deg`, so no command turns one more than ``max_turn_deg``)."""
        cap = self.settings.max_turn_deg - self.settings.turn_tolerance_deg
        turn = float(np.max(np.abs(np.rad2deg(np.asarray(delta, float)))[CONTINUOUS]))
        return max(1, int(np.ceil(turn / cap - 1e-9)))

    def duration_for(self, delta, planned_s: float) -> float:
        """The duration sent for joint displacement `delta` ``[7]`` rad: the planned one, stretched so that no
        joint's *peak* speed exceeds ``max_speed_fraction`` of its limit for a velocity profile peaking at most
        ``profile_peak_factor`` times its mean, and at least ``min_duration_s``."""
        velocity = np.array([j.velocity for j in JOINTS]) * self.settings.max_speed_fraction
        slowest = self.settings.profile_peak_factor * float(np.max(np.abs(np.asarray(delta, float)) / velocity))
        return max(planned_s, slowest, self.settings.min_duration_s)

    def _move_part(self, base, start, delta, duration: float, k: int, parts: int, measured=None) -> None:
        """Part `k` of `parts`, from `start` by `delta` rad: measured (unless given), checked, validated, read
        once more just before sending, sent, followed and verified. A refusal before sending is raised as it
        is for the first part, as MotionFailed (the arm stopped between parts) for a later one."""
        goal, label = start + delta, "" if parts == 1 else f"part {k + 1} of {parts}: "
        try:
            if measured is None:
                measured = self._read_deg(base)
                self._check_start(kortex_degrees_to_radians(measured), start)
            target = joint_targets_deg(measured, delta, goal)
            command = self._command(base, target, delta, duration)
            now = self._read_deg(base)  # the checks and the validation took a while: where is the arm now?
            latest = joint_targets_deg(now, delta, goal)
            _check_turns(latest, now, np.rad2deg(delta), self.settings.turn_tolerance_deg, self.settings.max_turn_deg)
            if not np.array_equal(latest, target):  # a continuous joint's reading crossed 0/360 meanwhile
                command = self._command(base, latest, delta, duration)
        except (ValueError, KortexDeviceError) as error:
            if k == 0:
                raise
            raise MotionFailed(f"{label}refused after {k} of {parts} parts were executed: {error}; "
                               f"{self._stop_motion(base)}") from error
        self._execute(base, command, duration, now, np.rad2deg(delta), goal, label)

    def _check_start(self, q_now, first):
        off = np.rad2deg(np.abs(wrap_angle(first - q_now)))
        if np.max(off) > self.settings.start_tolerance_deg:
            raise ValueError(
                f"a move must start at the current pose: waypoint 0 is {np.round(np.rad2deg(first), 2).tolist()} deg, "
                f"the arm is at {np.round(np.rad2deg(q_now), 2).tolist()} deg (joint {int(np.argmax(off)) + 1} is "
                f"{np.max(off):.2f} deg off; tolerance {self.settings.start_tolerance_deg} deg). Re-plan from "
                "arm.joint_angles().")

    def _check_safety(self, goal, waypoints, environment=None, margins=None):
        margins = _strictest_margins(self.margins, margins)
        dense = _densify(waypoints, np.deg2rad(self.settings.check_step_deg))
        for env in _strictest_environments(self.environment, environment):
            report = check_pose(self.model, goal, env, margins)
            if not report.ok:
                raise UnsafeMotionError("refused, nothing sent: the goal pose is unsafe: " +
                                        "; ".join(report.violations), report.violations)
            report = check_trajectory(self.model, dense, env, margins)
            if not report.ok:
                raise UnsafeMotionError("refused, nothing sent: the trajectory is unsafe: " +
                                        "; ".join(report.violations), report.violations)

    def _command(self, base, target_deg, delta, duration: float) -> _Command:
        """The command for `target_deg`: the waypoint list the arm's ValidateWaypointList accepted, to be executed
        as it is; a reach_joint_angles action where the API or firmware has no waypoint lists."""
        pb = self.api.Base_pb2
        if self._waypoints_offered(base):
            waypoints = self._waypoint_list(target_deg, duration)
            if self._validate(base, waypoints):
                return _Command("ExecuteWaypointTrajectory", base.ExecuteWaypointTrajectory, waypoints,
                                getattr(pb, "EXECUTE_WAYPOINT_LIST", EXECUTE_WAYPOINT_LIST), target_deg)
        return _Command("ExecuteAction", base.ExecuteAction, self._action(target_deg, delta, duration),
                        getattr(pb, "REACH_JOINT_ANGLES", REACH_JOINT_ANGLES), target_deg)

    def _waypoints_offered(self, base) -> bool:
        missing = [name for name in ("ValidateWaypointList", "ExecuteWaypointTrajectory") if not hasattr(base, name)]
        missing += [] if hasattr(self.api.Base_pb2, "WaypointList") else ["Base_pb2.WaypointList"]
        if missing:
            self._not_offered(f"this kortex_api has no {' or '.join(missing)}")
        return self._waypoints_ok

    def _waypoint_list(self, target_deg, duration: float):
        """One angular waypoint, the goal, reached in `duration` s (as in Kinova's 110-Waypoints example)."""
        waypoints = self.api.Base_pb2.WaypointList()
        waypoints.duration, waypoints.use_optimal_blending = 0.0, False
        waypoint = waypoints.waypoints.add()
        waypoint.name = "armear goal"
        waypoint.angular_waypoint.angles.extend([float(v) for v in target_deg])
        waypoint.angular_waypoint.duration = float(duration)
        return waypoints

    def _validate(self, base, waypoints) -> bool:
        """The arm's ValidateWaypointList: True if it accepts `waypoints`, False where the firmware does not offer
        it; UnsafeMotionError (nothing sent) naming each error it reports."""
        pb = self.api.Base_pb2
        try:
            report = base.ValidateWaypointList(waypoints)
        except self.api.errors as error:
            if _sub_code(error) in NOT_OFFERED:
                self._not_offered(f"the firmware does not offer ValidateWaypointList ({NOT_OFFERED[_sub_code(error)]})")
                return False
            raise device_error("refused, nothing sent: ValidateWaypointList", error, self.api.Errors_pb2) from error
        elements = list(report.trajectory_error_report.trajectory_error_elements)
        if elements:
            found = [_describe_trajectory_error(pb, e) for e in elements]
            raise UnsafeMotionError("refused, nothing sent: the arm's ValidateWaypointList rejects the move: " +
                                    "; ".join(found), found)
        return True

    def _not_offered(self, why: str) -> None:
        if self._waypoints_ok:
            log.warning("%s; moves are sent as reach_joint_angles actions, checked by armear's checks only", why)
        self._waypoints_ok = False

    def _action(self, target_deg, delta, duration: float):
        pb = self.api.Base_pb2
        action = pb.Action()
        action.name = "armear move"
        action.application_data = ""
        action.handle.action_type = getattr(pb, "REACH_JOINT_ANGLES", REACH_JOINT_ANGLES)
        target = action.reach_joint_angles
        for i, value in enumerate(target_deg):
            angle = target.joint_angles.joint_angles.add()
            angle.joint_identifier, angle.value = i, float(value)
        if self.settings.constraint == "duration":
            target.constraint.type = getattr(pb, "JOINT_CONSTRAINT_DURATION", JOINT_CONSTRAINT_DURATION)
            target.constraint.value = float(duration)
        else:
            target.constraint.type = getattr(pb, "JOINT_CONSTRAINT_SPEED", JOINT_CONSTRAINT_SPEED)
            target.constraint.value = float(np.max(np.abs(np.rad2deg(delta))) / duration)
        return action

    def _ensure_servoing(self, base):
        if self._servoing_set:
            return
        pb = self.api.Base_pb2
        mode = pb.ServoingModeInformation()
        mode.servoing_mode = getattr(pb, "SINGLE_LEVEL_SERVOING", SINGLE_LEVEL_SERVOING)
        self._rpc("SetServoingMode", base.SetServoingMode, mode)
        self._servoing_set = True

    def _execute(self, base, command: _Command, duration: float, start_deg, delta_deg, goal, label: str = "") -> None:
        pb = self.api.Base_pb2
        tracker = _ActionTracker(pb, command.action_type)
        track = _Track(start_deg, delta_deg, self.settings.track_tolerance_deg)
        timeout = self.settings.timeout_factor * duration + self.settings.timeout_margin_s
        handle, problem, measured = None, None, None
        try:
            self._ensure_servoing(base)
            handle = self._rpc("subscribing to action notifications", base.OnNotificationActionTopic, tracker,
                               pb.NotificationOptions())
            log.info("move: %s%s [%s] deg over %.2f s", label, command.name,
                     ", ".join(f"{v:.2f}" for v in command.target_deg), duration)
            tracker.arm()  # before the call: its ACTION_START may come before the call returns
            self._send(command, tracker)
            outcome = self._follow(base, tracker, track, timeout)
            if outcome == "end":
                problem, measured = self._arrival_problem(base, goal, track)
            stopped = "" if outcome == "end" and problem is None else self._stop_motion(base, tracker)
        except KeyboardInterrupt as error:
            signum = getattr(error, "signum", signal.SIGINT)
            stopped = self._stop_motion(base, tracker)
            what = "Ctrl-C" if signum == signal.SIGINT else signal.Signals(signum).name
            raise MotionInterrupted(f"{label}move interrupted by {what}; {stopped}", signum) from error
        except Exception as error:
            stopped = self._stop_motion(base, tracker)
            raise MotionFailed(f"{label}move failed: {error}; {stopped}") from error
        finally:
            self._unsubscribe(base, handle)
        self._raise_for(outcome, tracker, stopped, label, timeout, duration, problem, measured)

    def _send(self, command: _Command, tracker: _ActionTracker) -> None:
        try:
            self._rpc(command.name, command.call, command.message)
        except KortexDeviceError as error:
            if error.code not in (None, 2):  # the arm answered and refused: no action of ours will start
                tracker.refused()
            raise

    def _raise_for(self, outcome, tracker, stopped, label, timeout, duration, problem, measured) -> None:
        """Raise what the move's `outcome` (and the arrival `problem`) calls for; nothing for a clean END."""
        if outcome == "timeout":
            raise MotionTimeout(f"{label}no ACTION_END or ACTION_ABORT of our action within {timeout:.1f} s (planned "
                                f"{duration:.2f} s{tracker.unseen()}); {stopped}")
        if outcome == "abort":
            details = int(getattr(tracker.notification, "abort_details", 0) or 0)
            name = _enum_name(getattr(self.api.Errors_pb2, "SubErrorCodes", None), details, SUB_ERRORS)
            raise MotionAborted(f"{label}the controller aborted the move (ACTION_ABORT, {name} = {details}: "
                                f"{_advice(details)}); {stopped}. Check the arm's state (faults, protection "
                                "zones); clear_faults() once the cause is fixed.")
        if outcome != "end":  # another action started, or a joint left its planned range
            raise MotionFailed(f"{label}{tracker.detail}; {stopped}")
        if problem:
            raise MotionFailed(f"{label}{problem}; {stopped}. The arm is at "
                               f"{np.round(_wrap180(measured), 2).tolist()} deg; re-plan from there.")

    @staticmethod
    def _unsubscribe(base, handle) -> None:
        if handle is None:
            return
        try:
            base.Unsubscribe(handle)
        except Exception as error:  # must not mask the move's own outcome
            log.warning("Unsubscribe failed: %s: %s", type(error).__name__, error)

    def _follow(self, base, tracker: _ActionTracker, track: _Track, timeout: float) -> str:
        """Wait for our action's END / ABORT, reading the joint angles every `monitor_s`; the outcome."""
        now = time.monotonic()
        deadline, next_check = now + timeout, now + self.settings.monitor_s
        while not tracker.done.wait(max(0.0, min(self.settings.poll_s, deadline - now))):
            now = time.monotonic()
            if now >= deadline:
                return "timeout"
            if now >= next_check:
                problem = track.update(self._read_deg(base))
                if problem:
                    tracker.finish("off_track", problem)
                next_check = now + self.settings.monitor_s
        return tracker.outcome

    def _arrival_problem(self, base, goal, track: _Track) -> tuple[str | None, np.ndarray]:
        """After our END: what is wrong with where the arm is (None if it is at the goal), and the angles read."""
        measured = self._read_deg(base)
        problem = track.update(measured)
        off = np.rad2deg(np.abs(wrap_angle(kortex_degrees_to_radians(measured) - goal)))
        if problem is None and np.max(off) > self.settings.goal_tolerance_deg:
            j = int(np.argmax(off))
            problem = (f"the arm reported ACTION_END but joint {j + 1} is {off[j]:.2f} deg from the planned goal "
                       f"(tolerance {self.settings.goal_tolerance_deg} deg)")
        return problem, measured


@dataclasses.dataclass(frozen=True)
class _Command:
    """What is sent for one part: the Base call's name and bound method, its message, the action type its
    notifications carry, and the joint values (deg)."""

    name: str
    call: object
    message: object
    action_type: int
    target_deg: np.ndarray


class _ActionTracker:
    """Our action, followed on the action topic (which carries every session's notifications).

    The first ACTION_START of `action_type` after `arm()` is ours; then only that action's END or ABORT
    counts. Another ACTION_START meanwhile means another action took over (outcome "foreign"). An ABORT
    or PREPROCESS_ABORT of `action_type` before any START is taken as ours refused. ACTION_STARTs of
    `action_type` are counted whatever the outcome, so that `KortexArm._stop_motion` can stop one that
    comes after a Stop; `preprocessing()` says whether one of that type is still being preprocessed."""

    def __init__(self, pb, action_type: int):
        self.START, self.END = getattr(pb, "ACTION_START", ACTION_START), getattr(pb, "ACTION_END", ACTION_END)
        self.ABORT = getattr(pb, "ACTION_ABORT", ACTION_ABORT)
        self.PRE_START = getattr(pb, "ACTION_PREPROCESS_START", ACTION_PREPROCESS_START)
        self.PRE_ABORT = getattr(pb, "ACTION_PREPROCESS_ABORT", ACTION_PREPROCESS_ABORT)
        self.kind, self._types = int(action_type), getattr(pb, "ActionType", None)
        self.done = threading.Event()
        self._changed = threading.Condition()
        self.armed = self.may_start = False
        self.ours: tuple[int, int] | None = None
        self.outcome: str | None = None
        self.detail = ""
        self.notification = None
        self.starts = self.ignored = 0
        self._preprocessing: set[int] = set()

    def arm(self) -> None:
        with self._changed:
            self.armed = self.may_start = True

    def refused(self) -> None:
        """The arm refused the call: no action of ours will start."""
        with self._changed:
            self.may_start = False

    def starts_seen(self) -> int:
        with self._changed:
            return self.starts

    def wait_for_start(self, seen: int, timeout: float) -> bool:
        """Whether more than `seen` ACTION_STARTs of our type have come, waiting up to `timeout` s."""
        with self._changed:
            return self._changed.wait_for(lambda: self.starts > seen, timeout)

    def preprocessing(self) -> bool:
        with self._changed:
            return bool(self._preprocessing)

    def unseen(self) -> str:
        """For a timeout message: that our ACTION_START never came, if so."""
        if self.ours is not None:
            return ""
        return (f"; no ACTION_START of a {_enum_name(self._types, self.kind, {})} action came, {self.ignored} "
                "other notifications did")

    def finish(self, outcome: str, detail: str = "", notification=None) -> None:
        with self._changed:
            self._finish(outcome, detail, notification)

    def _finish(self, outcome, detail, notification):
        if self.outcome is None:
            self.outcome, self.detail, self.notification = outcome, detail, notification
            self.done.set()

    def __call__(self, notification) -> None:
        event, handle = notification.action_event, notification.handle
        key = (int(handle.identifier), int(handle.action_type))
        with self._changed:
            if not self.armed:
                self.ignored += 1
            elif event == self.START:
                self._on_start(key, notification)
            elif event == self.PRE_START and key[1] == self.kind:
                self._preprocessing.add(key[0])
            elif event in (self.END, self.ABORT, self.PRE_ABORT):
                self._on_end(event, key, notification)
            else:
                self.ignored += 1

    def _on_start(self, key, notification):
        self._preprocessing.discard(key[0])
        if key[1] == self.kind:
            self.starts += 1
            self._changed.notify_all()
        if self.outcome is not None or key == self.ours:
            return
        if self.ours is None and key[1] == self.kind:
            self.ours = key
            return
        kind = _enum_name(self._types, key[1], {})
        self._finish("foreign", f"another action ({kind} #{key[0]}) started during our move (Web App, joystick or "
                                "another program?)", notification)

    def _on_end(self, event, key, notification):
        if key[1] == self.kind:
            self._preprocessing.discard(key[0])
        if self.outcome is None and key == self.ours and event != self.PRE_ABORT:
            self._finish("end" if event == self.END else "abort", "", notification)
        elif self.outcome is None and self.ours is None and key[1] == self.kind and event != self.END:
            self._finish("abort", "", notification)  # refused before it started
        else:
            self.ignored += 1
            log.debug("ignored a notification of another action: event %s, action %s", event, key)


class _Track:
    """Each joint's change since the start, unwrapped reading by reading, kept within the planned range
    ``[min(0, Δ), max(0, Δ)]`` ± tolerance."""

    def __init__(self, start_deg, delta_deg, tolerance_deg: float):
        self.previous, self.delta = np.asarray(start_deg, float), np.asarray(delta_deg, float)
        self.moved = np.zeros(NUM_JOINTS)
        self.low = np.minimum(0.0, self.delta) - tolerance_deg
        self.high = np.maximum(0.0, self.delta) + tolerance_deg
        self.tolerance = tolerance_deg

    def update(self, measured_deg) -> str | None:
        measured = np.asarray(measured_deg, float)
        self.moved = self.moved + _wrap180(measured - self.previous)
        self.previous = measured
        bad = np.flatnonzero((self.moved < self.low) | (self.moved > self.high))
        if bad.size == 0:
            return None
        j = int(bad[0])
        return (f"joint {j + 1} turned {self.moved[j]:+.1f} deg where the plan turns it {self.delta[j]:+.1f} deg "
                f"(tolerance {self.tolerance} deg): the arm is not following the planned path")


# ------------------------------------------------------------------------------------------ helpers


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


def _check_turns(target_deg, measured_deg, delta_deg, tolerance_deg: float, max_turn_deg: float) -> None:
    """Just before sending: each joint's value minus its latest measured angle must be the planned change to
    `tolerance_deg` (literally for a continuous joint, within [-180, 180) for a limited one), and no
    continuous joint may be sent more than `max_turn_deg` from where it is (up to there, a firmware taking
    the short way round and one taking the literal value turn it alike). ValueError (nothing sent) otherwise."""
    target, measured, delta = np.asarray(target_deg, float), np.asarray(measured_deg, float), np.asarray(delta_deg)
    turn = np.where(CONTINUOUS, target - measured, _wrap180(target) - _wrap180(measured))
    off = np.abs(turn - delta)
    if np.max(off) > tolerance_deg:
        j = int(np.argmax(off))
        raise ValueError(f"refused, nothing sent: joint {j + 1} would be sent {target[j]:.2f} deg from a measured "
                         f"{measured[j]:.2f} deg, a turn of {turn[j]:+.2f} deg where the plan turns it "
                         f"{delta[j]:+.2f} deg (tolerance {tolerance_deg} deg): did the arm move since the checks? "
                         "Re-plan from where it is.")
    big = np.flatnonzero(CONTINUOUS & (np.abs(turn) > max_turn_deg))
    if big.size:
        j = int(big[0])
        raise ValueError(f"refused, nothing sent: joint {j + 1} would be sent {target[j]:.2f} deg from a measured "
                         f"{measured[j]:.2f} deg, a turn of {turn[j]:+.2f} deg: one command turns a continuous joint "
                         f"at most {max_turn_deg} deg (a firmware taking the short way might go the other way "
                         "round). Split the move (KortexArm.move does).")


def _strictest_environments(own: Environment, given: Environment | None) -> list[Environment]:
    """`given` made no weaker than `own`: each bound the stricter of the two; one environment per talker."""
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


def _strictest_margins(own: Margins, given: Margins | None) -> Margins:
    if given is None:
        return own
    return Margins(**{f.name: max(getattr(own, f.name), getattr(given, f.name)) for f in dataclasses.fields(Margins)})


def _describe_trajectory_error(pb, element) -> str:
    kind = _enum_name(getattr(pb, "TrajectoryErrorType", None), element.error_type, {})
    text = (f"{kind} at joint {element.index + 1}: {element.error_value:g} (allowed {element.min_value:g} to "
            f"{element.max_value:g})")
    return text + (f": {element.message}" if element.message else "")


def _as_q(q, name: str) -> np.ndarray:
    q = np.asarray(q, float)
    if q.shape != (NUM_JOINTS,) or not np.all(np.isfinite(q)):
        raise ValueError(f"`{name}` must be [7] finite joint angles in radians; got shape {q.shape}.")
    return q


def _as_trajectory(times, waypoints) -> tuple[np.ndarray, np.ndarray]:
    """Validate ``times [K]`` and ``waypoints [K, 7]``; errors name the first bad entry."""
    waypoints, times = np.asarray(waypoints, float), np.asarray(times, float)
    if waypoints.ndim != 2 or waypoints.shape[1] != NUM_JOINTS or len(waypoints) < 1:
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


def _straight_line_delta(waypoints: np.ndarray, tolerance_deg: float) -> np.ndarray:
    """The joint displacement ``[7]`` of a straight joint-space trajectory; ValueError if the waypoints
    leave that line, or a continuous joint turns more than 180° (the long way round to its goal)."""
    delta = waypoints[-1] - waypoints[0]
    long_way = np.flatnonzero(CONTINUOUS & (np.abs(delta) > np.pi + 1e-9))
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
        raise ValueError(f"KortexArm executes a straight joint-space move from the first waypoint to the last; "
                         f"waypoint {k} is {off[k]:.2f} deg off that line (tolerance {tolerance_deg} deg). Pass a "
                         "straight trajectory (plan_trajectory) or split the move.")
    return delta


def _densify(waypoints: np.ndarray, step: float) -> np.ndarray:
    """The waypoints ``[K, 7]`` with points added so no joint moves more than `step` rad between rows."""
    rows = [waypoints[:1]]
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
        rows.append(a[None] + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a)[None])
    return np.concatenate(rows)
