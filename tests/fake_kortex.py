"""An in-process fake of the `kortex_api` call surface that `hardware/` uses.

`FakeRobot` is the arm: it holds measured joint angles (Kortex degrees, [0, 360)), records every
call as ``(service, method)`` in `calls`, and answers ExecuteAction on a thread with
ACTION_START then ACTION_END (the angles jump to the goal) — or ACTION_ABORT (``behaviour="abort"``),
nothing at all (``"silent"``: a timeout), or Ctrl-C in the main thread (``"interrupt"``).
``fail={"Method": exception}`` makes any call raise. `install(monkeypatch)` puts the fake
modules into ``sys.modules`` so ``import kortex_api...`` finds them; `api()` gives the bundle directly.
"""

from __future__ import annotations

import _thread
import threading
import time
import types

import numpy as np

ACTION_EVENTS = {"UNSPECIFIED": 0, "ACTION_END": 1, "ACTION_ABORT": 2, "ACTION_PAUSE": 3, "ACTION_START": 4}
MOTION_CALLS = {"ExecuteAction", "ExecuteActionFromReference", "SetServoingMode", "OnNotificationActionTopic",
                "SendJointSpeedsCommand", "PlayJointTrajectory", "Stop", "ClearFaults"}
VISION_DEVICE = 9


class KServerException(Exception):
    """Like kortex_api.Exceptions.KServerException.KServerException."""

    def __init__(self, message="server error", code=1, sub_code=0):
        super().__init__(message)
        self._code, self._sub = code, sub_code

    def get_error_code(self):
        return self._code

    def get_error_sub_code(self):
        return self._sub


class Repeated(list):
    def __init__(self, factory):
        super().__init__()
        self._factory = factory

    def add(self):
        item = self._factory()
        self.append(item)
        return item


class Message:
    """A protobuf-like message: fields set in __init__, nothing else accepted."""

    _fields: dict = {}

    def __init__(self, **values):
        for name, default in self._fields.items():
            object.__setattr__(self, name, default() if callable(default) else default)
        for name, value in values.items():
            setattr(self, name, value)

    def __setattr__(self, name, value):
        if name not in self._fields:
            raise AttributeError(f"{type(self).__name__} has no field {name!r}")
        object.__setattr__(self, name, value)

    def __repr__(self):
        return f"{type(self).__name__}({', '.join(f'{k}={getattr(self, k)!r}' for k in self._fields)})"


def message(type_name, **fields):
    return type(type_name, (Message,), {"_fields": fields})


JointAngle = message("JointAngle", joint_identifier=0, value=0.0)
JointAngles = message("JointAngles", joint_angles=lambda: Repeated(JointAngle))
JointTrajectoryConstraint = message("JointTrajectoryConstraint", type=0, value=0.0)
ConstrainedJointAngles = message("ConstrainedJointAngles", joint_angles=JointAngles,
                                 constraint=JointTrajectoryConstraint)
Action = message("Action", name="", application_data="", reach_joint_angles=ConstrainedJointAngles)
Pose = message("Pose", x=0.0, y=0.0, z=0.0, theta_x=0.0, theta_y=0.0, theta_z=0.0)
IKData = message("IKData", cartesian_pose=Pose, guess=JointAngles)
NotificationOptions = message("NotificationOptions", type=0, rate_m_sec=0)
NotificationHandle = message("NotificationHandle", identifier=0)
ActionNotification = message("ActionNotification", action_event=0, abort_details=0)
ServoingModeInformation = message("ServoingModeInformation", servoing_mode=0)
CreateSessionInfo = message("CreateSessionInfo", username="", password="", session_inactivity_timeout=0,
                            connection_inactivity_timeout=0)
SendOptions = message("RouterClientSendOptions", timeout_ms=0, andForget=False, delay_ms=0)
SensorIdentifier = message("SensorIdentifier", sensor=0)
DistortionCoefficients = message("DistortionCoefficients", k1=0.0, k2=0.0, k3=0.0, p1=0.0, p2=0.0)
IntrinsicParameters = message("IntrinsicParameters", sensor=0, resolution=0, principal_point_x=0.0,
                              principal_point_y=0.0, focal_length_x=0.0, focal_length_y=0.0,
                              distortion_coeffs=DistortionCoefficients)
OptionIdentifier = message("OptionIdentifier", sensor=0, option=0)
OptionValue = message("OptionValue", sensor=0, option=0, value=0.0)
DeviceHandle = message("DeviceHandle", device_type=0, device_identifier=0, order=0)
DevicesInfo = message("DevicesInfo", device_handle=lambda: Repeated(DeviceHandle))


class _ActionEvent:
    @staticmethod
    def Name(value):  # protobuf enum API
        return {v: k for k, v in ACTION_EVENTS.items()}[value]


class FakeRobot:
    """The fake arm and its call log (see the module docstring)."""

    def __init__(self, q_deg=(0.0, 15.0, 180.0, 230.0, 0.0, 55.0, 90.0), behaviour: str = "end",
                 delay_s: float = 0.01, fail: dict | None = None, refuse_login: bool = False):
        self.q_deg = np.mod(np.asarray(q_deg, float), 360.0)
        self.behaviour, self.delay_s, self.fail = behaviour, delay_s, dict(fail or {})
        self.refuse_login = refuse_login
        self.calls: list[tuple[str, str]] = []
        self.actions: list = []
        self.session_info = None
        self.connected = self.session_open = False
        self.subscribers: dict[int, object] = {}
        self.intrinsics = {1: (653.0, 652.0, 320.5, 240.5, 4), 2: (360.0, 361.0, 240.0, 135.0, 3)}
        self.depth_units = 0.001
        self._threads: list[threading.Thread] = []

    # ------------------------------------------------------------ bookkeeping
    def call(self, service: str, method: str):
        self.calls.append((service, method))
        if method in self.fail:
            raise self.fail[method]

    def names(self) -> list[str]:
        return [method for _, method in self.calls]

    def motion_calls(self) -> list[str]:
        return [m for m in self.names() if m in MOTION_CALLS]

    def join(self, timeout=2.0):
        for thread in self._threads:
            thread.join(timeout)

    # ------------------------------------------------------------ the arm answering an action
    def _notify(self, event: int):
        for callback in list(self.subscribers.values()):
            callback(ActionNotification(action_event=event, abort_details=7 if event == 2 else 0))

    def _run_action(self, action):
        time.sleep(self.delay_s)
        self._notify(ACTION_EVENTS["ACTION_START"])
        time.sleep(self.delay_s)
        if self.behaviour == "end":
            target = sorted(action.reach_joint_angles.joint_angles.joint_angles, key=lambda a: a.joint_identifier)
            self.q_deg = np.mod([a.value for a in target], 360.0)
            self._notify(ACTION_EVENTS["ACTION_END"])
        elif self.behaviour == "abort":
            self._notify(ACTION_EVENTS["ACTION_ABORT"])
        elif self.behaviour == "interrupt":  # Ctrl-C, pressed again every 0.5 s until Base.Stop() arrives: a
            for _ in range(20):  # simulated SIGINT only flags the main thread, and a busy machine can miss one
                if ("base", "Stop") in self.calls:
                    break
                _thread.interrupt_main()
                time.sleep(0.5)
        # "silent": never answers

    def execute(self, action):
        self.actions.append(action)
        thread = threading.Thread(target=self._run_action, args=(action,), daemon=True)
        self._threads.append(thread)
        thread.start()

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
            def basicErrorCallback(exception):
                pass

            def __init__(self, transport, callback):
                robot.call("router", "__init__")
                self.transport = transport

        class SessionManager:
            def __init__(self, router):
                robot.call("session", "__init__")

            def CreateSession(self, info):
                robot.call("session", "CreateSession")
                if robot.refuse_login:
                    raise KServerException("login refused", code=11)
                robot.session_info, robot.session_open = info, True

            def CloseSession(self, options=None):
                robot.call("session", "CloseSession")
                robot.session_open = False

        def joint_angles_message(degrees):
            message_ = JointAngles()
            for i, value in enumerate(degrees):
                angle = message_.joint_angles.add()
                angle.joint_identifier, angle.value = i, float(value)
            return message_

        class BaseClient:
            def __init__(self, router):
                robot.call("base", "__init__")

            def GetMeasuredJointAngles(self):
                robot.call("base", "GetMeasuredJointAngles")
                return joint_angles_message(robot.q_deg)

            def SetServoingMode(self, mode):
                robot.call("base", "SetServoingMode")

            def OnNotificationActionTopic(self, callback, options):
                robot.call("base", "OnNotificationActionTopic")
                handle = NotificationHandle(identifier=len(robot.subscribers) + 1)
                robot.subscribers[handle.identifier] = callback
                return handle

            def Unsubscribe(self, handle):
                robot.call("base", "Unsubscribe")
                robot.subscribers.pop(handle.identifier, None)

            def ExecuteAction(self, action):
                robot.call("base", "ExecuteAction")
                robot.execute(action)

            def Stop(self):
                robot.call("base", "Stop")

            def ClearFaults(self):
                robot.call("base", "ClearFaults")

            def ComputeForwardKinematics(self, angles):
                robot.call("base", "ComputeForwardKinematics")
                robot.fk_input = [a.value for a in angles.joint_angles]
                return Pose(x=0.4567, y=0.0013, z=0.4337, theta_x=90.0, theta_y=0.0, theta_z=90.0)

            def ComputeInverseKinematics(self, data):
                robot.call("base", "ComputeInverseKinematics")
                robot.ik_input = data
                return joint_angles_message([a.value + 1.0 for a in data.guess.joint_angles])

        class DeviceManagerClient:
            def __init__(self, router):
                robot.call("device_manager", "__init__")

            def ReadAllDevices(self):
                robot.call("device_manager", "ReadAllDevices")
                info = DevicesInfo()
                handle = info.device_handle.add()
                handle.device_type, handle.device_identifier = DeviceConfig_pb2.VISION, VISION_DEVICE
                return info

        class VisionConfigClient:
            def __init__(self, router):
                robot.call("vision_config", "__init__")

            def GetIntrinsicParameters(self, sensor_id, device_id):
                robot.call("vision_config", "GetIntrinsicParameters")
                assert device_id == VISION_DEVICE
                fx, fy, cx, cy, resolution = robot.intrinsics[sensor_id.sensor]
                return IntrinsicParameters(sensor=sensor_id.sensor, resolution=resolution, principal_point_x=cx,
                                           principal_point_y=cy, focal_length_x=fx, focal_length_y=fy)

            def GetOptionValue(self, option_id, device_id):
                robot.call("vision_config", "GetOptionValue")
                return OptionValue(sensor=option_id.sensor, option=option_id.option, value=robot.depth_units)

        Base_pb2 = types.SimpleNamespace(
            Action=Action, JointAngles=JointAngles, JointAngle=JointAngle, IKData=IKData, Pose=Pose,
            NotificationOptions=NotificationOptions, ServoingModeInformation=ServoingModeInformation,
            ActionEvent=_ActionEvent, JOINT_CONSTRAINT_DURATION=1, JOINT_CONSTRAINT_SPEED=2,
            SINGLE_LEVEL_SERVOING=2, **ACTION_EVENTS)
        Session_pb2 = types.SimpleNamespace(CreateSessionInfo=CreateSessionInfo)
        DeviceConfig_pb2 = types.SimpleNamespace(VISION=6)
        VisionConfig_pb2 = types.SimpleNamespace(
            SensorIdentifier=SensorIdentifier, OptionIdentifier=OptionIdentifier, SENSOR_COLOR=1, SENSOR_DEPTH=2,
            OPTION_DEPTH_UNITS=29, RESOLUTION_320x240=1, RESOLUTION_424x240=2, RESOLUTION_480x270=3,
            RESOLUTION_640x480=4, RESOLUTION_1280x720=5, RESOLUTION_1920x1080=6)

        def module(name, **attrs):
            m = types.ModuleType(name)
            m.__dict__.update(attrs)
            return m

        messages = {"Base_pb2": Base_pb2, "Session_pb2": Session_pb2, "DeviceConfig_pb2": DeviceConfig_pb2,
                    "VisionConfig_pb2": VisionConfig_pb2}
        out = {
            "kortex_api": module("kortex_api"),
            "kortex_api.TCPTransport": module("kortex_api.TCPTransport", TCPTransport=TCPTransport),
            "kortex_api.RouterClient": module("kortex_api.RouterClient", RouterClient=RouterClient,
                                              RouterClientSendOptions=SendOptions),
            "kortex_api.SessionManager": module("kortex_api.SessionManager", SessionManager=SessionManager),
            "kortex_api.Exceptions": module("kortex_api.Exceptions"),
            "kortex_api.Exceptions.KServerException": module("kortex_api.Exceptions.KServerException",
                                                             KServerException=KServerException),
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
        return KortexApi(m["kortex_api.TCPTransport"].TCPTransport, m["kortex_api.RouterClient"].RouterClient,
                         m["kortex_api.RouterClient"].RouterClientSendOptions,
                         m["kortex_api.SessionManager"].SessionManager, m["kortex_api.autogen.messages"].Session_pb2,
                         m["kortex_api.autogen.messages"].Base_pb2,
                         m["kortex_api.autogen.client_stubs.BaseClientRpc"].BaseClient,
                         m["kortex_api.autogen.client_stubs.DeviceManagerClientRpc"].DeviceManagerClient,
                         m["kortex_api.autogen.client_stubs.VisionConfigClientRpc"].VisionConfigClient,
                         m["kortex_api.autogen.messages"].DeviceConfig_pb2,
                         m["kortex_api.autogen.messages"].VisionConfig_pb2)
