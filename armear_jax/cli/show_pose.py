"""`armear show-pose`: render the arm at a pose with its microphones marked and numbered."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--pose", default="home",
                       help="a named pose (home, retract, vertical, stat_1..3, face_detection; default home), seven "
                            "comma-separated angles in degrees, or a pose file (JSON with \"q_deg\", e.g. from "
                            "armear optimise-pose)")
    group.add_argument("--q", type=float, nargs=7, metavar="DEG", help="seven joint angles in degrees")
    parser.add_argument("--layout", type=Path, default=None, help="mic layout JSON (default: the shipped layout)")
    parser.add_argument("--out", type=Path, default=Path("armear_out/pose"), help="output folder")
    parser.add_argument("--width", type=int, default=960)
    parser.add_argument("--height", type=int, default=720)


def _project(points: np.ndarray, camera_position, camera_rotation, fovy_deg: float, width: int, height: int):
    """Pixel coordinates of world points for a MuJoCo camera (looks along -z, y up)."""
    local = (points - camera_position) @ camera_rotation  # [N, 3] in the camera frame
    focal = 0.5 * height / np.tan(np.deg2rad(fovy_deg) / 2)
    u = width / 2 + focal * local[:, 0] / -local[:, 2]
    v = height / 2 - focal * local[:, 1] / -local[:, 2]
    return np.stack([u, v], -1)


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import jax.numpy as jnp
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import mujoco

    from armear_jax.arm.kinematics import build_arm, forward_kinematics
    from armear_jax.arm.layout import load_layout
    from armear_jax.arm.poses import named_poses
    from armear_jax.arm.safety import check_pose
    from armear_jax.arm.scene import scene_xml
    from armear_jax.cli.arguments import format_q, parse_pose

    try:
        q = np.deg2rad(np.asarray(args.q, float)) if args.q is not None else parse_pose(args.pose)
        layout = load_layout(args.layout) if args.layout is not None else None
    except ValueError as error:
        print(f"armear show-pose: {error}")
        return 2
    if args.q is not None:
        label = "q = " + ", ".join(f"{v:g}" for v in args.q) + " deg"
    else:
        label = args.pose if args.pose in named_poses() else f"{Path(args.pose).name} (q = {format_q(q)} deg)"
    arm = build_arm(layout, world_extras=scene_xml())
    frames = forward_kinematics(arm, jnp.asarray(q, jnp.float32))
    mics = np.asarray(frames.mic_positions)
    report = check_pose(arm, q)

    model = arm.mj_model
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    option = mujoco.MjvOption()
    option.sitegroup[:] = 1
    option.geomgroup[3] = 1  # the link capsules (collision class)
    with mujoco.Renderer(model, args.height, args.width) as renderer:
        renderer.update_scene(data, camera="overview", scene_option=option)
        image = renderer.render()
    cam = model.camera("overview").id
    pixels = _project(mics, data.cam_xpos[cam], data.cam_xmat[cam].reshape(3, 3), float(model.cam_fovy[cam]),
                      args.width, args.height)
    args.out.mkdir(parents=True, exist_ok=True)
    fig = plt.figure(figsize=(args.width / 100, args.height / 100), dpi=100)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.imshow(image)
    for k, (u, v) in enumerate(pixels):
        ax.annotate(str(k + 1), (u, v), xytext=(4, -4), textcoords="offset points", color="yellow", fontsize=9,
                    weight="bold")
    ax.set_axis_off()
    ax.text(10, 25, f"{label}  |  safety: {'OK' if report.ok else 'VIOLATION'}", color="white", fontsize=11)
    render_path = args.out / "render.png"
    fig.savefig(render_path)
    plt.close(fig)

    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    start, end = np.asarray(frames.capsule_start), np.asarray(frames.capsule_end)
    for s, e in zip(start, end, strict=True):
        ax.plot(*np.stack([s, e]).T, color="0.4", lw=6, alpha=0.6)
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    for k, p in enumerate(mics):
        ax.scatter(*p, color=colors[min(k // 4, 3)], s=20)
        ax.text(*p, str(k + 1), fontsize=7)
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title=f"mic positions, {label}")
    ax.set_box_aspect((1, 1, 1))
    centre, half = mics.mean(0), 0.6
    ax.set(xlim=(centre[0] - half, centre[0] + half), ylim=(centre[1] - half, centre[1] + half),
           zlim=(max(centre[2] - half, -0.1), max(centre[2] - half, -0.1) + 2 * half))
    plot_path = args.out / "mics_3d.png"
    fig.savefig(plot_path, dpi=110)
    plt.close(fig)
    print(f"pose {label}: end effector at {np.round(np.asarray(frames.end_effector_position), 4).tolist()} m; "
          f"safety {'OK' if report.ok else 'VIOLATION: ' + '; '.join(report.violations)}")
    print(f"wrote {render_path} and {plot_path}")
    return 0
