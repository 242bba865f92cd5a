"""`KortexArm`: the real Gen3 behind the pipeline's `ArmBackend` (docs/gen3.md §5), and the names around it.

The public entry point of `hardware.kortex` (which see for the modules): a session that stops the arm and
closes on every exception and signal (`session`), moves checked before anything is sent by the library's
checks in `armear_jax.arm.safety` (`motion`), Kortex errors a user can act on (`errors`). Kinova's
`kortex_api` is imported only when a connection is made, or injected as a `KortexApi` bundle.
"""

from hardware.kortex.arm import KortexArm as KortexArm
from hardware.kortex.commands import joint_targets_deg as joint_targets_deg
from hardware.kortex.commands import part_targets_deg as part_targets_deg
from hardware.kortex.commands import wrap_angle as wrap_angle
from hardware.kortex.errors import KortexConnectionError as KortexConnectionError
from hardware.kortex.errors import KortexDeviceError as KortexDeviceError
from hardware.kortex.errors import KortexError as KortexError
from hardware.kortex.errors import MotionAborted as MotionAborted
from hardware.kortex.errors import MotionFailed as MotionFailed
from hardware.kortex.errors import MotionInterrupted as MotionInterrupted
from hardware.kortex.errors import MotionTimeout as MotionTimeout
from hardware.kortex.errors import UnsafeMotionError as UnsafeMotionError
from hardware.kortex.errors import device_error as device_error
from hardware.kortex.session import DEFAULT_IP as DEFAULT_IP
from hardware.kortex.session import TCP_PORT as TCP_PORT
from hardware.kortex.session import Credentials as Credentials
from hardware.kortex.session import KortexApi as KortexApi
from hardware.kortex.session import load_credentials as load_credentials
from hardware.kortex.session import load_kortex_api as load_kortex_api
from hardware.kortex.settings import MAX_TURN_DEG as MAX_TURN_DEG
from hardware.kortex.settings import KortexSettings as KortexSettings
from hardware.kortex.signals import SignalInterrupt as SignalInterrupt

__all__ = ["DEFAULT_IP", "TCP_PORT", "Credentials", "load_credentials", "KortexApi", "load_kortex_api",
           "KortexSettings", "MAX_TURN_DEG", "KortexArm", "KortexError", "KortexConnectionError", "KortexDeviceError",
           "UnsafeMotionError", "MotionAborted", "MotionTimeout", "MotionFailed", "MotionInterrupted",
           "SignalInterrupt", "device_error", "joint_targets_deg", "part_targets_deg", "wrap_angle"]
