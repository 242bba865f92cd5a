"""`armear deploy`, `armear record`, `armear calibrate`: the real-arm subcommands.

One module per subcommand (the `armear_jax.cli.SUBCOMMANDS` contract: ``add_arguments(parser)``
and ``run(args) -> int``); the shared pieces are here. Heavy imports (JAX, the Kortex API,
sounddevice) happen inside ``run`` so ``armear --help`` stays fast.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

__all__ = ["resolve_pose", "add_connection_arguments", "add_recorder_arguments",
           "recorder_config", "parse_channel_map"]

IP_ENV = "ARMEAR_KORTEX_IP"


def resolve_pose(text: str) -> np.ndarray:
    """A named pose (home, retract, ...), seven comma-separated angles in degrees, or a pose file -> ``[7]`` rad,
    within the joint limits: the same parser as ``armear enhance --pose`` (`armear_jax.cli.arguments.parse_pose`,
    pose files read by `armear_jax.arm.load_pose_file`)."""
    from armear_jax.cli.arguments import parse_pose

    return parse_pose(text)


def add_connection_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ip", default=os.environ.get(IP_ENV, "192.168.1.10"),
                        help=f"the arm's address (default ${IP_ENV} or 192.168.1.10)")
    parser.add_argument("--port", type=int, default=10000, help="Kortex TCP port (default 10000)")
    parser.add_argument("--credentials", type=Path, default=None,
                        help="JSON file with username/password (default: $ARMEAR_KORTEX_USER/PASSWORD, "
                             "$ARMEAR_KORTEX_CONFIG or ~/.config/armear/kortex.json)")


def parse_channel_map(text: str | None) -> tuple[int, ...] | None:
    """``"0,1,...,15"`` or a JSON file holding a list (entry d = mic index of device channel d)."""
    if text is None:
        return None
    if Path(text).exists():
        return tuple(int(v) for v in json.loads(Path(text).read_text()))
    return tuple(int(v) for v in text.split(","))


def add_recorder_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--device", default="16SoundsUSB", help="capture device name substring (default 16SoundsUSB)")
    parser.add_argument("--samplerate", type=int, default=48000, choices=(16000, 48000), help="device rate (Hz)")
    parser.add_argument("--dtype", default="int32", choices=("int32", "float32"), help="32-bit frame format")
    parser.add_argument("--channel-map", default=None,
                        help="16 comma-separated mic indices (0-based) of device channels 0..15, or a JSON file")
    parser.add_argument("--on-overrun", default="warn", choices=("count", "warn", "raise"))


def recorder_config(args: argparse.Namespace):
    from hardware.recorder import RecorderConfig

    return RecorderConfig(device=args.device, samplerate=args.samplerate, dtype=args.dtype,
                          channel_map=parse_channel_map(args.channel_map), on_overrun=args.on_overrun)
