"""Argument parsing shared by the CLI's subcommands (and `hardware.cli`): the pose a recording was made at
(`parse_pose`, behind `armear enhance/localize/show-pose --pose` and `hardware.cli.resolve_pose`; pose files are
read by `armear_jax.arm.poses`, the one reader), the mic layout and the MVDR reference.

Every function raises `ValueError` with a message that names what came and what was expected;
the subcommands print it and exit with status 2.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["POSE_HELP", "format_q", "load_layout_arg", "parse_pose", "parse_reference"]

POSE_HELP = ("the joint angles the recording was made at: a named pose (home, retract, vertical, stat_1..3, "
             "face_detection), seven comma-separated angles in degrees (e.g. --pose=0,15,180,-130,0,55,90; use '=' "
             "when the first angle is negative), or a pose file: JSON {\"q_deg\": [7 angles in degrees]}, "
             "optionally with \"q_rad\" (which must agree), as `armear optimise-pose` writes")

_EXPECTED = ("expected a named pose ({names}), seven comma-separated joint angles in degrees "
             "(e.g. 0,15,180,-130,0,55,90), or a JSON pose file with \"q_deg\" (7 numbers)")


def _names() -> str:
    from armear_jax.arm.poses import named_poses

    return ", ".join(sorted(named_poses()))


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _check_limits(q: np.ndarray, source: str) -> np.ndarray:
    from armear_jax.arm.kinematics import joint_limits

    lower, upper = joint_limits()
    for j in range(7):
        if not lower[j] - 1e-6 <= q[j] <= upper[j] + 1e-6:
            raise ValueError(f"pose {source}: joint {j + 1} at {math.degrees(q[j]):.1f} deg is outside its limits "
                             f"[{math.degrees(lower[j]):.1f}, {math.degrees(upper[j]):.1f}] deg; expected angles the "
                             "arm can take (degrees, joints 1-7 in order).")
    return q


def parse_pose(text: str) -> np.ndarray:
    """Joint angles ``[7]`` (radians) from a named pose, ``"a1,...,a7"`` in degrees, or a pose file
    (`armear_jax.arm.poses.load_pose_file`, the one format), checked against the joint limits."""
    from armear_jax.arm.poses import load_pose_file, named_pose

    text = str(text).strip()
    path = Path(text)
    if text.lower().endswith(".json") or (path.suffix and path.is_file()):
        return _check_limits(load_pose_file(path), f"file {str(path)!r}")
    if "," in text or _looks_numeric(text):
        parts = [p.strip() for p in text.split(",")]
        bad = [p for p in parts if not _looks_numeric(p)]
        if bad:
            raise ValueError(f"pose {text!r}: {bad[0]!r} is not a number; expected seven comma-separated joint "
                             "angles in degrees (e.g. 0,15,180,-130,0,55,90).")
        q = np.asarray([float(p) for p in parts], float)
        if q.size != 7:
            raise ValueError(f"pose {text!r} has {q.size} number{'s' if q.size != 1 else ''}; expected 7 "
                             "comma-separated joint angles in degrees, joints 1-7 (e.g. 0,15,180,-130,0,55,90).")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"pose {text!r} holds non-finite angles; expected 7 finite angles in degrees.")
        return _check_limits(np.deg2rad(q), repr(text))
    try:
        return named_pose(text)
    except ValueError:
        raise ValueError(f"unknown pose {text!r}; {_EXPECTED.format(names=_names())}.") from None


def format_q(q: np.ndarray) -> str:
    return ", ".join(f"{v:.1f}" for v in np.rad2deg(np.asarray(q, float)))


def load_layout_arg(path):
    """The `MicLayout` of ``--layout`` (None: the shipped 16-mic layout)."""
    from armear_jax.arm.layout import default_layout, load_layout

    return default_layout() if path is None else load_layout(path)


def parse_reference(text: str | None, num_mics: int = 16) -> int | str:
    """0-based MVDR reference channel, "auto" or "auto-sdr" from the 1-based ``--reference`` (None: the last mic, mic 16
    of the shipped layout)."""
    from armear_jax.pipeline import AUTO_REFERENCES

    if text is None:
        return num_mics - 1
    if text.strip().lower() in AUTO_REFERENCES:
        return text.strip().lower()
    try:
        mic = int(text)
    except ValueError:
        mic = None
    if mic is None or not 1 <= mic <= num_mics:
        raise ValueError(f"--reference must be 1..{num_mics}, 'auto' or 'auto-sdr'; got {text!r}.")
    return mic - 1


def add_method_arguments(parser) -> None:
    """The options every pipeline command shares: the masker weights, the MVDR reference, the localiser and the
    beamformer by name (`localisation.LOCALISERS`, `beamforming.BEAMFORMERS`; the paper's by default)."""
    from armear_jax.beamforming import BEAMFORMERS
    from armear_jax.localisation import LOCALISERS

    parser.add_argument("--weights", type=Path, default=None, help="mask network weights (default: the shipped model)")
    parser.add_argument("--reference", default="16", help="MVDR reference mic, 1-16, 'auto' or 'auto-sdr' (default 16)")
    parser.add_argument("--localiser", choices=tuple(LOCALISERS), default="whitened-srp-phat",
                        help="SSL method (default: the paper's whitened SRP-PHAT)")
    parser.add_argument("--beamformer", choices=tuple(BEAMFORMERS), default="mvdr",
                        help="enhancement filter (default: the paper's Souden MVDR)")
