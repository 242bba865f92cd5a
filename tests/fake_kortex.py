"""An in-process fake of the `kortex_api` surface that `hardware/` uses, as strict as the real API.

Over 350 lines because it mirrors, message by message, the part of kortex_api that `hardware/` uses; a
smaller fake would be laxer than the real API.

What it takes from Kinova's sources (hardware/README.md, "The fake and its sources", says which file):
the enum values (ActionEvent, ActionType, DeviceTypes, ServoingMode, JointTrajectoryConstraintType,
ErrorCodes, SubErrorCodes, TrajectoryErrorType), the message fields, the exception types with their
attributes and texts (`KServerException`, `KClientException`), ValidateWaypointList's report, and,
from Kinova's arm simulation in ros_kortex, continuous joints driven to the *literal* target.

`FakeRobot` is the arm. Joint positions are kept physically, in degrees: a continuous joint's
position is unwrapped (it may have turned past 360 or below 0), a limited joint's is in [-180, 180);
the measured angles are these modulo 360, as GetMeasuredJointAngles reports them. `turns={joint: n}`
puts n extra turns into a continuous joint's physical position, which the measured angles cannot show
(``q_deg`` 350 with ``turns={0: -1}`` is physically -10). A command moves the joints in `steps` steps of
`delay_s` from the physical position to each target. Limited joints go to the value wrapped into
[-180, 180) (past a hard limit: ACTION_ABORT with CONTROL_JOINT_POSITION_LIMIT); continuous joints as
``firmware`` says: ``"literal"`` (the default, as Kinova's simulation: to the literal value sent, in the
physical, multi-turn frame), ``"relative"`` (by the value sent minus the measured angle), ``"short"`` (the
short way round from where the joint is) or ``"modulo"`` (to the value modulo 360 within the joint's
current turn, so 350 -> 370 goes -340). After a "literal" move across 0/360 the physical and the measured
angle differ by a turn, as in the simulation. `travel` keeps each command's physical change.

Commands: ``ExecuteAction(reach_joint_angles)`` (notifications of type REACH_JOINT_ANGLES) and
``ExecuteWaypointTrajectory`` (EXECUTE_WAYPOINT_LIST, with ACTION_PREPROCESS_START / _END before
ACTION_START); `actions` keeps the messages, `sent(k)` / `duration(k)` their joint values and duration.
Our actions get identifiers from 10001. ``others=True`` adds another session's notifications of the same
action type: a stale END at subscription, an END before our START, and an END and an ABORT in the middle
of our motion. ``before_start=[(event, identifier, action type), ...]`` publishes those (names, as in
Kinova's enums) before our START, after which the fake waits ``start_delay_s``; a Stop before our START
does not stop the action (ros_kortex sends Stop only after ACTION_START). ``behaviour``: ``"end"`` (START,
motion, END), ``"abort"`` (START, then ACTION_ABORT with `abort_details`), ``"refuse"`` (ACTION_ABORT, or
ACTION_PREPROCESS_ABORT for a waypoint list, before any START), ``"silent"`` (START, then nothing until
Stop), ``"short"`` (END with the joints 10 % short of the target), ``"interrupt"`` (Ctrl-C in the main thread
until Stop arrives). Base.Stop() halts the motion and the action ends in ACTION_ABORT (CONTROL_MANUAL_STOP);
a Stop with nothing moving raises ROBOT_NOT_MOVING (``stop_when_still="refuse"``, the default) or is
accepted (``"accept"``). ``validation="missing"`` is an older kortex_api without ValidateWaypointList and
ExecuteWaypointTrajectory, ``"unsupported"`` a firmware answering UNSUPPORTED_METHOD to both.

``fail={"Method": exception}`` makes every call of that method raise; a list raises its entries call by
call (None: that call succeeds). ``delays={"Method": [seconds, ...]}`` makes calls wait, call by call, and
raise TimeoutError past the call's ``options.timeout_ms`` (Kortex's default: 10 s). Every call is logged as
``(service, method)`` in `calls`; `timeline` interleaves the method names with the notifications
(``"ACTION_START:10001"``). `on_execute`, `on_validate`, `on_stop` are run inside those calls.
`install(monkeypatch)` puts the fake modules into ``sys.modules``; `api()` gives the bundle directly.
"""

from __future__ import annotations

import _thread
import numbers
import threading
import time
import types

import numpy as np

# ------------------------------------------------------------------------------------------ enums (Kinova's values)

ACTION_EVENTS = {
    "UNSPECIFIED_ACTION_EVENT": 0, "ACTION_END": 1, "ACTION_ABORT": 2, "ACTION_PAUSE": 3, "ACTION_START": 4,
    "ACTION_PREPROCESS_START": 5, "ACTION_PREPROCESS_ABORT": 6, "ACTION_PREPROCESS_END": 7,
    "ACTION_POSTPROCESS_START": 8, "ACTION_POSTPROCESS_ABORT": 9, "ACTION_POSTPROCESS_END": 10, "ACTION_FEEDBACK": 11}
ACTION_TYPES = {
    "UNSPECIFIED_ACTION": 0, "SEND_TWIST_COMMAND": 1, "SEND_WRENCH_COMMAND": 2, "SEND_JOINT_SPEEDS": 4,
    "REACH_POSE": 6, "REACH_JOINT_ANGLES": 7, "TOGGLE_ADMITTANCE_MODE": 13, "SNAPSHOT": 14,
    "SWITCH_CONTROL_MAPPING": 16, "NAVIGATE_JOINTS": 17, "NAVIGATE_MAPPINGS": 18, "CHANGE_TWIST": 22,
    "CHANGE_JOINT_SPEEDS": 23, "CHANGE_WRENCH": 25, "APPLY_EMERGENCY_STOP": 28, "CLEAR_FAULTS": 29,
    "TIME_DELAY": 31, "EXECUTE_ACTION": 32, "SEND_GRIPPER_COMMAND": 33, "SEND_GPIO_COMMAND": 34, "STOP_ACTION": 35,
    "PLAY_PRE_COMPUTED_TRAJECTORY": 39, "EXECUTE_SEQUENCE": 40, "EXECUTE_WAYPOINT_LIST": 41}
CONSTRAINT_TYPES = {"UNSPECIFIED_JOINT_CONSTRAINT": 0, "JOINT_CONSTRAINT_DURATION": 1, "JOINT_CONSTRAINT_SPEED": 2}
SERVOING_MODES = {"UNSPECIFIED_SERVOING_MODE": 0, "SINGLE_LEVEL_SERVOING": 2, "LOW_LEVEL_SERVOING": 3,
                  "BYPASS_SERVOING": 4}
DEVICE_TYPES = {"UNSPECIFIED_DEVICE_TYPE": 0, "BASE": 1, "VISION": 2, "BIG_ACTUATOR": 3, "SMALL_ACTUATOR": 4,
                "INTERCONNECT": 5, "GRIPPER": 6, "MEDIUM_ACTUATOR": 7, "XBIG_ACTUATOR": 8}
ERROR_CODES = {"ERROR_NONE": 0, "ERROR_PROTOCOL_SERVER": 1, "ERROR_PROTOCOL_CLIENT": 2, "ERROR_DEVICE": 3,
               "ERROR_INTERNAL": 4}
SUB_ERROR_CODES = {
    "SUB_ERROR_NONE": 0, "METHOD_FAILED": 1, "UNIMPLEMENTED": 2, "INVALID_PARAM": 3, "UNSUPPORTED_SERVICE": 4,
    "UNSUPPORTED_METHOD": 5, "TOO_LARGE_ENCODED_FRAME_BUFFER": 6, "FRAME_ENCODING_ERR": 7, "FRAME_DECODING_ERR": 8,
    "INCOMPATIBLE_HEADER_VERSION": 9, "UNSUPPORTED_FRAME_TYPE": 10, "UNREGISTERED_NOTIFICATION_RECEIVED": 11,
    "INVALID_SESSION": 12, "PAYLOAD_DECODING_ERR": 13, "UNREGISTERED_FRAME_RECEIVED": 14, "INVALID_PASSWORD": 15,
    "USER_NOT_FOUND": 16, "ENTITY_NOT_FOUND": 17, "ROBOT_MOVEMENT_IN_PROGRESS": 18, "ROBOT_NOT_MOVING": 19,
    "NO_MORE_STORAGE_SPACE": 20, "ROBOT_NOT_READY": 21, "ROBOT_IN_FAULT": 22, "ROBOT_IN_MAINTENANCE": 23,
    "ROBOT_IN_UPDATE_MODE": 24, "ROBOT_IN_EMERGENCY_STOP": 25, "SINGLE_LEVEL_SERVOING": 26, "LOW_LEVEL_SERVOING": 27,
    "DEVICE_DISCONNECTED": 50, "DEVICE_NOT_READY": 51, "INVALID_DEVICE": 52, "SAFETY_THRESHOLD_REACHED": 53,
    "INVALID_USER_SESSION_ACCESS": 54, "CONTROL_MANUAL_STOP": 55, "CONTROL_OUTSIDE_WORKSPACE": 56,
    "CONTROL_ACTUATOR_COUNT_MISMATCH": 57, "CONTROL_INVALID_DURATION": 58, "CONTROL_INVALID_SPEED": 59,
    "CONTROL_LARGE_SPEED": 60, "CONTROL_INVALID_ACCELERATION": 61, "CONTROL_INVALID_TIME_STEP": 62,
    "CONTROL_LARGE_SIZE": 63, "CONTROL_WRONG_MODE": 64, "CONTROL_JOINT_POSITION_LIMIT": 65,
    "CONTROL_NO_FILE_IN_MEMORY": 66, "CONTROL_INDEX_OUT_OF_TRAJECTORY": 67, "CONTROL_ALREADY_RUNNING": 68,
    "CONTROL_WRONG_STARTING_POINT": 69, "CONTROL_CARTESIAN_CANNOT_START": 70, "CONTROL_UNDEFINED_CONSTRAINT": 71,
    "CONTROL_UNINITIALIZED": 72, "CONTROL_NO_ACTION": 73, "CONTROL_UNDEFINED": 74, "WRONG_SERVOING_MODE": 75,
    "CONTROL_WRONG_STARTING_SPEED": 76, "SESSION_NOT_IN_CONTROL": 130, "METHOD_TIMEOUT": 131,
    "CONTROL_PERMISSION_DENIED": 141}
TRAJECTORY_ERROR_TYPES = {
    "TRAJECTORY_ERROR_TYPE_UNSPECIFIED": 0, "TRAJECTORY_ERROR_TYPE_OUTSIDE_WORKSPACE": 1,
    "TRAJECTORY_ERROR_TYPE_ACTUATOR_COUNT_MISMATCH": 2, "TRAJECTORY_ERROR_TYPE_INVALID_DURATION": 3,
    "TRAJECTORY_ERROR_TYPE_JOINT_NO_MOTION": 4, "TRAJECTORY_ERROR_TYPE_INVALID_JOINT_SPEED": 5,
    "TRAJECTORY_ERROR_TYPE_INVALID_JOINT_ACCELERATION": 7, "TRAJECTORY_ERROR_TYPE_INVALID_TIME_STEP": 8,
    "TRAJECTORY_ERROR_TYPE_INVALID_TRAJECTORY_SIZE": 9, "TRAJECTORY_ERROR_TYPE_INVALID_JOINT_POSITION": 11,
    "TRAJECTORY_ERROR_TYPE_TRAJECTORY_ALREADY_RUNNING": 15}
VISION_ENUMS = {"SENSOR_UNSPECIFIED": 0, "SENSOR_COLOR": 1, "SENSOR_DEPTH": 2, "OPTION_DEPTH_UNITS": 29,
                "RESOLUTION_UNSPECIFIED": 0, "RESOLUTION_320x240": 1, "RESOLUTION_424x240": 2,
                "RESOLUTION_480x270": 3, "RESOLUTION_640x480": 4, "RESOLUTION_1280x720": 5,
                "RESOLUTION_1920x1080": 6}
SUB = SUB_ERROR_CODES
LIMITS_DEG = {1: 128.9, 3: 147.8, 5: 120.3}  # joints 2, 4, 6 (0-based keys): docs/gen3.md §1 hard limits
CONTINUOUS = (0, 2, 4, 6)
LIMITED = np.array([j not in CONTINUOUS for j in range(7)])
FIRMWARES = ("literal", "relative", "short", "modulo")
EVENT_NAMES = {number: name for name, number in ACTION_EVENTS.items()}
EXECUTE_CALLS = {"ExecuteAction", "ExecuteWaypointTrajectory"}
MOTION_CALLS = {"ExecuteAction", "ExecuteActionFromReference", "ExecuteWaypointTrajectory", "SetServoingMode",
                "OnNotificationActionTopic", "SendJointSpeedsCommand", "PlayJointTrajectory", "Stop", "ClearFaults"}
VISION_DEVICE = 9
OTHER_SESSION_ACTION = 4242


class EnumTypeWrapper:
    """Like protobuf's EnumTypeWrapper: ``Name(number)``, ``Value(name)``, ``keys()``, ``values()``."""

    def __init__(self, name: str, values: dict[str, int]):
        self._enum, self._values = name, dict(values)
        self._names: dict[int, str] = {}
        for key, number in values.items():
            self._names.setdefault(number, key)

    def Name(self, number):  # noqa: N802 (protobuf's API)
        if number not in self._names:
            raise ValueError(f"Enum {self._enum} has no name defined for value {number!r}")
        return self._names[number]

    def Value(self, name):  # noqa: N802
        if name not in self._values:
            raise ValueError(f"Enum {self._enum} has no value defined for name {name!r}")
        return self._values[name]

    def keys(self):
        return list(self._values)

    def values(self):
        return list(self._values.values())


# ------------------------------------------------------------------------------------------ messages


class Repeated(list):
    """A repeated field: ``add()`` for messages, ``append``/``extend`` type-checked for scalars; never assigned."""

    def __init__(self, item):
        super().__init__()
        self._item = item

    def add(self, **values):
        if not isinstance(self._item, type):
            raise AttributeError("'RepeatedScalarContainer' object has no attribute 'add'")
        message_ = self._item(**values)
        super().append(message_)
        return message_

    def append(self, value):
        if isinstance(self._item, type):
            raise AttributeError("use add() for a repeated message field")
        super().append(_checked(self._item, value, "repeated value"))

    def extend(self, values):
        for value in values:
            self.append(value)


def _checked(kind: str, value, name: str):
    """protobuf's scalar type checks (python implementation, protobuf 3.20)."""
    expected = {"int": numbers.Integral, "float": numbers.Real, "bool": numbers.Integral, "str": str}[kind]
    if not isinstance(value, expected) or (kind != "str" and isinstance(value, str)):
        raise TypeError(f"{value!r} has type {type(value).__name__}, but expected one of: "
                        f"{'int' if kind in ('int', 'bool') else 'int, float' if kind == 'float' else 'str'} "
                        f"(field {name})")
    return float(value) if kind == "float" else value


class Message:
    """A protobuf-like message. Scalar fields are type-checked; message and repeated fields exist from the
    start and cannot be assigned ("Assignment not allowed"); unknown fields raise AttributeError."""

    _fields: dict = {}
    _type_name = "Message"

    def __init__(self, **values):
        for name, kind in self._fields.items():
            if isinstance(kind, type):
                value = kind()
            elif isinstance(kind, tuple):  # ("repeated", item)
                value = Repeated(kind[1])
            else:
                value = {"int": 0, "float": 0.0, "bool": False, "str": ""}[kind]
            object.__setattr__(self, name, value)
        for name, value in values.items():
            setattr(self, name, value)

    def __setattr__(self, name, value):
        kind = self._fields.get(name)
        if kind is None:
            raise AttributeError(f'Assignment not allowed (no field "{name}" in protocol message object).')
        if isinstance(kind, (type, tuple)):
            raise AttributeError(f'Assignment not allowed to field "{name}" in protocol message object.')
        object.__setattr__(self, name, _checked(kind, value, f"{self._type_name}.{name}"))

    def CopyFrom(self, other):  # noqa: N802
        if type(other) is not type(self):
            raise TypeError(f"Parameter to CopyFrom() must be instance of same class: expected {self._type_name} "
                            f"got {type(other).__name__}.")
        for name, kind in self._fields.items():
            value = getattr(other, name)
            if isinstance(kind, type):
                getattr(self, name).CopyFrom(value)
            elif isinstance(kind, tuple):
                target = getattr(self, name)
                target.clear()
                for item in value:
                    if isinstance(kind[1], type):
                        target.add().CopyFrom(item)
                    else:
                        target.append(item)
            else:
                object.__setattr__(self, name, value)

    def __repr__(self):
        return f"{self._type_name}({', '.join(f'{k}={getattr(self, k)!r}' for k in self._fields)})"


def message(type_name, **fields):
    return type(type_name, (Message,), {"_fields": fields, "_type_name": type_name})


def repeated(item):
    return ("repeated", item)


JointAngle = message("JointAngle", joint_identifier="int", value="float")
JointAngles = message("JointAngles", joint_angles=repeated(JointAngle))
JointTrajectoryConstraint = message("JointTrajectoryConstraint", type="int", value="float")
ConstrainedJointAngles = message("ConstrainedJointAngles", joint_angles=JointAngles,
                                 constraint=JointTrajectoryConstraint)
ActionHandle = message("ActionHandle", identifier="int", action_type="int", permission="int")
Action = message("Action", handle=ActionHandle, name="str", application_data="str",
                 reach_joint_angles=ConstrainedJointAngles)
AngularWaypoint = message("AngularWaypoint", angles=repeated("float"), maximum_velocities=repeated("float"),
                          duration="float")
Waypoint = message("Waypoint", name="str", angular_waypoint=AngularWaypoint)
WaypointList = message("WaypointList", waypoints=repeated(Waypoint), duration="float", use_optimal_blending="bool")
TrajectoryErrorElement = message("TrajectoryErrorElement", error_type="int", error_identifier="int",
                                 error_value="float", min_value="float", max_value="float", index="int",
                                 message="str", waypoint_index="int")
TrajectoryErrorReport = message("TrajectoryErrorReport", trajectory_error_elements=repeated(TrajectoryErrorElement))
WaypointValidationReport = message("WaypointValidationReport", trajectory_error_report=TrajectoryErrorReport,
                                   optimal_waypoint_list=WaypointList)
Pose = message("Pose", x="float", y="float", z="float", theta_x="float", theta_y="float", theta_z="float")
IKData = message("IKData", cartesian_pose=Pose, guess=JointAngles)
NotificationOptions = message("NotificationOptions", type="int", rate_m_sec="int")
NotificationHandle = message("NotificationHandle", identifier="int")
UserProfileHandle = message("UserProfileHandle", identifier="int", permission="int")
Connection = message("Connection", user_handle=UserProfileHandle, connection_information="str",
                     connection_identifier="int")
ActionNotification = message("ActionNotification", action_event="int", handle=ActionHandle,
                             user_handle=UserProfileHandle, abort_details="int", connection=Connection)
ServoingModeInformation = message("ServoingModeInformation", servoing_mode="int")
CreateSessionInfo = message("CreateSessionInfo", username="str", password="str", session_inactivity_timeout="int",
                            connection_inactivity_timeout="int")
SendOptions = message("RouterClientSendOptions", timeout_ms="int", andForget="bool", delay_ms="int")
SensorIdentifier = message("SensorIdentifier", sensor="int")
DistortionCoefficients = message("DistortionCoefficients", k1="float", k2="float", k3="float", p1="float", p2="float")
IntrinsicParameters = message("IntrinsicParameters", sensor="int", resolution="int", principal_point_x="float",
                              principal_point_y="float", focal_length_x="float", focal_length_y="float",
                              distortion_coeffs=DistortionCoefficients)
OptionIdentifier = message("OptionIdentifier", sensor="int", option="int")
OptionValue = message("OptionValue", sensor="int", option="int", value="float")
DeviceHandle = message("DeviceHandle", device_type="int", device_identifier="int", order="int")
DevicesInfo = message("DevicesInfo", device_handle=repeated(DeviceHandle))
Error = message("Error", error_code="int", error_sub_code="int", error_sub_string="str")

ErrorCodes = EnumTypeWrapper("ErrorCodes", ERROR_CODES)
SubErrorCodes = EnumTypeWrapper("SubErrorCodes", SUB_ERROR_CODES)


# ------------------------------------------------------------------------------------------ exceptions


class KException(Exception):
    """Like kortex_api.Exceptions.KException.KException (the base of both)."""

    def __init__(self, description):
        super().__init__(description)
        self.description = description


class KServerException(KException):
    """Like kortex_api.Exceptions.KServerException.KServerException: built there from the answer frame,
    here from its fields; the same attributes, getters and text."""

    def __init__(self, sub_code="METHOD_FAILED", description="server error", code="ERROR_DEVICE"):
        self.error = Error(error_code=ERROR_CODES[code], error_sub_code=SUB_ERROR_CODES[sub_code],
                           error_sub_string=description)
        self.error_code, self.error_sub_code = self.error.error_code, self.error.error_sub_code
        super().__init__(description)

    def __str__(self):
        return (f"Server error name={ErrorCodes.Name(self.error.error_code)}, "
                f"sub name={SubErrorCodes.Name(self.error.error_sub_code)} => {self.description} \n")

    def get_error_code(self):
        return self.error_code

    def get_error_sub_code(self):
        return self.error_sub_code


class KClientException(KException):
    """Like kortex_api.Exceptions.KClientException.KClientException (no getters: only `error`)."""

    def __init__(self, sub_code, description):
        self.error = Error(error_code=ERROR_CODES["ERROR_PROTOCOL_CLIENT"], error_sub_code=sub_code,
                           error_sub_string=description)
        super().__init__(self.error.error_sub_string)

    def __str__(self):
        return (f"Clientside error encountered: Type: {ErrorCodes.Name(self.error.error_code)} -> "
                f"SUB_NAME: {SubErrorCodes.Name(self.error.error_sub_code)} -> {self.error.error_sub_string}")


def server_error(sub_code="METHOD_FAILED", description="server error", code="ERROR_DEVICE") -> KServerException:
    return KServerException(sub_code, description, code)


def _expect(value, kind, method):
    if not isinstance(value, kind):
        raise TypeError(f"{method} expects a {kind._type_name}; got {type(value).__name__}")


def _wrap180(degrees):
    return (np.asarray(degrees, float) + 180.0) % 360.0 - 180.0


# ------------------------------------------------------------------------------------------ the arm


class FakeRobot:
    """The fake arm and its call log (see the module docstring)."""

    def __init__(self, q_deg=(0.0, 15.0, 180.0, 230.0, 0.0, 55.0, 90.0), behaviour: str = "end",
                 delay_s: float = 0.005, steps: int = 4, fail: dict | None = None, refuse_login: bool = False,
                 turns: dict | None = None, others: bool = False, abort_details: int = SUB["SAFETY_THRESHOLD_REACHED"],
                 stop_when_still: str = "refuse", validation: str = "check", stop_delay_s: float = 0.0,
                 firmware: str = "literal", start_delay_s: float = 0.0, before_start=(), delays: dict | None = None):
        if firmware not in FIRMWARES:
            raise ValueError(f"firmware must be one of {FIRMWARES}; got {firmware!r}")
        self.behaviour, self.delay_s, self.steps, self.fail = behaviour, delay_s, int(steps), dict(fail or {})
        self.refuse_login, self.others, self.abort_details = refuse_login, others, abort_details
        self.stop_when_still, self.validation, self.stop_delay_s = stop_when_still, validation, stop_delay_s
        self.firmware, self.start_delay_s, self.before_start = firmware, start_delay_s, list(before_start)
        self.delays = {method: list(values) for method, values in (delays or {}).items()}
        self.q_deg = q_deg
        for joint, n in (turns or {}).items():
            self.position = self.position + np.eye(7)[joint] * 360.0 * n
        self.calls: list[tuple[str, str]] = []
        self.timeline: list[str] = []  # calls and notifications in order: "Stop", "ACTION_START:10001", ...
        self.actions: list = []  # what was executed: Action or WaypointList messages
        self.travel: list[np.ndarray] = []
        self.validated: list = []
        self.validation_errors: list[dict] = []
        self.notifications: list = []
        self.session_info = None
        self.connected = self.session_open = False
        self.subscribers: dict[int, object] = {}
        self.intrinsics = {1: (653.0, 652.0, 320.5, 240.5, 4), 2: (360.0, 361.0, 240.0, 135.0, 3)}
        self.depth_units = 0.001
        self.on_execute = self.on_stop = self.on_validate = None  # callables run inside those calls
        self._threads: list[threading.Thread] = []
        self._stop = threading.Event()
        self._moving = False
        self._next_action = 10001

    # ------------------------------------------------------------ state
    @property
    def q_deg(self) -> np.ndarray:
        """The measured angles: the physical position modulo 360."""
        return np.mod(self.position, 360.0)

    @q_deg.setter
    def q_deg(self, degrees):
        """Set the physical position to `degrees`, continuous joints in [0, 360) (no hidden turns)."""
        degrees = np.asarray(degrees, float)
        self.position = np.where(LIMITED, _wrap180(degrees), np.mod(degrees, 360.0))

    # ------------------------------------------------------------ bookkeeping
    def call(self, service: str, method: str, options=None):
        """Log a call; raise its `fail` entry; wait its `delays` entry, raising TimeoutError (as
        concurrent.futures does in kortex_api) past the call's timeout (`options.timeout_ms`, else 10 s)."""
        if options is not None:
            _expect(options, SendOptions, method)
        self.calls.append((service, method))
        self.timeline.append(method)
        failure = self.fail.get(method)
        if isinstance(failure, list):
            failure = failure.pop(0) if failure else None
        if failure is not None:
            raise failure
        delay = self.delays.get(method)
        delay = (delay.pop(0) if delay else 0.0) or 0.0
        timeout = options.timeout_ms / 1000 if options is not None else 10.0
        if delay:
            time.sleep(min(delay, timeout))
        if delay > timeout:
            raise TimeoutError()

    def names(self) -> list[str]:
        return [method for _, method in self.calls]

    def motion_calls(self) -> list[str]:
        return [m for m in self.names() if m in MOTION_CALLS]

    def executed(self) -> int:
        """How many commands were sent (ExecuteAction and ExecuteWaypointTrajectory calls)."""
        return sum(m in EXECUTE_CALLS for m in self.names())

    def sent(self, k: int = -1) -> np.ndarray:
        """The joint values (deg, by identifier) of executed command `k`."""
        message = self.actions[k]
        if isinstance(message, WaypointList):
            return np.array(list(message.waypoints[-1].angular_waypoint.angles))
        angles = sorted(message.reach_joint_angles.joint_angles.joint_angles, key=lambda a: a.joint_identifier)
        return np.array([a.value for a in angles])

    def duration(self, k: int = -1) -> float:
        """The duration (s) executed command `k` asked for (its constraint value for a reach action)."""
        message = self.actions[k]
        if isinstance(message, WaypointList):
            return sum(w.angular_waypoint.duration for w in message.waypoints)
        return message.reach_joint_angles.constraint.value

    def join(self, timeout=2.0):
        for thread in self._threads:
            thread.join(timeout)

    def publish(self, event: int, identifier: int, action_type: int = ACTION_TYPES["REACH_JOINT_ANGLES"],
                abort_details: int = 0, connection: int = 2):
        """Send an ActionNotification to every subscriber (any session's, as the action topic does)."""
        notification = ActionNotification(action_event=event, abort_details=abort_details)
        notification.handle.identifier, notification.handle.action_type = identifier, action_type
        notification.connection.connection_identifier = connection
        self.notifications.append(notification)
        self.timeline.append(f"{EVENT_NAMES[event]}:{identifier}")
        for callback in list(self.subscribers.values()):
            callback(notification)

    # ------------------------------------------------------------ the arm answering a command
    def _goal(self, target) -> np.ndarray:
        """The physical position the firmware drives to for `target` (deg, by identifier)."""
        target = np.asarray(target, float)
        if self.firmware == "relative":
            continuous = self.position + target - np.mod(self.position, 360.0)
        elif self.firmware == "short":
            continuous = self.position + _wrap180(target - self.position)
        elif self.firmware == "modulo":
            continuous = self.position - np.mod(self.position, 360.0) + np.mod(target, 360.0)
        else:
            continuous = target
        return np.where(LIMITED, _wrap180(target), continuous)

    def _drive(self, target, kind: int) -> None:
        start = self.position.copy()
        goal = self._goal(target)
        goal = start + 0.9 * (goal - start) if self.behaviour == "short" else goal
        for k in range(1, self.steps + 1):
            if self._stop.is_set():
                return
            self.position = start + (goal - start) * k / self.steps  # one assignment: readers see a whole pose
            if self.others and k == max(1, self.steps // 2):  # another session's action ends meanwhile
                self.publish(ACTION_EVENTS["ACTION_END"], OTHER_SESSION_ACTION, kind, connection=7)
                self.publish(ACTION_EVENTS["ACTION_ABORT"], OTHER_SESSION_ACTION + 1, kind, connection=7)
            time.sleep(self.delay_s)

    def _run_action(self, kind: int, targets: list, identifier: int, preprocess: bool):
        ev = ACTION_EVENTS
        time.sleep(self.delay_s)
        if self.others:
            self.publish(ev["ACTION_END"], OTHER_SESSION_ACTION, kind, connection=7)  # ends before ours starts
        if preprocess:
            self.publish(ev["ACTION_PREPROCESS_START"], identifier, kind)
        for event, other, type_name in self.before_start:
            self.publish(ev[event], other, ACTION_TYPES[type_name], connection=7)
        time.sleep(self.start_delay_s)
        if self.behaviour == "refuse":
            self._moving = False
            refusal = ev["ACTION_PREPROCESS_ABORT"] if preprocess else ev["ACTION_ABORT"]
            self.publish(refusal, identifier, kind, abort_details=self.abort_details)
            return
        if preprocess:
            self.publish(ev["ACTION_PREPROCESS_END"], identifier, kind)
        self._stop.clear()  # a Stop before ACTION_START does not stop the action (ros_kortex: Stop after START)
        self.publish(ev["ACTION_START"], identifier, kind)
        if self.behaviour == "abort":
            self._moving = False
            self.publish(ev["ACTION_ABORT"], identifier, kind, abort_details=self.abort_details)
            return
        if any(abs(_wrap180(t)[j]) > limit for t in targets for j, limit in LIMITS_DEG.items()):
            self._moving = False
            self.publish(ev["ACTION_ABORT"], identifier, kind, abort_details=SUB["CONTROL_JOINT_POSITION_LIMIT"])
            return
        if self.behaviour == "interrupt":  # Ctrl-C, pressed again every 0.5 s until Base.Stop() arrives: a
            for _ in range(20):  # simulated SIGINT only flags the main thread, and a busy machine can miss one
                if self._stop.is_set():
                    break
                _thread.interrupt_main()
                time.sleep(0.5)
        if self.behaviour in ("silent", "interrupt"):
            self._stop.wait(30.0)
            self._moving = False
            self.publish(ev["ACTION_ABORT"], identifier, kind, abort_details=SUB["CONTROL_MANUAL_STOP"])
            return
        start = self.position.copy()
        for target in targets:
            self._drive(target, kind)
        self.travel.append(self.position - start)
        self._moving = False
        if self._stop.is_set():
            self.publish(ev["ACTION_ABORT"], identifier, kind, abort_details=SUB["CONTROL_MANUAL_STOP"])
        else:
            self.publish(ev["ACTION_END"], identifier, kind)

    def _start(self, message, kind: int, targets: list, preprocess: bool):
        if self._moving:
            raise server_error("ROBOT_MOVEMENT_IN_PROGRESS", "another action is running")
        self.actions.append(message)
        identifier, self._next_action = self._next_action, self._next_action + 1
        self._stop.clear()
        self._moving = True
        if self.on_execute is not None:
            self.on_execute()
        thread = threading.Thread(target=self._run_action, args=(kind, targets, identifier, preprocess), daemon=True)
        self._threads.append(thread)
        thread.start()

    def execute(self, action):
        """ExecuteAction(reach_joint_angles)."""
        angles = sorted(action.reach_joint_angles.joint_angles.joint_angles, key=lambda a: a.joint_identifier)
        if [a.joint_identifier for a in angles] != list(range(7)):
            raise server_error("INVALID_PARAM", f"reach_joint_angles needs joint identifiers 0-6; got "
                               f"{[a.joint_identifier for a in angles]}")
        constraint = action.reach_joint_angles.constraint
        if constraint.type not in (1, 2) or not constraint.value > 0:
            raise server_error("INVALID_PARAM", "Invalid duration constraint : it has to be higher than 0.0!")
        self._start(action, ACTION_TYPES["REACH_JOINT_ANGLES"], [[a.value for a in angles]], preprocess=False)

    def execute_waypoints(self, waypoints):
        """ExecuteWaypointTrajectory(angular waypoints), each reached in turn."""
        for k, waypoint in enumerate(waypoints.waypoints):
            if len(waypoint.angular_waypoint.angles) != 7 or not waypoint.angular_waypoint.duration > 0:
                raise server_error("INVALID_PARAM", f"waypoint {k}: 7 angles and a duration > 0 are needed")
        targets = [list(w.angular_waypoint.angles) for w in waypoints.waypoints]
        self._start(waypoints, ACTION_TYPES["EXECUTE_WAYPOINT_LIST"], targets, preprocess=True)

    def validate(self, waypoints) -> WaypointValidationReport:
        self.validated.append(waypoints)
        if self.on_validate is not None:
            self.on_validate()
        report = WaypointValidationReport()
        errors = report.trajectory_error_report.trajectory_error_elements
        for spec in self.validation_errors:
            errors.add(**spec)
        for k, waypoint in enumerate(waypoints.waypoints):
            angles = list(waypoint.angular_waypoint.angles)
            if len(angles) != 7:
                errors.add(error_type=2, waypoint_index=k, message=f"{len(angles)} angles for 7 actuators")
                continue
            if not waypoint.angular_waypoint.duration > 0:
                errors.add(error_type=3, waypoint_index=k, error_value=waypoint.angular_waypoint.duration,
                           message="duration must be > 0")
            wrapped = _wrap180(angles)
            for j, limit in LIMITS_DEG.items():
                if abs(wrapped[j]) > limit:
                    errors.add(error_type=11, index=j, waypoint_index=k, error_value=float(wrapped[j]),
                               min_value=-limit, max_value=limit, message="joint position outside its limits")
        return report

    def stop(self):
        if self.on_stop is not None:
            self.on_stop()
        if self.stop_delay_s:
            time.sleep(self.stop_delay_s)
        if not self._moving and self.stop_when_still == "refuse":
            raise server_error("ROBOT_NOT_MOVING", "Robot refuses stop command because robot is not moving")
        self._stop.set()

    # ------------------------------------------------------------ the modules
    def modules(self) -> dict[str, types.ModuleType]:
        robot = self

        class TCPTransport:
            def __init__(self):
                robot.call("transport", "__init__")

            def connect(self, ip, port):
                robot.call("transport", "connect")
                robot.address = (ip, port)
                robot.connected = True

            def disconnect(self):
                robot.call("transport", "disconnect")
                robot.connected = False

        class RouterClient:
            @staticmethod
            def basicErrorCallback(exception):  # noqa: N802
                pass

            def __init__(self, transport, callback):
                robot.call("router", "__init__")
                self.transport = transport

        class SessionManager:
            def __init__(self, router):
                robot.call("session", "__init__")

            def CreateSession(self, info):  # noqa: N802
                _expect(info, CreateSessionInfo, "CreateSession")
                robot.call("session", "CreateSession")
                if robot.refuse_login:
                    raise server_error("INVALID_PASSWORD", "login refused", code="ERROR_PROTOCOL_SERVER")
                robot.session_info, robot.session_open = info, True

            def CloseSession(self, options=None):  # noqa: N802
                robot.call("session", "CloseSession")
                robot.session_open = False

        def joint_angles_message(degrees):
            message_ = JointAngles()
            for i, value in enumerate(degrees):
                message_.joint_angles.add(joint_identifier=i, value=float(value))
            return message_

        class BaseClient:
            def __init__(self, router):
                robot.call("base", "__init__")

            def GetMeasuredJointAngles(self, deviceId=0, options=None):  # noqa: N802, N803 (Kinova's names)
                robot.call("base", "GetMeasuredJointAngles", options)
                return joint_angles_message(robot.q_deg)

            def SetServoingMode(self, mode):  # noqa: N802
                _expect(mode, ServoingModeInformation, "SetServoingMode")
                robot.call("base", "SetServoingMode")

            def OnNotificationActionTopic(self, callback, options):  # noqa: N802
                _expect(options, NotificationOptions, "OnNotificationActionTopic")
                robot.call("base", "OnNotificationActionTopic")
                handle = NotificationHandle(identifier=len(robot.subscribers) + 1)
                robot.subscribers[handle.identifier] = callback
                if robot.others:  # a stale END from another session's earlier action
                    robot.publish(ACTION_EVENTS["ACTION_END"], OTHER_SESSION_ACTION - 1, connection=7)
                return handle

            def Unsubscribe(self, handle):  # noqa: N802
                _expect(handle, NotificationHandle, "Unsubscribe")
                robot.call("base", "Unsubscribe")
                robot.subscribers.pop(handle.identifier, None)

            def ExecuteAction(self, action):  # noqa: N802
                _expect(action, Action, "ExecuteAction")
                robot.call("base", "ExecuteAction")
                robot.execute(action)

            def Stop(self, deviceId=0, options=None):  # noqa: N802, N803
                robot.call("base", "Stop", options)
                robot.stop()

            def ClearFaults(self):  # noqa: N802
                robot.call("base", "ClearFaults")

            def ComputeForwardKinematics(self, angles):  # noqa: N802
                _expect(angles, JointAngles, "ComputeForwardKinematics")
                robot.call("base", "ComputeForwardKinematics")
                robot.fk_input = [a.value for a in angles.joint_angles]
                return Pose(x=0.4567, y=0.0013, z=0.4337, theta_x=90.0, theta_y=0.0, theta_z=90.0)

            def ComputeInverseKinematics(self, data):  # noqa: N802
                _expect(data, IKData, "ComputeInverseKinematics")
                robot.call("base", "ComputeInverseKinematics")
                robot.ik_input = data
                return joint_angles_message([a.value + 1.0 for a in data.guess.joint_angles])

        if self.validation != "missing":  # an older kortex_api has neither waypoint call
            def unsupported():
                if robot.validation == "unsupported":  # a firmware without waypoint lists
                    raise server_error("UNSUPPORTED_METHOD", "Method not recognized", code="ERROR_PROTOCOL_SERVER")

            def validate_waypoint_list(self, waypoints, deviceId=0, options=None):  # noqa: N803
                _expect(waypoints, WaypointList, "ValidateWaypointList")
                robot.call("base", "ValidateWaypointList", options)
                unsupported()
                return robot.validate(waypoints)

            def execute_waypoint_trajectory(self, waypoints, deviceId=0, options=None):  # noqa: N803
                _expect(waypoints, WaypointList, "ExecuteWaypointTrajectory")
                robot.call("base", "ExecuteWaypointTrajectory", options)
                unsupported()
                robot.execute_waypoints(waypoints)

            BaseClient.ValidateWaypointList = validate_waypoint_list
            BaseClient.ExecuteWaypointTrajectory = execute_waypoint_trajectory

        class DeviceManagerClient:
            def __init__(self, router):
                robot.call("device_manager", "__init__")

            def ReadAllDevices(self):  # noqa: N802
                robot.call("device_manager", "ReadAllDevices")
                info = DevicesInfo()
                info.device_handle.add(device_type=DEVICE_TYPES["GRIPPER"], device_identifier=8)
                info.device_handle.add(device_type=DEVICE_TYPES["VISION"], device_identifier=VISION_DEVICE)
                return info

        class VisionConfigClient:
            def __init__(self, router):
                robot.call("vision_config", "__init__")

            def GetIntrinsicParameters(self, sensor_id, device_id):  # noqa: N802
                _expect(sensor_id, SensorIdentifier, "GetIntrinsicParameters")
                robot.call("vision_config", "GetIntrinsicParameters")
                if device_id != VISION_DEVICE:
                    raise server_error("INVALID_DEVICE", f"no vision device {device_id}")
                fx, fy, cx, cy, resolution = robot.intrinsics[sensor_id.sensor]
                return IntrinsicParameters(sensor=sensor_id.sensor, resolution=resolution, principal_point_x=cx,
                                           principal_point_y=cy, focal_length_x=fx, focal_length_y=fy)

            def GetOptionValue(self, option_id, device_id):  # noqa: N802
                _expect(option_id, OptionIdentifier, "GetOptionValue")
                robot.call("vision_config", "GetOptionValue")
                return OptionValue(sensor=option_id.sensor, option=option_id.option, value=robot.depth_units)

        enums = {**ACTION_EVENTS, **ACTION_TYPES, **CONSTRAINT_TYPES, **SERVOING_MODES, **TRAJECTORY_ERROR_TYPES}
        Base_pb2 = types.SimpleNamespace(
            Action=Action, ActionHandle=ActionHandle, JointAngles=JointAngles, JointAngle=JointAngle, IKData=IKData,
            Pose=Pose, NotificationOptions=NotificationOptions, ServoingModeInformation=ServoingModeInformation,
            WaypointList=WaypointList, Waypoint=Waypoint, AngularWaypoint=AngularWaypoint,
            ActionNotification=ActionNotification,
            ActionEvent=EnumTypeWrapper("ActionEvent", ACTION_EVENTS),
            ActionType=EnumTypeWrapper("ActionType", ACTION_TYPES),
            TrajectoryErrorType=EnumTypeWrapper("TrajectoryErrorType", TRAJECTORY_ERROR_TYPES), **enums)
        Session_pb2 = types.SimpleNamespace(CreateSessionInfo=CreateSessionInfo)
        DeviceConfig_pb2 = types.SimpleNamespace(DeviceTypes=EnumTypeWrapper("DeviceTypes", DEVICE_TYPES),
                                                 **DEVICE_TYPES)  # DeviceConfig.proto imports Common.proto publicly
        VisionConfig_pb2 = types.SimpleNamespace(SensorIdentifier=SensorIdentifier, OptionIdentifier=OptionIdentifier,
                                                 **VISION_ENUMS)
        Errors_pb2 = types.SimpleNamespace(ErrorCodes=ErrorCodes, SubErrorCodes=SubErrorCodes, **ERROR_CODES,
                                           **SUB_ERROR_CODES)

        def module(name, **attrs):
            m = types.ModuleType(name)
            m.__dict__.update(attrs)
            return m

        messages = {"Base_pb2": Base_pb2, "Session_pb2": Session_pb2, "DeviceConfig_pb2": DeviceConfig_pb2,
                    "VisionConfig_pb2": VisionConfig_pb2, "Errors_pb2": Errors_pb2}
        out = {
            "kortex_api": module("kortex_api"),
            "kortex_api.TCPTransport": module("kortex_api.TCPTransport", TCPTransport=TCPTransport),
            "kortex_api.RouterClient": module("kortex_api.RouterClient", RouterClient=RouterClient,
                                              RouterClientSendOptions=SendOptions),
            "kortex_api.SessionManager": module("kortex_api.SessionManager", SessionManager=SessionManager),
            "kortex_api.Exceptions": module("kortex_api.Exceptions"),
            "kortex_api.Exceptions.KException": module("kortex_api.Exceptions.KException", KException=KException),
            "kortex_api.Exceptions.KServerException": module("kortex_api.Exceptions.KServerException",
                                                             KServerException=KServerException),
            "kortex_api.Exceptions.KClientException": module("kortex_api.Exceptions.KClientException",
                                                             KClientException=KClientException),
            "kortex_api.autogen": module("kortex_api.autogen"),
            "kortex_api.autogen.messages": module("kortex_api.autogen.messages", **messages),
            "kortex_api.autogen.client_stubs": module("kortex_api.autogen.client_stubs"),
            "kortex_api.autogen.client_stubs.BaseClientRpc": module("BaseClientRpc", BaseClient=BaseClient),
            "kortex_api.autogen.client_stubs.DeviceManagerClientRpc": module(
                "DeviceManagerClientRpc", DeviceManagerClient=DeviceManagerClient),
            "kortex_api.autogen.client_stubs.VisionConfigClientRpc": module(
                "VisionConfigClientRpc", VisionConfigClient=VisionConfigClient),
        }
        for name, value in messages.items():
            out[f"kortex_api.autogen.messages.{name}"] = value
        return out

    def install(self, monkeypatch) -> FakeRobot:
        """Put the fake `kortex_api` into sys.modules for this test."""
        import sys

        for name, mod in self.modules().items():
            monkeypatch.setitem(sys.modules, name, mod)
        return self

    def api(self):
        """The `hardware.kortex_arm.KortexApi` bundle of this fake (no sys.modules)."""
        from hardware.kortex_arm import KortexApi

        m = self.modules()
        messages = m["kortex_api.autogen.messages"]
        return KortexApi(m["kortex_api.TCPTransport"].TCPTransport, m["kortex_api.RouterClient"].RouterClient,
                         m["kortex_api.RouterClient"].RouterClientSendOptions,
                         m["kortex_api.SessionManager"].SessionManager, messages.Session_pb2, messages.Base_pb2,
                         m["kortex_api.autogen.client_stubs.BaseClientRpc"].BaseClient,
                         m["kortex_api.autogen.client_stubs.DeviceManagerClientRpc"].DeviceManagerClient,
                         m["kortex_api.autogen.client_stubs.VisionConfigClientRpc"].VisionConfigClient,
                         messages.DeviceConfig_pb2, messages.VisionConfig_pb2, KServerException, KClientException,
                         messages.Errors_pb2)
