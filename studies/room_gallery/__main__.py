"""Pictures of the room model: a spectrogram of each industrial noise type and a rendered RIR.

    python -m studies.room_gallery [--out docs]

Writes ``noise_spectrograms.png`` (5 s of each type, seed 0, with its spectral centroid and
flatness) and ``rir_example.png`` (an arm-mic RIR at RT60 0.4 s: image sources and tail, with
the Schroeder decay) into `--out`.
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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for make in (noise_figure, rir_figure):
        print(f"wrote {make(args.out)}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
