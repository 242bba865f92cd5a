"""`KortexMotion`: checked moves of the Gen3 (the motion half of `KortexArm`).

`move(times, waypoints, environment, margins)` takes the straight joint-space trajectory of
`armear_jax.arm.safety.plan_trajectory` and, *before anything is sent*, validates it
(`validate_trajectory`, `validate_start`, `validate_straight_line`) and checks the goal (`check_pose`) and
the densified path (`check_trajectory`) against the caller's environment and margins made no weaker than the
arm's own. A move that turns a continuous joint by more than ``max_turn_deg`` is split into equal parts along
the same line. Each part is re-measured and started where the last one arrived, sent as values that differ
from the measured angles by exactly the planned change (`validate_turns`, on angles read once more just
before sending), validated by the arm's ``ValidateWaypointList`` and executed as that same waypoint list
(``ExecuteWaypointTrajectory``; a ``reach_joint_angles`` action where the API or firmware lacks waypoint
lists). Durations keep each joint's peak speed within ``max_speed_fraction`` of its limit (`min_duration`).
It follows only its own action, watches the measured angles stay within the planned range, and checks the
final angles against the goal. Abort, timeout, another action starting, leaving the planned range, a missed
goal, a reading that times out, any exception and any signal send ``Base.Stop()`` and raise; after every
Stop it listens for ``stop_grace_s``, and an action of ours that starts meanwhile is stopped again.
"""

from __future__ import annotations

import logging
import signal
import time

import numpy as np

from armear_jax.arm.kortex import kortex_degrees_to_radians
from armear_jax.arm.safety import (Environment, Margins, check_pose, check_trajectory, densify, min_duration,
                                   strictest_environments, strictest_margins, validate_start,
                                   validate_straight_line, validate_trajectory, validate_turns)
from armear_jax.grids import wrap_degrees
from hardware.kortex.actions import ActionTracker, Track
from hardware.kortex.commands import (CONTINUOUS, EXECUTE_WAYPOINT_LIST, REACH_JOINT_ANGLES, Command,
                                      describe_trajectory_error, joint_targets_deg, reach_action, waypoint_list,
                                      wrap_angle)
from hardware.kortex.errors import (NOT_OFFERED, SUB_ERRORS, KortexDeviceError, MotionAborted, MotionFailed,
                                    MotionInterrupted, MotionTimeout, UnsafeMotionError, advice, device_error,
                                    enum_name, sub_code)
from hardware.kortex.session import KortexSession
from hardware.kortex.signals import signals_held

__all__ = ["KortexMotion"]

SINGLE_LEVEL_SERVOING = 2  # Base.ServoingMode
MAX_RESTOPS = 5  # Stops after the first one, each for an ACTION_START of ours that came after a Stop

log = logging.getLogger(__name__)


class KortexMotion(KortexSession):
    """A `KortexSession` that moves the arm, every move checked first against `model`, `environment`, `margins`
    (set by `KortexArm`, which documents them)."""

    model: object
    environment: Environment
    margins: Margins
    _waypoints_ok = True  # the API and firmware offer waypoint lists (until one says not)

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
        times, waypoints = validate_trajectory(times, waypoints)
        measured = self._read_deg(base)
        validate_start(kortex_degrees_to_radians(measured), waypoints[0], self.settings.start_tolerance_deg)
        delta = validate_straight_line(waypoints, self.settings.path_tolerance_deg)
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
        slowest = min_duration(delta, self.settings.max_speed_fraction, self.settings.profile_peak_factor)
        return max(planned_s, slowest, self.settings.min_duration_s)

    def _check_safety(self, goal, waypoints, environment=None, margins=None) -> None:
        """UnsafeMotionError unless the goal and the path densified to `check_step_deg` pass `check_pose` /
        `check_trajectory` in every environment `strictest_environments` gives."""
        margins = strictest_margins(self.margins, margins)
        dense = densify(waypoints, np.deg2rad(self.settings.check_step_deg))
        for env in strictest_environments(self.environment, environment):
            report = check_pose(self.model, goal, env, margins)
            if not report.ok:
                raise UnsafeMotionError("refused, nothing sent: the goal pose is unsafe: " +
                                        "; ".join(report.violations), report.violations)
            report = check_trajectory(self.model, dense, env, margins)
            if not report.ok:
                raise UnsafeMotionError("refused, nothing sent: the trajectory is unsafe: " +
                                        "; ".join(report.violations), report.violations)

    def _move_part(self, base, start, delta, duration: float, k: int, parts: int, measured=None) -> None:
        """Part `k` of `parts`, from `start` by `delta` rad: measured (unless given), checked, validated, read
        once more just before sending, sent, followed and verified. A refusal before sending is raised as it
        is for the first part, as MotionFailed (the arm stopped between parts) for a later one."""
        goal, label = start + delta, "" if parts == 1 else f"part {k + 1} of {parts}: "
        try:
            if measured is None:
                measured = self._read_deg(base)
                validate_start(kortex_degrees_to_radians(measured), start, self.settings.start_tolerance_deg)
            target = joint_targets_deg(measured, delta, goal)
            command = self._command(base, target, delta, duration)
            now = self._read_deg(base)  # the checks and the validation took a while: where is the arm now?
            latest = joint_targets_deg(now, delta, goal)
            try:
                validate_turns(latest, now, np.rad2deg(delta), self.settings.turn_tolerance_deg,
                               self.settings.max_turn_deg)
            except ValueError as error:
                raise ValueError(f"refused, nothing sent: {error}") from error
            if not np.array_equal(latest, target):  # a continuous joint's reading crossed 0/360 meanwhile
                command = self._command(base, latest, delta, duration)
        except (ValueError, KortexDeviceError) as error:
            if k == 0:
                raise
            raise MotionFailed(f"{label}refused after {k} of {parts} parts were executed: {error}; "
                               f"{self._stop_motion(base)}") from error
        self._execute(base, command, duration, now, np.rad2deg(delta), goal, label)

    def _command(self, base, target_deg, delta, duration: float) -> Command:
        """The command for `target_deg`: the waypoint list the arm's ValidateWaypointList accepted, to be executed
        as it is; a reach_joint_angles action where the API or firmware has no waypoint lists."""
        pb = self.api.Base_pb2
        if self._waypoints_offered(base):
            waypoints = waypoint_list(pb, target_deg, duration)
            if self._validate(base, waypoints):
                return Command("ExecuteWaypointTrajectory", base.ExecuteWaypointTrajectory, waypoints,
                               getattr(pb, "EXECUTE_WAYPOINT_LIST", EXECUTE_WAYPOINT_LIST), target_deg)
        return Command("ExecuteAction", base.ExecuteAction,
                       reach_action(pb, target_deg, delta, duration, self.settings.constraint),
                       getattr(pb, "REACH_JOINT_ANGLES", REACH_JOINT_ANGLES), target_deg)

    def _waypoints_offered(self, base) -> bool:
        missing = [name for name in ("ValidateWaypointList", "ExecuteWaypointTrajectory") if not hasattr(base, name)]
        missing += [] if hasattr(self.api.Base_pb2, "WaypointList") else ["Base_pb2.WaypointList"]
        if missing:
            self._not_offered(f"this kortex_api has no {' or '.join(missing)}")
        return self._waypoints_ok

    def _validate(self, base, waypoints) -> bool:
        """The arm's ValidateWaypointList: True if it accepts `waypoints`, False where the firmware does not offer
        it; UnsafeMotionError (nothing sent) naming each error it reports."""
        try:
            report = base.ValidateWaypointList(waypoints)
        except self.api.errors as error:
            if sub_code(error) in NOT_OFFERED:
                self._not_offered(f"the firmware does not offer ValidateWaypointList ({NOT_OFFERED[sub_code(error)]})")
                return False
            raise device_error("refused, nothing sent: ValidateWaypointList", error, self.api.Errors_pb2) from error
        elements = list(report.trajectory_error_report.trajectory_error_elements)
        if elements:
            found = [describe_trajectory_error(self.api.Base_pb2, e) for e in elements]
            raise UnsafeMotionError("refused, nothing sent: the arm's ValidateWaypointList rejects the move: " +
                                    "; ".join(found), found)
        return True

    def _not_offered(self, why: str) -> None:
        if self._waypoints_ok:
            log.warning("%s; moves are sent as reach_joint_angles actions, checked by armear's checks only", why)
        self._waypoints_ok = False

    def _ensure_servoing(self, base):
        if self._servoing_set:
            return
        pb = self.api.Base_pb2
        mode = pb.ServoingModeInformation()
        mode.servoing_mode = getattr(pb, "SINGLE_LEVEL_SERVOING", SINGLE_LEVEL_SERVOING)
        self._rpc("SetServoingMode", base.SetServoingMode, mode)
        self._servoing_set = True

    def _execute(self, base, command: Command, duration: float, start_deg, delta_deg, goal, label: str = "") -> None:
        pb = self.api.Base_pb2
        tracker = ActionTracker(pb, command.action_type)
        track = Track(start_deg, delta_deg, self.settings.track_tolerance_deg)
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

    def _send(self, command: Command, tracker: ActionTracker) -> None:
        try:
            self._rpc(command.name, command.call, command.message)
        except KortexDeviceError as error:
            if error.code not in (None, 2):  # the arm answered and refused: no action of ours will start
                tracker.refused()
            raise

    def _follow(self, base, tracker: ActionTracker, track: Track, timeout: float) -> str:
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

    def _arrival_problem(self, base, goal, track: Track) -> tuple[str | None, np.ndarray]:
        """After our END: what is wrong with where the arm is (None if it is at the goal), and the angles read."""
        measured = self._read_deg(base)
        problem = track.update(measured)
        off = np.rad2deg(np.abs(wrap_angle(kortex_degrees_to_radians(measured) - goal)))
        if problem is None and np.max(off) > self.settings.goal_tolerance_deg:
            j = int(np.argmax(off))
            problem = (f"the arm reported ACTION_END but joint {j + 1} is {off[j]:.2f} deg from the planned goal "
                       f"(tolerance {self.settings.goal_tolerance_deg} deg)")
        return problem, measured

    def _raise_for(self, outcome, tracker, stopped, label, timeout, duration, problem, measured) -> None:
        """Raise what the move's `outcome` (and the arrival `problem`) calls for; nothing for a clean END."""
        if outcome == "timeout":
            raise MotionTimeout(f"{label}no ACTION_END or ACTION_ABORT of our action within {timeout:.1f} s (planned "
                                f"{duration:.2f} s{tracker.unseen()}); {stopped}")
        if outcome == "abort":
            details = int(getattr(tracker.notification, "abort_details", 0) or 0)
            name = enum_name(getattr(self.api.Errors_pb2, "SubErrorCodes", None), details, SUB_ERRORS)
            raise MotionAborted(f"{label}the controller aborted the move (ACTION_ABORT, {name} = {details}: "
                                f"{advice(details)}); {stopped}. Check the arm's state (faults, protection "
                                "zones); clear_faults() once the cause is fixed.")
        if outcome != "end":  # another action started, or a joint left its planned range
            raise MotionFailed(f"{label}{tracker.detail}; {stopped}")
        if problem:
            raise MotionFailed(f"{label}{problem}; {stopped}. The arm is at "
                               f"{np.round(wrap_degrees(measured), 2).tolist()} deg; re-plan from there.")

    @staticmethod
    def _unsubscribe(base, handle) -> None:
        if handle is None:
            return
        try:
            base.Unsubscribe(handle)
        except Exception as error:  # must not mask the move's own outcome
            log.warning("Unsubscribe failed: %s: %s", type(error).__name__, error)

    def _stop_motion(self, base, tracker: ActionTracker | None = None) -> str:
        """Base.Stop() with signals held. With a `tracker` whose action may still start, listen `stop_grace_s`
        after each Stop (longer while the arm is still preprocessing one of ours): an ACTION_START of our
        action type that comes meanwhile is stopped again, since Kortex may not stop an action that has not
        started yet (ros_kortex's trajectory server sends Stop only after ACTION_START)."""
        with signals_held():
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

    def _a_start_comes(self, tracker: ActionTracker, seen: int) -> bool:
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
