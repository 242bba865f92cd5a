"""The figures of a simulated run (`armear demo`): matplotlib and MuJoCo rendering, an edge of the toolkit."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armear_jax.localisation import LOCALISER_TITLES
from armear_jax.stft import HOP, SAMPLE_RATE

__all__ = ["FIGURES", "draw_figures"]

FIGURES = ("scene_top.png", "arm_poses.png", "srp_map.png", "spectrograms.png")


def draw_figures(out: Path, world, result, model, localiser: str = "whitened-srp-phat") -> list[str]:
    """Draw the run's figures into `out`: the scene from above, the arm at its poses beside the wrist camera's view,
    the SSL map and the spectrograms. `world` is the `simulation.World`, `result` the `PipelineResult`, `model`
    the scene's `ArmModel`, `localiser` the SSL method's name. Returns the file names (`FIGURES`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    poses = {"start": result.first.q}
    if result.second is not None:
        poses["listening"] = result.second.q
    for name, figure in zip(FIGURES, (_scene_top(plt, world, result, model, poses),
                                      _arm_poses(plt, world, result, model, poses),
                                      _srp_map(plt, world, result, localiser),
                                      _spectrograms(plt, result)), strict=True):
        figure.savefig(out / name, dpi=100 if name == "arm_poses.png" else 110)
        plt.close(figure)
    return list(FIGURES)


def _scene_top(plt, world, result, model, poses):
    import jax.numpy as jnp

    from armear_jax.arm import forward_kinematics

    fig, ax = plt.subplots(figsize=(6, 6))
    lo, hi = world.environment.room_min, world.environment.room_max
    ax.add_patch(plt.Rectangle(lo[:2], hi[0] - lo[0], hi[1] - lo[1], fill=False, lw=1.5, color="0.3"))
    for (name, q), color in zip(poses.items(), ("0.55", "tab:blue"), strict=False):
        f = forward_kinematics(model, jnp.asarray(q, jnp.float32))
        for s, e in zip(np.asarray(f.capsule_start), np.asarray(f.capsule_end), strict=True):
            ax.plot([s[0], e[0]], [s[1], e[1]], color=color, lw=5, alpha=0.6, solid_capstyle="round")
        m = np.asarray(f.mic_positions)
        ax.scatter(m[:, 0], m[:, 1], s=10, color=color, zorder=3, label=f"arm + mics, {name} pose")
    face, noise = np.asarray(world.face), np.asarray(world.scene.noises[0].position)
    ax.scatter(*face[:2], marker="*", s=260, c="tab:green", zorder=4, label="talker (face)")
    ax.scatter(*noise[:2], marker="X", s=140, c="tab:red", zorder=4, label="noise loudspeaker")
    if result.face is not None:
        ax.scatter(*result.face[:2], marker="+", s=200, c="k", zorder=5, label="face estimate (camera + depth)")
    a = np.deg2rad(result.ssl.azimuth_deg)
    ax.plot([0, 2.2 * np.cos(a)], [0, 2.2 * np.sin(a)], "k--", lw=1, label=f"SSL {result.ssl.azimuth_deg:.0f} deg")
    ax.set(aspect="equal", xlim=(lo[0] - 0.1, hi[0] + 0.1), ylim=(lo[1] - 0.1, hi[1] + 0.1), xlabel="x (m)",
           ylabel="y (m)", title="the scene from above (base frame)")
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _arm_poses(plt, world, result, model, poses):
    """The arm at its poses (MuJoCo, an overview camera beside the base-talker line) and the wrist camera's view."""
    import mujoco

    data = mujoco.MjData(model.mj_model)
    option = mujoco.MjvOption()
    option.sitegroup[:] = 1
    option.geomgroup[3] = 1  # the link capsules
    view = mujoco.MjvCamera()  # the talker on the right
    view.type = mujoco.mjtCamera.mjCAMERA_FREE
    toward = np.arctan2(world.face[1], world.face[0])
    view.lookat[:] = [0.6 * np.cos(toward), 0.6 * np.sin(toward), 0.45]
    view.distance, view.azimuth, view.elevation = 3.2, float(np.rad2deg(toward)) - 90.0, -12.0
    images = []
    with mujoco.Renderer(model.mj_model, 480, 640) as renderer:
        for q in poses.values():
            data.qpos[:] = q
            mujoco.mj_forward(model.mj_model, data)
            renderer.update_scene(data, camera=view, scene_option=option)
            images.append(renderer.render().copy())
    panels = [(f"{name} pose", image) for name, image in zip(poses, images, strict=True)]
    search = result.search
    if search is not None and search.image is not None:
        panels.append(("wrist camera at the look pose", search.image))
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.9))
    for ax, (title, image) in zip(np.atleast_1d(axes), panels, strict=True):
        ax.imshow(image)
        if title.startswith("wrist") and search.face is not None:
            x, y, w, h = search.face.box
            ax.add_patch(plt.Rectangle((x, y), w, h, fill=False, color="lime", lw=2))
            ax.text(x, y - 6, f"face {search.face.score:.2f}", color="lime", fontsize=8)
        ax.set_title(title, fontsize=10)
        ax.set_axis_off()
    fig.tight_layout()
    return fig


def _srp_map(plt, world, result, localiser):
    """The SSL map, max over elevation in 2-degree azimuth bins, per frame."""
    power, grid = result.ssl.power_map, result.ssl.grid
    bins = (np.rad2deg(np.arctan2(grid[:, 1], grid[:, 0])) % 360 // 2).astype(int)
    profile = np.full((power.shape[0], 180), -np.inf)
    np.maximum.at(profile.T, bins, power.T)
    profile[np.isinf(profile)] = float(power.min())
    face, noise = np.asarray(world.face), np.asarray(world.scene.noises[0].position)
    fig, ax = plt.subplots(figsize=(8, 3.4))
    ax.imshow(profile.T, aspect="auto", origin="lower", extent=[0, power.shape[0] * HOP / SAMPLE_RATE, 0, 360],
              cmap="magma")
    ax.axhline(np.rad2deg(np.arctan2(face[1], face[0])) % 360, color="c", ls="--", lw=1, label="talker")
    ax.axhline(np.rad2deg(np.arctan2(noise[1], noise[0])) % 360, color="w", ls=":", lw=1, label="noise")
    ax.axhline(result.ssl.azimuth_deg, color="lime", lw=1, label="median estimate")
    ax.set(xlabel="time (s)", ylabel="azimuth (deg)",
           title=f"{LOCALISER_TITLES[localiser]}, sub-arrays A+B (max over elevation)")
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig


def _spectrograms(plt, result):
    from armear_jax.beamforming import REFERENCE_MIC
    from armear_jax.stft import stft

    clips = [("mic 16, start pose", result.first.audio[REFERENCE_MIC])]
    if result.second is not None:
        clips.append(("mic 16, listening pose", result.second.audio[REFERENCE_MIC]))
    clips.append((f"beamformer output (ref. mic {result.reference + 1})", result.enhanced))
    levels = [20 * np.log10(np.abs(np.asarray(stft(clip[None].astype(np.float32))[0])) + 1e-6) for _, clip in clips]
    top = max(float(np.max(db)) for db in levels)
    fig, axes = plt.subplots(1, len(clips), figsize=(4.6 * len(clips), 3.4), sharey=True)
    for ax, (title, _), db in zip(axes, clips, levels, strict=True):
        ax.imshow(db, aspect="auto", origin="lower", vmin=top - 70, vmax=top, cmap="viridis",
                  extent=[0, db.shape[1] * HOP / SAMPLE_RATE, 0, SAMPLE_RATE / 2000])
        ax.set(title=title, xlabel="time (s)")
    axes[0].set_ylabel("frequency (kHz)")
    fig.tight_layout()
    return fig
