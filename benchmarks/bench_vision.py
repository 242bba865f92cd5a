"""Benchmark the simulated wrist camera and the face detectors in one run.

    python -m benchmarks.bench_vision [--json benchmarks/results/vision_cpu.json]   # rows as `benchmarks.record`

Scene: the talker's poster 1.0 m in front of the camera in the face-detection pose. Times the
MuJoCo renders (640 x 480 colour, 480 x 270 depth, headless EGL), the 3-D localisation from 5
depth frames, and detection by MediaPipe's BlazeFace (full and short range) against OpenCV's Haar
cascade (the peer) on the same frame; prints medians and the ratio to Haar.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

from benchmarks.bench_core import timed  # noqa: E402


def _median(fn, repeats: int = 20) -> float:
    return timed(fn, repeats)[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None, help="write the results to this JSON file")
    args = parser.parse_args()

    from armear_jax import arm as A
    from armear_jax import vision as V
    from benchmarks.bench_core import machine

    print(f"machine: {machine()}")
    environment = A.Environment(talker=(1.414, 0.0, 0.85))
    q = V.look_pose(0.0)
    with V.SimulatedCamera(A.build_scene(environment)) as camera:
        t_one = _median(lambda: camera.capture(q, frames=1))
        t_five = _median(lambda: camera.capture(q, frames=5))
        capture = camera.capture(q, frames=5)
    rows = [("capture: colour + 1 depth frame (render, noise, FK)", t_one, None),
            ("capture: colour + 5 depth frames", t_five, None)]
    detectors = {name: V.FaceDetector(*args) for name, args in
                 {"haar": ("haar",), "mediapipe full range": ("mediapipe", "full_range"),
                  "mediapipe short range": ("mediapipe", "short_range")}.items()}
    t_haar = _median(lambda: detectors["haar"].detect(capture.rgb))
    for name, detector in detectors.items():
        t = _median(lambda d=detector: d.detect(capture.rgb))
        found = detector.detect(capture.rgb).found
        rows.append((f"detect, {name} (face found: {found})", t, t_haar / t))
    box = detectors["mediapipe full range"].detect(capture.rgb).best.box
    rows.append(("3-D face position from 5 depth frames", _median(lambda: V.face_position(capture, box)), None))
    for detector in detectors.values():
        detector.close()
    print(f"\n**Machine: {machine()}**\n")
    print("| task | median | speed vs Haar |")
    print("|---|---|---|")
    for name, t, ratio in rows:
        print(f"| {name} | {t * 1e3:.1f} ms | {'' if ratio is None else f'**{ratio:.1f}x**'} |")
    if args.json:
        from benchmarks.record import row, write_results

        frame = f"RGB frame {list(capture.rgb.shape)}"
        measured = {"capture": "colour render 640 x 480 and depth render(s), depth noise, FK",
                    "detect": f"one {frame}", "3-D": "5 depth frames and the face box"}
        write_results(args.json, "vision", [
            row(name, next(v for k, v in measured.items() if name.startswith(k)), t,
                None if ratio is None else t_haar, None if ratio is None else "OpenCV Haar cascade", table="vision")
            for name, t, ratio in rows])


if __name__ == "__main__":
    main()
