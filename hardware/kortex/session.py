"""A Kortex session: credentials, the `kortex_api` bundle (and the `collections` names its protobuf needs),
and `KortexSession`, which connects, reads the joint angles, stops the arm and always closes.

Connection: TCP port 10000, ``TCPTransport`` + ``RouterClient`` + ``SessionManager.CreateSession`` with
credentials from ``ARMEAR_KORTEX_USER`` / ``ARMEAR_KORTEX_PASSWORD`` or a JSON config file, never printed,
logged or shown in a repr. The router and the Base client stay private. While connected, SIGTERM and SIGHUP
raise `SignalInterrupt`; leaving the ``with`` block on any exception sends ``Base.Stop()`` (retried, signals
held meanwhile) and closes the session.
"""

from __future__ import annotations

import collections
import collections.abc
import dataclasses
import json
import logging
import os
import stat
import time
from pathlib import Path

import numpy as np

from armear_jax.arm.kortex import kortex_degrees_to_radians
from hardware.kortex.errors import (PASSWORD_ENV, ROBOT_NOT_MOVING, USER_ENV, KortexConnectionError,
                                    KortexDeviceError, KortexError, device_error, sub_code)
from hardware.kortex.settings import KortexSettings
from hardware.kortex.signals import SignalInterrupt, in_main_thread, raise_on_exit_signals, restore, signals_held

__all__ = ["DEFAULT_IP", "TCP_PORT", "NUM_JOINTS", "Credentials", "load_credentials", "KortexApi",
           "load_kortex_api", "KortexSession"]

DEFAULT_IP = "192.168.1.10"  # docs/gen3.md §5: the factory address
TCP_PORT = 10000  # configuration / high-level API port
CONFIG_ENV = "ARMEAR_KORTEX_CONFIG"
DEFAULT_CONFIG = Path("~/.config/armear/kortex.json")
NUM_JOINTS = 7

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class Credentials:
    """Kortex login. The password never appears in repr/str (nor in logs or errors of this package)."""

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
    """Give `collections` the ABC names that kortex_api 2.x's pinned protobuf imports from it (they live only in
    `collections.abc` since Python 3.10); Kinova's own examples apply the same shim. Adds, never replaces."""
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


class KortexSession:
    """A session with the Gen3 (the connection half of `KortexArm`): connect, read the joint angles, stop, close.

    Args:
      ip, port: the arm. credentials: `Credentials`, or None to `load_credentials()` at connect time.
      settings: `KortexSettings`. api: a `KortexApi` (default: import kortex_api at connect time).
    """

    def __init__(self, ip: str = DEFAULT_IP, port: int = TCP_PORT, credentials: Credentials | None = None,
                 settings: KortexSettings = KortexSettings(), api: KortexApi | None = None):
        self.ip, self.port, self.settings = ip, int(port), settings
        self._credentials, self._api = credentials, api
        self._transport = self._router = self._session = self._base = None
        self._servoing_set = False
        self._signal_handlers: dict = {}

    def __repr__(self) -> str:
        return f"{type(self).__name__}(ip={self.ip!r}, port={self.port}, connected={self.connected})"

    @property
    def connected(self) -> bool:
        return self._base is not None

    @property
    def api(self) -> KortexApi:
        if self._api is None:
            self._api = load_kortex_api()
        return self._api

    def connect(self):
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
        if not self._signal_handlers:
            self._signal_handlers = raise_on_exit_signals()
        log.info("connected to the Gen3 at %s:%d as %r", self.ip, self.port, credentials.username)
        return self

    def close(self) -> None:
        """Close the session and disconnect (idempotent; errors are logged, not raised; signals are held
        meanwhile), then give SIGTERM and SIGHUP back their previous handlers."""
        with signals_held() as caught:
            self._close_session()
        self._release_signals()
        if caught:
            raise SignalInterrupt(caught[0])

    def __enter__(self):
        return self.connect()

    def __exit__(self, exc_type, exc, tb) -> bool:
        """Any exception leaving the block (a signal included) sends Base.Stop() first; the session is closed
        on every path, with signals held until it is."""
        with signals_held() as caught:
            if exc_type is not None and self.connected:
                ok, message = self._send_stop(self._base)
                log.log(logging.INFO if ok else logging.ERROR, "leaving the session on %s: %s",
                        exc_type.__name__, message)
            self._close_session()
        self._release_signals()
        if caught and exc_type is None:
            raise SignalInterrupt(caught[0])
        return False

    def _close_session(self) -> None:
        if self._session is not None:
            try:
                self._session.CloseSession(self._options(1.0))
            except Exception as error:  # closing must not mask the original error
                log.warning("CloseSession failed: %s", self._describe(error))
        if self._transport is not None:
            try:
                self._transport.disconnect()
            except Exception as error:
                log.warning("transport disconnect failed: %s", self._describe(error))
        self._transport = self._router = self._session = self._base = None
        self._servoing_set = False

    def _release_signals(self) -> None:
        if in_main_thread():
            restore(self._signal_handlers)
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

    def joint_angles_deg(self) -> np.ndarray:
        """Measured joint angles ``[7]`` in Kortex degrees ([0, 360)), ordered by joint identifier."""
        return self._read_deg(self._require_connection())

    def joint_angles(self) -> np.ndarray:
        """Measured joint angles ``[7]`` in radians, wrapped to [-π, π) (the library's convention)."""
        return kortex_degrees_to_radians(self.joint_angles_deg())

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
                        sub_code(error) == ROBOT_NOT_MOVING:
                    return True, "Base.Stop() was sent (the arm was not moving)"
                failures.append(self._describe(error))
                log.error("Base.Stop() failed (attempt %d): %s", attempt + 1, failures[-1])
                if attempt + 1 < self.settings.stop_attempts:
                    time.sleep(self.settings.stop_retry_s)
        return False, (f"Base.Stop() FAILED {len(failures)} times ({failures[-1]}): USE THE EMERGENCY STOP")
