"""Pictures of the room model: a spectrogram of each industrial noise type and a rendered RIR.

    python -m studies.room_gallery [--out docs]

Writes ``noise_spectrograms.png`` (5 s of each type, seed 0, with its spectral centroid and
flatness), ``rir_example.png`` (an arm-mic RIR at RT60 0.4 s: image sources and tail, with
the Schroeder decay) and ``scattering_polar.png`` (the links' scattering around two mics of the arm in
Stat. 1, and the link model against the exact infinite-cylinder series) into `--out`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def noise_figure(out: Path) -> Path:
    from armear_jax import room as R

    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), sharex=True, sharey=True)
    for ax, kind in zip(axes.ravel(), R.NOISE_TYPES):
        x = R.industrial_noise(kind, 5 * 16000, seed=0)
        ax.specgram(x, NFFT=512, Fs=16000, noverlap=384, cmap="magma", vmin=-80, vmax=-10)
        ax.set_title(f"{kind}: centroid {R.spectral_centroid(x):.0f} Hz, flatness {R.spectral_flatness(x):.3f}",
                     fontsize=9)
    for ax in axes[:, 0]:
        ax.set_ylabel("Hz")
    for ax in axes[-1]:
        ax.set_xlabel("s")
    fig.suptitle("armear_jax industrial noises (procedural, seed 0)")
    fig.tight_layout()
    path = out / "noise_spectrograms.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def rir_figure(out: Path) -> Path:
    import jax
    import jax.numpy as jnp

    from armear_jax import room as R
    from armear_jax.arm import named_pose

    scene = R.case_scene(R.TestCase(45.0, 130.0, "drill", 0.0, 0), rt60=0.4)
    mics, _ = R.device_geometry(R.ArmDevice(tuple(float(v) for v in named_pose("stat_1"))))
    room = scene.room()
    source = jnp.asarray(scene.talker.position, jnp.float32)
    length = int(0.45 * 16000)
    ism = np.asarray(R.room_impulse_response(room, source, mics[15:16], length, order=6))[0]
    full = np.asarray(R.room_impulse_response(room, source, mics[15:16], length, order=6, tail=True,
                                              key=jax.random.PRNGKey(0)))[0]
    t = np.arange(length) / 16000
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4))
    a.plot(t * 1e3, full, lw=0.5, label="order 6 + stochastic tail (default)")
    a.plot(t * 1e3, ism, lw=0.5, label="image sources, order 6")
    a.set(xlabel="ms", ylabel="amplitude (1/r)", title="talker at 45 deg, 1.5 m -> mic 16 (Stat. 1)", xlim=(0, 250))
    a.legend(fontsize=8)
    for x, name in ((full, "order 6 + tail"), (ism, "order 6 only")):
        edc = np.cumsum(x[::-1] ** 2)[::-1]
        b.plot(t, 10 * np.log10(edc / edc[0] + 1e-12), label=name)
    b.axhline(-60, color="k", lw=0.5)
    b.axvline(0.4, color="k", lw=0.5, ls="--")
    b.set(xlabel="s", ylabel="dB", title="Schroeder decay (target RT60 0.4 s)", ylim=(-80, 2))
    b.legend(fontsize=8)
    fig.tight_layout()
    path = out / "rir_example.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


SCATTERING_FREQS = (500.0, 1000.0, 2000.0, 4000.0)


def scattering_figure(out: Path) -> Path:
    """Free-field direct path with the links' scattering (`room.scattering_factor`) against without, for a source
    circling the arm at 1.5 m and 0.8 m up; and one link's model (a sphere at the path's closest axis point) on a
    long rigid cylinder against the exact series (tests/scattering_reference.py), mic on the surface."""
    import jax.numpy as jnp

    from armear_jax import arm as A
    from armear_jax import room as R
    from tests import scattering_reference as oracle

    model = A.build_arm()
    frames = A.forward_kinematics(model, jnp.asarray(A.named_pose("stat_1"), jnp.float32))
    links = R.arm_scatterers(model, frames, order=0)
    azimuth = np.deg2rad(np.arange(0.0, 360.1, 3.0))
    sources = np.stack([1.5 * np.cos(azimuth), 1.5 * np.sin(azimuth), np.full_like(azimuth, 0.8)], -1)
    factor = np.asarray(R.scattering_factor(links, frames.mic_positions, jnp.asarray(sources, jnp.float32),
                                            np.asarray(SCATTERING_FREQS)))  # [F, C, E]
    fig = plt.figure(figsize=(14, 4.6))
    for panel, (mic, title) in enumerate(((0, "mic 1 (sub-array A, base)"), (15, "mic 16 (end effector)"))):
        ax = fig.add_subplot(1, 3, panel + 1, projection="polar")
        for f, row in zip(SCATTERING_FREQS, factor[:, mic]):
            ax.plot(azimuth, 20 * np.log10(np.abs(row)), lw=1.2, label=f"{f:g} Hz")
        ax.set_rlim(-15, 8)
        ax.set_title(f"{title}: level re free field (dB)\nsource at 1.5 m, 0.8 m up, arm in Stat. 1", fontsize=9)
        ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(-0.15, -0.15))
    ax = fig.add_subplot(1, 3, 3)
    a, angle = 0.046, np.deg2rad(np.arange(0.0, 180.1, 5.0))
    mics = np.stack([a * np.cos(angle), a * np.sin(angle), np.zeros_like(angle)], -1)
    cylinder = R.Scatterers(jnp.asarray([[0.0, 0.0, -2.0]], jnp.float32), jnp.asarray([[0.0, 0.0, 2.0]], jnp.float32),
                            jnp.asarray([a], jnp.float32))
    model_ratio = np.asarray(R.scattering_factor(cylinder, jnp.asarray(mics * 1.0001, jnp.float32),
                                                 jnp.asarray([[200.0, 0.0, 0.0]], jnp.float32),
                                                 np.array([1000.0, 4000.0])))[:, :, 0]
    for f, colour, row in zip((1000.0, 4000.0), ("C1", "C3"), model_ratio):
        k = 2 * np.pi * f / oracle.SPEED_OF_SOUND
        exact = oracle.rigid_cylinder_plane_wave(k, a, mics[:, :2], np.pi) / np.exp(1j * k * mics[:, 0])
        ax.plot(np.rad2deg(angle), 20 * np.log10(np.abs(exact)), colour, label=f"infinite cylinder, {f:g} Hz")
        ax.plot(np.rad2deg(angle), 20 * np.log10(np.abs(row)), colour + "--", label=f"link model, {f:g} Hz")
    ax.set(xlabel="angle on the surface from the lit side (deg)", ylabel="dB re free field",
           title="a 9.2 cm link, plane wave at normal incidence", xlim=(0, 180))
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "scattering_polar.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for make in (noise_figure, rir_figure, scattering_figure):
        print(f"wrote {make(args.out)}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
