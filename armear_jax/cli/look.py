"""`armear look`: render the wrist camera in the simulated scene, find the talker's face, print its 3-D position.

The arm turns to `--azimuth` (default: the talker's true azimuth, as a perfect SSL would give),
takes the face-detection configuration and scans ±20° if no face is seen; every move is
safety-checked. Saves the wrist image with the detection drawn and a JSON summary.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np


def _triple(text: str) -> tuple[float, float, float]:
    values = tuple(float(v) for v in text.split(","))
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected x,y,z in metres; got {text!r}")
    return values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--talker", type=_triple, default=(1.4, 0.5, 0.85), help="face centre x,y,z in m (base frame)")
    parser.add_argument("--azimuth", type=float, default=None, help="where SSL says the talker is (deg)")
    parser.add_argument("--backend", choices=("mediapipe", "haar"), default="mediapipe")
    parser.add_argument("--no-depth-noise", action="store_true", help="render exact depth")
    parser.add_argument("--out", type=Path, default=Path("armear_out/look"), help="output folder")


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import cv2

    from armear_jax import arm as A
    from armear_jax import vision as V

    talker = np.asarray(args.talker, float)
    azimuth = args.azimuth if args.azimuth is not None else float(np.rad2deg(np.arctan2(talker[1], talker[0])))
    environment = A.Environment(talker=tuple(talker))
    camera = V.SimulatedCamera(A.build_scene(environment), noise=None if args.no_depth_noise else V.DepthNoise())
    with camera, V.FaceDetector(args.backend) as detector:
        result = V.find_talker(camera.arm, camera, detector, azimuth, A.named_pose("home"), environment)
        image = result.image if result.found else camera.capture(V.look_pose(np.deg2rad(azimuth)), frames=1).rgb
    args.out.mkdir(parents=True, exist_ok=True)
    picture = np.ascontiguousarray(image[:, :, ::-1])  # RGB -> BGR for OpenCV
    if result.found:
        x, y, w, h = (int(round(v)) for v in result.face.box)
        cv2.rectangle(picture, (x, y), (x + w, y + h), (0, 220, 0), 2)
        cv2.putText(picture, f"{result.face.score:.2f}", (x, max(y - 6, 12)), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    (0, 220, 0), 1)
    cv2.imwrite(str(args.out / "wrist.png"), picture)
    summary = {"talker_true_m": talker.tolist(), "ssl_azimuth_deg": azimuth, "found": result.found,
               "azimuths_tried_deg": list(result.tried), "skipped_unsafe": [list(s) for s in result.skipped]}
    if result.found:
        error = float(np.linalg.norm(result.position - talker))
        summary |= {"face_estimate_m": result.position.tolist(), "error_m": error, "score": result.face.score,
                    "look_pose_deg": np.rad2deg(result.q).round(2).tolist()}
        print(f"face found (score {result.face.score:.2f}) after looking at {list(result.tried)} deg")
        print(f"estimated {np.round(result.position, 4).tolist()} m, true {np.round(talker, 4).tolist()} m, "
              f"error {error * 100:.1f} cm")
    else:
        print(f"no face found after looking at {list(result.tried)} deg (unsafe: {len(result.skipped)})")
    (args.out / "look.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {args.out / 'wrist.png'} and {args.out / 'look.json'}")
    return 0 if result.found else 1
