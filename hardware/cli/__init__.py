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

__all__ = ["load_pose_file", "resolve_pose", "add_connection_arguments", "add_recorder_arguments",
           "recorder_config", "parse_channel_map"]

IP_ENV = "ARMEAR_KORTEX_IP"


def load_pose_file(path) -> np.ndarray:
    """Joint angles ``[7]`` rad from a pose JSON ``{"q_deg": [7 numbers], "q_rad": [7] (optional)}``;
    when both are given they must agree (to 0.01 deg, modulo 360)."""
    path = Path(path)
    try:
        entry = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"cannot read pose file {str(path)!r}: {error}") from error
    if not isinstance(entry, dict) or ("q_deg" not in entry and "q_rad" not in entry):
        raise ValueError(f"pose file {str(path)!r} must be a JSON object with \"q_deg\": [7 numbers] "
                         "(and optionally \"q_rad\").")
    values = {key: _seven(entry[key], key, path) for key in ("q_deg", "q_rad") if key in entry}
    if "q_deg" not in values:
        return values["q_rad"]
    q = np.deg2rad(values["q_deg"])
    if "q_rad" in values:
        off = np.abs(np.mod(np.rad2deg(values["q_rad"]) - values["q_deg"] + 180.0, 360.0) - 180.0)
        if np.max(off) > 0.01:
            raise ValueError(f"pose file {str(path)!r}: q_deg and q_rad disagree by {np.max(off):.3f} deg at joint "
                             f"{int(np.argmax(off)) + 1}.")
    return q


def _seven(value, key: str, path: Path) -> np.ndarray:
    try:
        q = np.asarray(value, float)
    except (TypeError, ValueError):
        q = np.zeros(0)
    if q.shape != (7,) or not np.all(np.isfinite(q)):
        raise ValueError(f"pose file {str(path)!r}: {key!r} must be 7 finite numbers; got {value!r}.")
    return q


def resolve_pose(text: str) -> np.ndarray:
    """A named pose (home, retract, ...) or a pose-file path -> ``[7]`` rad."""
    from armear_jax.arm.poses import named_pose, named_poses

    if text in named_poses():
        return named_pose(text)
    if Path(text).suffix == ".json" or Path(text).exists():
        return load_pose_file(text)
    return named_pose(text)  # raises, listing the names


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
