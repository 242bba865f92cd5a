"""`armear localize`: the talker's azimuth in a user's own 16-channel recording.

The paper's SSL (BLSTM masks, whitened SRP-PHAT on online SCMs, median azimuth over frames) on the
chosen sub-arrays, with the mic positions of the arm at the pose the recording was made at
(``--localiser srp-phat`` or ``gevd-music`` for another method, `armear_jax.localisation`). Prints
the median azimuth (degrees, robot base frame: 0 = +x, counter-clockwise seen from above) and writes
``DIR/srp_map.png`` and ``DIR/localize.json`` (its ``"pose"`` is a pose-file object, ``{"q_deg", "q_rad",
"given"}``: `armear_jax.arm.poses` reads it).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from armear_jax.cli.arguments import POSE_HELP, load_layout_arg, parse_pose
from armear_jax.cli.recordings import load_recording, masks_for
from armear_jax.localisation import LOCALISER_TITLES, LOCALISERS

PROG = "armear localize"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", type=Path, metavar="IN.wav", help="the multichannel recording (any sample rate)")
    parser.add_argument("--pose", required=True, help=POSE_HELP)
    parser.add_argument("--subarrays", default="A,B", help="sub-arrays whose mics localise, from A-D (default A,B)")
    parser.add_argument("--localiser", choices=tuple(LOCALISERS), default="whitened-srp-phat",
                        help="whitened-srp-phat (the paper's), srp-phat (plain, no masks) or gevd-music "
                             "(default whitened-srp-phat)")
    parser.add_argument("--alpha", type=float, default=0.1, help="online SCM adaptation rate in (0, 1] (default 0.1)")
    parser.add_argument("--weights", type=Path, default=None, help="mask network weights (default: the shipped model)")
    parser.add_argument("--layout", type=Path, default=None, help="mic layout JSON (default: the shipped layout)")
    parser.add_argument("--out", type=Path, default=Path("armear_out/localize"), help="output folder")


def _subarray_channels(text: str, num_mics: int) -> tuple[list[str], np.ndarray]:
    from armear_jax.synthetic import SUBARRAYS

    names = [s.strip().upper() for s in text.split(",") if s.strip()]
    unknown = [s for s in names if s not in SUBARRAYS]
    if not names or unknown:
        raise ValueError(f"--subarrays {text!r}: expected comma-separated names from {', '.join(SUBARRAYS)} "
                         f"(e.g. A,B); got {', '.join(map(repr, unknown)) or 'none'}.")
    if len(set(names)) != len(names):
        raise ValueError(f"--subarrays {text!r} names a sub-array twice; expected each at most once.")
    channels = np.concatenate([np.arange(16)[SUBARRAYS[s]] for s in names])
    if channels.max() >= num_mics:
        raise ValueError(f"--subarrays {text!r} needs mics up to {channels.max() + 1}; the layout has {num_mics}.")
    return names, channels


def write_srp_map(path: Path, ssl, title: str, hop_seconds: float) -> None:
    """The per-frame SRP map, max over elevation in 2-degree azimuth bins, each frame scaled to its own range."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    power, grid = np.asarray(ssl.power_map), np.asarray(ssl.grid)
    bins = (np.rad2deg(np.arctan2(grid[:, 1], grid[:, 0])) % 360 // 2).astype(int)
    profile = np.full((power.shape[0], 180), -np.inf)
    np.maximum.at(profile.T, bins, power.T)
    empty = np.isinf(profile[0])  # 2-degree bins no grid direction falls in: take the nearest filled bin
    if empty.any() and not empty.all():
        filled = np.nonzero(~empty)[0]
        gap = np.abs(np.nonzero(empty)[0][:, None] - filled[None, :])
        nearest = filled[np.argmin(np.minimum(gap, 180 - gap), axis=1)]
        profile[:, empty] = profile[:, nearest]
    profile[np.isinf(profile)] = float(power.min())
    # a 2-degree bin may hold only directions far above or below the horizon (the grid is ~4 degrees apart):
    # take the max over each bin and its two neighbours so those bins do not show as dark stripes
    profile = np.maximum(profile, np.maximum(np.roll(profile, 1, axis=1), np.roll(profile, -1, axis=1)))
    # each frame scaled to [0, 1] (the estimate is each frame's peak; the first frames, before the online SCMs
    # settle, would swamp one global scale)
    low, high = profile.min(axis=1, keepdims=True), profile.max(axis=1, keepdims=True)
    profile = (profile - low) / np.maximum(high - low, 1e-12)
    fig, ax = plt.subplots(figsize=(8, 3.4))
    image = ax.imshow(profile.T, aspect="auto", origin="lower", extent=[0, power.shape[0] * hop_seconds, 0, 360],
                      cmap="magma", vmin=0.0, vmax=1.0)
    fig.colorbar(image, ax=ax, pad=0.01, label="power (per frame)")
    ax.axhline(ssl.azimuth_deg, color="lime", lw=1, label=f"median estimate {ssl.azimuth_deg:.1f} deg")
    ax.set(xlabel="time (s)", ylabel="azimuth (deg)", title=title)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    try:
        q = parse_pose(args.pose)
        layout = load_layout_arg(args.layout)
        names, channels = _subarray_channels(args.subarrays, layout.num_mics)
        if not 0.0 < args.alpha <= 1.0:
            raise ValueError(f"--alpha must be in (0, 1]; got {args.alpha:g}.")
        audio = load_recording(args.input, layout.num_mics,
                               "the shipped layout" if args.layout is None else f"layout {args.layout}")
    except ValueError as error:
        print(f"{PROG}: {error}")
        return 2

    import jax.numpy as jnp

    import armear_jax as aj
    from armear_jax import pipeline as P
    from armear_jax.arm.kinematics import build_arm, mic_positions
    from armear_jax.arm.poses import pose_json
    from armear_jax.stft import HOP

    result = masks_for(args, audio, q, PROG)
    if isinstance(result, int):
        return result
    spectrum, masks = result
    mics = mic_positions(build_arm(layout), jnp.asarray(q, jnp.float32))
    ssl = P.localise(spectrum[channels], masks[channels], mics[channels], aj.icosphere(4), float(args.alpha),
                     args.localiser)

    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    label = "+".join(names)
    write_srp_map(out / "srp_map.png", ssl, f"{LOCALISER_TITLES[args.localiser]}, sub-arrays {label} (max over elevation)",
                  HOP / aj.SAMPLE_RATE)
    report = {
        "input": str(args.input),
        "azimuth_deg": ssl.azimuth_deg,
        "frame_azimuths_deg": [float(a) for a in ssl.frame_azimuths_deg],
        "frame_seconds": HOP / aj.SAMPLE_RATE,
        "pose": {**pose_json(q), "given": args.pose},  # the pose-file format: `armear_jax.arm.load_pose_file` reads it
        "subarrays": names,
        "mics": [int(c) + 1 for c in channels],
        "localiser": args.localiser,
        "alpha": float(args.alpha),
        "masks": "dnn",
        "weights": None if args.weights is None else str(args.weights),
        "layout": None if args.layout is None else str(args.layout),
    }
    (out / "localize.json").write_text(json.dumps(report, indent=2))
    print(f"azimuth: {ssl.azimuth_deg:.1f} deg (median over {len(ssl.frame_azimuths_deg)} frames, sub-arrays "
          f"{label}, {args.localiser}, alpha {args.alpha:g})")
    print(f"wrote {out / 'srp_map.png'} and {out / 'localize.json'}")
    return 0
