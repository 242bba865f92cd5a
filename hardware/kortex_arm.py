"""`KortexArm`: the real Gen3 behind the pipeline's `ArmBackend` (docs/gen3.md §5).

Kinova's `kortex_api` is not on PyPI (see hardware/README.md); it is imported only when a
connection is made, or injected as a `KortexApi` bundle (the tests use an in-process fake).

Connection: TCP port 10000, ``TCPTransport`` + ``RouterClient`` + ``SessionManager.CreateSession``
with credentials from ``ARMEAR_KORTEX_USER`` / ``ARMEAR_KORTEX_PASSWORD`` or a JSON config file,
never printed, logged or shown in a repr. The session is closed on every path (use ``with``).

Motion: `move(times, waypoints)` takes the straight joint-space trajectory of
`armear_jax.arm.safety.plan_trajectory`, checks the goal (`check_pose`) and every waypoint
(`check_trajectory`) *before anything is sent*, then executes the final waypoint as one Kortex
``reach_joint_angles`` action under a duration (or speed) constraint no faster than
``max_speed_fraction`` of each joint's limit, and waits for ACTION_END / ACTION_ABORT. Abort,
timeout, any exception and Ctrl-C send ``Base.Stop()`` and raise.

Units: Kortex speaks degrees (measured joint angles in [0, 360)); this module speaks radians
``[7]`` in the library's convention (`armear_jax.arm.kortex`).
"""

from __future__ import annotations

import collections
import collections.abc
import dataclasses
import json
import logging
import os
import stat
import threading
import time
from pathlib import Path

import numpy as np

from armear_jax.arm.gen3 import JOINTS
from armear_jax.arm.kortex import (kortex_degrees_to_radians, kortex_to_pose, pose_to_kortex,
                                   radians_to_kortex_degrees)
from armear_jax.arm.safety import Environment, Margins, check_pose, check_trajectory

__all__ = ["DEFAULT_IP", "TCP_PORT", "Credentials", "load_credentials", "KortexApi", "load_kortex_api",
           "KortexSettings", "KortexArm", "KortexError", "KortexConnectionError", "UnsafeMotionError",
           "MotionAborted", "MotionTimeout", "MotionFailed", "MotionInterrupted", "wrap_angle"]

DEFAULT_IP = "192.168.1.10"  # docs/gen3.md §5: the factory address
TCP_PORT = 10000  # configuration / high-level API port
USER_ENV, PASSWORD_ENV, CONFIG_ENV = "ARMEAR_KORTEX_USER", "ARMEAR_KORTEX_PASSWORD", "ARMEAR_KORTEX_CONFIG"
DEFAULT_CONFIG = Path("~/.config/armear/kortex.json")
NUM_JOINTS = 7
ACTION_END, ACTION_ABORT = 1, 2  # Base_pb2.ActionEvent (docs/gen3.md §5), used when the module lacks the names
JOINT_CONSTRAINT_DURATION, JOINT_CONSTRAINT_SPEED = 1, 2
SINGLE_LEVEL_SERVOING = 2

log = logging.getLogger("hardware.kortex")


class KortexError(RuntimeError):
    """Base of this module's errors."""


class KortexConnectionError(KortexError):
    """The transport, router or session could not be set up (or the API is missing)."""


class UnsafeMotionError(ValueError):
    """A requested motion failed the safety checks; nothing was sent. `violations` lists why."""

    def __init__(self, message: str, violations: list[str]):
        super().__init__(message)
        self.violations = list(violations)


class MotionFailed(KortexError):
    """The arm was commanded but the move did not complete; Base.Stop() was sent."""


class MotionAborted(MotionFailed):
    """The controller reported ACTION_ABORT."""


class MotionTimeout(MotionFailed):
    """No ACTION_END / ACTION_ABORT within the timeout."""


class MotionInterrupted(KeyboardInterrupt):
    """Ctrl-C during a move; Base.Stop() was sent (still a KeyboardInterrupt, so it ends the program)."""


def wrap_angle(angle):
    """Angles (rad, any shape) wrapped to [-π, π)."""
    return np.mod(np.asarray(angle, float) + np.pi, 2 * np.pi) - np.pi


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
        from kortex_api.autogen.messages import Base_pb2, Session_pb2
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
                     BaseClient, **vision)


# ------------------------------------------------------------------------------------------ settings


@dataclasses.dataclass(frozen=True)
class KortexSettings:
    """How `KortexArm` connects and moves.

    Attributes:
      max_speed_fraction: ceiling on each joint's speed as a share of its limit (gen3.JOINTS velocity);
        a planned trajectory faster than this is slowed down, never sped up.
      constraint: ``"duration"`` (JOINT_CONSTRAINT_DURATION, seconds) or ``"speed"``
        (JOINT_CONSTRAINT_SPEED, °/s of the fastest joint's mean speed).
      min_duration_s: shortest duration sent (very short Kortex actions get refused).
      timeout_factor, timeout_margin_s: wait at most ``factor * duration + margin`` for ACTION_END.
      start_tolerance_deg: the waypoints' first row must be this close to the measured angles.
      path_tolerance_deg: the waypoints must lie this close to the straight joint-space line
        (one reach_joint_angles action executes that line).
      goal_tolerance_deg: after ACTION_END, a larger miss is logged as a warning.
      check_step_deg: the trajectory is checked at least every this many degrees per joint.
      session_inactivity_timeout_ms, connection_inactivity_timeout_ms: CreateSessionInfo fields.
      poll_s: how often the wait wakes (keeps Ctrl-C responsive).
    """

    max_speed_fraction: float = 0.3
    constraint: str = "duration"
    min_duration_s: float = 1.0
    timeout_factor: float = 2.0
    timeout_margin_s: float = 10.0
    start_tolerance_deg: float = 1.0
    path_tolerance_deg: float = 0.5
    goal_tolerance_deg: float = 1.0
    check_step_deg: float = 2.0
    session_inactivity_timeout_ms: int = 60_000
    connection_inactivity_timeout_ms: int = 2_000
    poll_s: float = 0.05

    def __post_init__(self):
        if not 0.0 < self.max_speed_fraction <= 1.0:
            raise ValueError(f"`max_speed_fraction` must be in (0, 1]; got {self.max_speed_fraction}.")
        if self.constraint not in ("duration", "speed"):
            raise ValueError(f"`constraint` must be 'duration' or 'speed'; got {self.constraint!r}.")


# ------------------------------------------------------------------------------------------ the arm


class KortexArm:
    """The Gen3 over the Kortex API; satisfies `armear_jax.pipeline.ArmBackend`.

    Args:
      ip, port: the arm (default 192.168.1.10:10000).
      credentials: `Credentials`, or None to `load_credentials()` at connect time.
      model: the `ArmModel` every motion is checked against (default `build_arm()`, built on first use).
      environment, margins: what `check_pose` / `check_trajectory` use.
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
    def router(self):
        """The RouterClient (for other services, e.g. VisionConfig); needs a connection."""
        self._require_connection()
        return self._router

    @property
    def model(self):
        if self._model is None:
            from armear_jax.arm.kinematics import build_arm

            self._model = build_arm()
        return self._model

    def connect(self) -> KortexArm:
        """Open the transport, router and session and make the BaseClient; undone on any failure."""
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
            raise KortexConnectionError(f"could not connect to the Gen3 at {self.ip}:{self.port} as "
                                        f"{credentials.username!r}: {type(error).__name__}: {error}") from error
        log.info("connected to the Gen3 at %s:%d as %r", self.ip, self.port, credentials.username)
        return self

    def close(self) -> None:
        """Close the session and disconnect (idempotent; errors are logged, not raised)."""
        if self._session is not None:
            try:
                options = self.api.RouterClientSendOptions()
                options.timeout_ms = 1000
                self._session.CloseSession(options)
            except Exception as error:  # closing must not mask the original error
                log.warning("CloseSession failed: %s: %s", type(error).__name__, error)
        if self._transport is not None:
            try:
                self._transport.disconnect()
            except Exception as error:
                log.warning("transport disconnect failed: %s: %s", type(error).__name__, error)
        self._transport = self._router = self._session = self._base = None
        self._servoing_set = False

    def __enter__(self) -> KortexArm:
        return self.connect()

    def __exit__(self, *exc) -> bool:
        self.close()
        return False

    def _require_connection(self):
        if not self.connected:
            raise KortexConnectionError("KortexArm is not connected; use `with KortexArm(...) as arm:` or connect().")
        return self._base

    # ---------------------------------------------------------------- state and kinematics

    def joint_angles_deg(self) -> np.ndarray:
        """Measured joint angles ``[7]`` in Kortex degrees ([0, 360)), ordered by joint identifier."""
        measured = self._require_connection().GetMeasuredJointAngles()
        entries = sorted(measured.joint_angles, key=lambda a: a.joint_identifier)
        if len(entries) != NUM_JOINTS:
            raise KortexError(f"GetMeasuredJointAngles returned {len(entries)} joints; expected {NUM_JOINTS} "
                              "(Gen3 7-DoF).")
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
        pose = self._require_connection().ComputeForwardKinematics(self._joint_angles_message(q))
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
        result = base.ComputeInverseKinematics(data)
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

    # ---------------------------------------------------------------- faults and stop

    def clear_faults(self) -> None:
        """Base.ClearFaults() (after an abort or a protection-zone/limit fault, once the cause is fixed)."""
        self._require_connection().ClearFaults()
        log.info("ClearFaults sent")

    def stop(self) -> None:
        """Base.Stop() now."""
        self._require_connection().Stop()

    # ---------------------------------------------------------------- motion

    def move(self, times, waypoints) -> None:
        """Execute a checked straight joint-space trajectory ``times [K]``, ``waypoints [K, 7]`` (rad).

        Raises:
          ValueError: bad shapes, waypoints not starting at the measured pose, or not a straight line.
          UnsafeMotionError: a ValueError whose `violations` say which check failed; nothing was sent.
          MotionAborted / MotionTimeout / MotionFailed: the arm was commanded and Base.Stop() was sent.
          MotionInterrupted: Ctrl-C during the move (Base.Stop() was sent).
        """
        base = self._require_connection()
        times, waypoints = _as_trajectory(times, waypoints)
        q_now = self.joint_angles()
        self._check_start(q_now, waypoints[0])
        delta = _straight_line_delta(waypoints, self.settings.path_tolerance_deg)
        goal = waypoints[-1]
        self._check_safety(goal, waypoints)
        if np.max(np.abs(np.rad2deg(delta))) < 1e-3:
            log.info("move: already at the goal; nothing sent")
            return
        duration = self.duration_for(delta, float(times[-1] - times[0]))
        action = self._action(goal, delta, duration)
        self._execute(base, action, duration)
        self._check_arrival(goal)

    def duration_for(self, delta, planned_s: float) -> float:
        """The duration sent for joint displacement `delta` ``[7]`` rad: the planned one, stretched so no
        joint exceeds ``max_speed_fraction`` of its limit, and at least ``min_duration_s``."""
        velocity = np.array([j.velocity for j in JOINTS]) * self.settings.max_speed_fraction
        slowest = float(np.max(np.abs(np.asarray(delta, float)) / velocity))
        return max(planned_s, slowest, self.settings.min_duration_s)

    def _check_start(self, q_now, first):
        off = np.rad2deg(np.abs(wrap_angle(first - q_now)))
        if np.max(off) > self.settings.start_tolerance_deg:
            raise ValueError(
                f"a move must start at the current pose: waypoint 0 is {np.round(np.rad2deg(first), 2).tolist()} deg, "
                f"the arm is at {np.round(np.rad2deg(q_now), 2).tolist()} deg (joint {int(np.argmax(off)) + 1} is "
                f"{np.max(off):.2f} deg off; tolerance {self.settings.start_tolerance_deg} deg). Re-plan from "
                "arm.joint_angles().")

    def _check_safety(self, goal, waypoints):
        report = check_pose(self.model, goal, self.environment, self.margins)
        if not report.ok:
            raise UnsafeMotionError("refused, nothing sent: the goal pose is unsafe: " + "; ".join(report.violations),
                                    report.violations)
        dense = _densify(waypoints, np.deg2rad(self.settings.check_step_deg))
        report = check_trajectory(self.model, dense, self.environment, self.margins)
        if not report.ok:
            raise UnsafeMotionError("refused, nothing sent: the trajectory is unsafe: " + "; ".join(report.violations),
                                    report.violations)

    def _action(self, goal, delta, duration: float):
        pb = self.api.Base_pb2
        action = pb.Action()
        action.name = "armear move"
        action.application_data = ""
        target = action.reach_joint_angles
        for i, value in enumerate(radians_to_kortex_degrees(goal)):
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
        base.SetServoingMode(mode)
        self._servoing_set = True

    def _execute(self, base, action, duration: float) -> None:
        pb = self.api.Base_pb2
        end, abort = getattr(pb, "ACTION_END", ACTION_END), getattr(pb, "ACTION_ABORT", ACTION_ABORT)
        done, outcome = threading.Event(), {}

        def on_action(notification):
            if notification.action_event in (end, abort):
                outcome.setdefault("event", notification.action_event)
                outcome.setdefault("notification", notification)
                done.set()

        timeout = self.settings.timeout_factor * duration + self.settings.timeout_margin_s
        handle = None
        try:
            self._ensure_servoing(base)
            handle = base.OnNotificationActionTopic(on_action, pb.NotificationOptions())
            log.info("move: reach_joint_angles over %.2f s (%s constraint)", duration, self.settings.constraint)
            base.ExecuteAction(action)
            finished = self._wait(done, timeout)
            ended = finished and outcome["event"] == end
            stopped = "" if ended else self._stop_quietly(base)  # Stop first, before unsubscribing
        except KeyboardInterrupt as error:
            raise MotionInterrupted(f"move interrupted by Ctrl-C; {self._stop_quietly(base)}") from error
        except Exception as error:
            stopped = self._stop_quietly(base)
            raise MotionFailed(f"move failed with {type(error).__name__}: {error}; {stopped}") from error
        finally:
            self._unsubscribe(base, handle)
        if not finished:
            raise MotionTimeout(f"no ACTION_END or ACTION_ABORT within {timeout:.1f} s (planned {duration:.2f} s); "
                                f"{stopped}")
        if not ended:
            details = getattr(outcome["notification"], "abort_details", None)
            detail = f", details {details}" if details else ""
            raise MotionAborted(f"the controller aborted the move (ACTION_ABORT{detail}); {stopped}. Check the "
                                "arm's state (faults, protection zones); clear_faults() once the cause is fixed.")

    @staticmethod
    def _unsubscribe(base, handle) -> None:
        if handle is None:
            return
        try:
            base.Unsubscribe(handle)
        except Exception as error:  # must not mask the move's own outcome
            log.warning("Unsubscribe failed: %s: %s", type(error).__name__, error)

    def _wait(self, event: threading.Event, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not event.is_set():
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            event.wait(min(self.settings.poll_s, left))
        return True

    def _stop_quietly(self, base) -> str:
        try:
            base.Stop()
            return "Base.Stop() was sent"
        except Exception as error:  # we are already failing; say so
            log.error("Base.Stop() failed: %s: %s", type(error).__name__, error)
            return f"Base.Stop() FAILED ({type(error).__name__}: {error}): use the emergency stop"

    def _check_arrival(self, goal):
        off = np.rad2deg(np.abs(wrap_angle(self.joint_angles() - goal)))
        if np.max(off) > self.settings.goal_tolerance_deg:
            log.warning("move ended %.2f deg from the goal at joint %d", np.max(off), int(np.argmax(off)) + 1)


# ------------------------------------------------------------------------------------------ helpers


def _as_q(q, name: str) -> np.ndarray:
    q = np.asarray(q, float)
    if q.shape != (NUM_JOINTS,) or not np.all(np.isfinite(q)):
        raise ValueError(f"`{name}` must be [7] finite joint angles in radians; got shape {q.shape}.")
    return q


def _as_trajectory(times, waypoints) -> tuple[np.ndarray, np.ndarray]:
    """Validate ``times [K]`` and ``waypoints [K, 7]``."""
    waypoints, times = np.asarray(waypoints, float), np.asarray(times, float)
    if waypoints.ndim != 2 or waypoints.shape[1] != NUM_JOINTS or len(waypoints) < 1:
        raise ValueError(f"`waypoints` must be [K, 7] radians with K >= 1; got shape {waypoints.shape}.")
    if times.shape != (len(waypoints),):
        raise ValueError(f"`times` must be [K] = [{len(waypoints)}] for waypoints {waypoints.shape}; "
                         f"got {times.shape}.")
    if not (np.all(np.isfinite(waypoints)) and np.all(np.isfinite(times)) and np.all(np.diff(times) >= 0)):
        raise ValueError("`times` must be finite and non-decreasing and `waypoints` finite.")
    return times, waypoints


def _straight_line_delta(waypoints: np.ndarray, tolerance_deg: float) -> np.ndarray:
    """The joint displacement ``[7]`` of a straight joint-space trajectory; ValueError if the waypoints
    leave that line, or a continuous joint turns more than 180° (Kortex picks its own way round)."""
    delta = waypoints[-1] - waypoints[0]
    continuous = np.array([j.limit is None for j in JOINTS])
    if np.any(np.abs(delta[continuous]) > np.pi + 1e-9):
        raise ValueError("a continuous joint turns more than 180 deg; one reach_joint_angles action would go the "
                         "short way round. Plan with plan_trajectory (short way) or split the move.")
    norm = float(delta @ delta)
    s = np.clip((waypoints - waypoints[0]) @ delta / norm, 0.0, 1.0) if norm > 0 else np.zeros(len(waypoints))
    off = np.rad2deg(np.abs(waypoints - waypoints[0] - s[:, None] * delta[None, :])).max(axis=1)
    if np.max(off) > tolerance_deg:
        k = int(np.argmax(off))
        raise ValueError(f"KortexArm executes the final waypoint as one reach_joint_angles action (a straight "
                         f"joint-space move); waypoint {k} is {off[k]:.2f} deg off that line (tolerance "
                         f"{tolerance_deg} deg). Pass a straight trajectory (plan_trajectory) or split the move.")
    return delta


def _densify(waypoints: np.ndarray, step: float) -> np.ndarray:
    """The waypoints ``[K, 7]`` with points added so no joint moves more than `step` rad between rows."""
    rows = [waypoints[:1]]
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
        rows.append(a[None] + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a)[None])
    return np.concatenate(rows)
