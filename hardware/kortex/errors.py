"""The errors of `hardware.kortex_arm`, and Kortex's error codes turned into a sentence saying what to do.

Kortex's `KServerException` / `KClientException` and client timeouts become `KortexDeviceError` (a
`KortexError`, so a RuntimeError) with the server's code, sub-code and that sentence (`device_error`).
"""

from __future__ import annotations

import signal

__all__ = ["KortexError", "KortexConnectionError", "KortexDeviceError", "UnsafeMotionError", "MotionFailed",
           "MotionAborted", "MotionTimeout", "MotionInterrupted", "device_error", "enum_name", "sub_code", "advice",
           "USER_ENV", "PASSWORD_ENV", "NOT_OFFERED", "ROBOT_NOT_MOVING"]

USER_ENV, PASSWORD_ENV = "ARMEAR_KORTEX_USER", "ARMEAR_KORTEX_PASSWORD"  # the Kortex login (session.load_credentials)
# Kinova's enum values (kortex api_python/doc/markdown/enums), used where the module lacks the names.
ERROR_CODES = {0: "ERROR_NONE", 1: "ERROR_PROTOCOL_SERVER", 2: "ERROR_PROTOCOL_CLIENT", 3: "ERROR_DEVICE",
               4: "ERROR_INTERNAL"}  # Api.ErrorCodes
NOT_OFFERED = {2: "UNIMPLEMENTED", 4: "UNSUPPORTED_SERVICE", 5: "UNSUPPORTED_METHOD"}  # Api.SubErrorCodes
ROBOT_NOT_MOVING = 19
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


class KortexError(RuntimeError):
    """Base of this package's errors."""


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


class MotionInterrupted(KeyboardInterrupt):
    """Ctrl-C, SIGTERM or SIGHUP during a move; Base.Stop() was sent. Still a KeyboardInterrupt, so it ends
    the program; `signum` says which signal (exit status 128 + signum)."""

    def __init__(self, message: str, signum: int = signal.SIGINT):
        super().__init__(message)
        self.signum = int(signum)


def enum_name(enum, value, table: dict) -> str:
    """The name of Kortex enum `value` (from the protobuf `enum`, else `table`, else ``#value``)."""
    try:
        return str(enum.Name(value))
    except (AttributeError, ValueError, TypeError):
        entry = table.get(value)
        return entry[0] if isinstance(entry, tuple) else entry or f"#{value}"


def sub_code(error) -> int | None:
    """The SubErrorCodes value of a Kortex exception (both types keep an `error` Frame.Error), else None."""
    sub = getattr(getattr(error, "error", None), "error_sub_code", None)
    if sub is None and hasattr(error, "get_error_sub_code"):
        sub = error.get_error_sub_code()
    return None if sub is None else int(sub)


def advice(code: int | None) -> str:
    """What to do about a Kortex SubErrorCodes value (a sentence)."""
    return SUB_ERRORS.get(code, ("", DEFAULT_ADVICE))[1]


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
    sub = sub_code(error)
    description = str(getattr(info, "error_sub_string", "") or "").strip() or str(error).strip()
    code_name = enum_name(getattr(errors_pb2, "ErrorCodes", None), code, ERROR_CODES) if code is not None else "?"
    sub_name = enum_name(getattr(errors_pb2, "SubErrorCodes", None), sub, SUB_ERRORS) if sub is not None else "?"
    side = "the Kortex client failed" if code == 2 else "the arm refused it"
    return KortexDeviceError(f"{what}: {side} with {code_name}/{sub_name} (code {code}, sub-code {sub}): "
                             f"{description}. {advice(sub)}", code, sub, code_name, sub_name, description)
