"""`armear demo`: localise and enhance a synthetic 16-channel scene, then report.

A talker (speech-like test signal) and a directional noise source in free field around the
arm's 16 mics in the Stat. 1 pose (forward kinematics of the default layout), mixed at the requested SNR on sub-array A (the paper's rule), plus a
little sensor noise. Oracle IRMs (eq. 1) feed the paper's SSL (whitened SRP-PHAT on
sub-arrays A and B, α = 0.1, median azimuth) and the Souden MVDR with reference mic 16.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--snr", type=float, default=0.0, help="SNR in dB on sub-array A (default 0)")
    parser.add_argument("--talker-doa", type=float, default=None, help="talker azimuth in degrees (default: random)")
    parser.add_argument("--noise-doa", type=float, default=None, help="noise azimuth in degrees (default: random)")
    parser.add_argument("--seconds", type=float, default=3.0, help="duration (default 3 s)")
    parser.add_argument("--out", type=Path, default=Path("armear_out/demo"), help="output folder")
    parser.add_argument("--masks", choices=("oracle", "dnn"), default="oracle",
                        help="oracle IRMs (eq. 1) or the BLSTM mask network (default oracle)")
    parser.add_argument("--weights", type=Path, default=None,
                        help="mask network weights (default: the shipped small model); e.g. WORKDIR/mask_net.msgpack")


class _Stages:
    """Prints each stage as it starts and records its wall time."""

    def __init__(self):
        self.times: dict[str, float] = {}
        self._name, self._start = None, 0.0

    def start(self, name: str):
        self.stop()
        print(f"[{len(self.times) + 1}] {name} ...", flush=True)
        self._name, self._start = name, time.perf_counter()

    def stop(self):
        if self._name is not None:
            self.times[self._name] = time.perf_counter() - self._start
            print(f"    done in {self.times[self._name]:.2f} s", flush=True)
            self._name = None


def run(args: argparse.Namespace) -> int:
    stages = _Stages()
    stages.start("importing JAX and building the scene")
    import jax
    import jax.numpy as jnp

    import armear_jax as aj

    rng = np.random.default_rng(args.seed)
    talker_doa = float(rng.uniform(0, 360)) if args.talker_doa is None else args.talker_doa % 360
    noise_doa = (talker_doa + float(rng.uniform(60, 300))) % 360 if args.noise_doa is None else args.noise_doa % 360
    n = int(args.seconds * aj.SAMPLE_RATE)
    from armear_jax import arm

    mics = arm.mic_positions(arm.build_arm(), jnp.asarray(arm.named_pose("stat_1"), jnp.float32))  # [16, 3]
    talker = jnp.array([1.5 * np.cos(np.deg2rad(talker_doa)), 1.5 * np.sin(np.deg2rad(talker_doa)), 1.2], jnp.float32)
    noise_source = jnp.array([2.0 * np.cos(np.deg2rad(noise_doa)), 2.0 * np.sin(np.deg2rad(noise_doa)), 0.8], jnp.float32)
    key_speech, key_noise, key_sensor = jax.random.split(jax.random.PRNGKey(args.seed), 3)
    speech = aj.point_source(aj.speech_like(key_speech, n), mics, talker)
    noise = aj.point_source(jax.random.normal(key_noise, (n,)), mics, noise_source)
    a = aj.SUBARRAYS["A"]
    gain = jnp.sqrt(jnp.sum(speech[a] ** 2) / jnp.sum(noise[a] ** 2) / 10 ** (args.snr / 10))
    sensor = 0.003 * jnp.sqrt(jnp.mean(speech**2)) * jax.random.normal(key_sensor, (16, n))
    noise = gain * noise + sensor
    mixture = speech + noise

    stages.start(f"STFT and {'oracle ideal ratio masks (eq. 1)' if args.masks == 'oracle' else 'DNN masks (BLSTM)'}")
    spec_y, spec_x, spec_b = aj.stft(mixture), aj.stft(speech), aj.stft(noise)
    if args.masks == "oracle":
        masks = aj.ideal_ratio_mask(spec_x, spec_b)
    else:
        config, variables = aj.load_mask_net(args.weights)
        masks = jax.jit(aj.predict_masks, static_argnums=0)(config, variables, spec_y)

    stages.start("SSL: whitened SRP-PHAT on sub-arrays A+B (online SCMs, alpha 0.1)")
    grid = aj.icosphere(4)
    ab = slice(0, 8)
    weights = aj.srp_weights(mics[ab], grid)
    whitened_map = jax.jit(aj.whitened_srp_phat_map)(spec_y[ab], aj.pool_masks(masks[ab]), weights)
    plain_map = jax.jit(aj.srp_phat_map)(spec_y[ab], weights)
    doa = float(np.rad2deg(aj.median_azimuth(aj.frame_azimuths(whitened_map, grid))))
    doa_plain = float(np.rad2deg(aj.median_azimuth(aj.frame_azimuths(plain_map, grid))))
    true_doa = float(np.rad2deg(aj.azimuth(talker)))

    stages.start("SE: Souden MVDR, reference mic 16")
    phi_xx, phi_bb = aj.masked_scms(spec_y, masks)
    enhanced = aj.istft(aj.apply_weights(aj.mvdr_weights(phi_xx, phi_bb), spec_y)[None], n)[0]
    best_ref = int(aj.select_reference(phi_xx, phi_bb))
    ref = aj.REFERENCE_MIC
    si_in, si_out = float(aj.si_sdr(mixture[ref], speech[ref])), float(aj.si_sdr(enhanced, speech[ref]))

    stages.start("writing audio, figures and report")
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    _write_outputs(out, mixture, enhanced, whitened_map, plain_map, grid, spec_y[ref], aj.stft(enhanced[None])[0],
                   mics, talker, noise_source)
    errors = {
        "whitened": float(np.rad2deg(aj.azimuth_error(np.deg2rad(doa), np.deg2rad(true_doa)))),
        "plain": float(np.rad2deg(aj.azimuth_error(np.deg2rad(doa_plain), np.deg2rad(true_doa)))),
    }
    stages.stop()
    summary = {
        "seed": args.seed, "snr_db": args.snr, "masks": args.masks, "talker_doa_deg": true_doa, "noise_doa_deg": noise_doa,
        "doa_whitened_deg": doa, "doa_plain_deg": doa_plain, "doa_error_deg": errors,
        "si_sdr_mic16_db": si_in, "si_sdr_mvdr_db": si_out, "si_sdr_improvement_db": si_out - si_in,
        "best_reference_mic_by_estimated_snr": best_ref + 1, "stage_seconds": stages.times,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    _write_report(out, summary)
    print()
    print(f"talker DoA {true_doa:6.1f} deg | whitened SRP-PHAT {doa:6.1f} deg (error {errors['whitened']:.1f}) | "
          f"plain SRP-PHAT {doa_plain:6.1f} deg (error {errors['plain']:.1f}) | noise at {noise_doa:.1f} deg")
    print(f"SI-SDR at mic 16: {si_in:5.1f} dB -> MVDR {si_out:5.1f} dB (improvement {si_out - si_in:+.1f} dB); "
          f"best reference by estimated SNR: mic {best_ref + 1}")
    print(f"outputs in {out}/ (report.md, summary.json, wavs, figures)")
    return 0


def _write_outputs(out, mixture, enhanced, whitened_map, plain_map, grid, spec_in, spec_out, mics, talker, noise_source):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import soundfile as sf

    import armear_jax as aj

    peak = float(np.max(np.abs(mixture))) or 1.0
    sf.write(out / "mixture_16ch.wav", np.asarray(mixture).T / peak, aj.SAMPLE_RATE, subtype="FLOAT")
    sf.write(out / "enhanced.wav", np.asarray(enhanced) / peak, aj.SAMPLE_RATE, subtype="FLOAT")

    bins = (np.asarray(np.rad2deg(aj.azimuth(grid))) // 2).astype(int)  # 2-degree azimuth bins
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
    for ax, power, title in [(axes[0], whitened_map, "whitened SRP-PHAT (paper)"), (axes[1], plain_map, "plain SRP-PHAT")]:
        profile = np.full((power.shape[0], 180), -np.inf)  # max over elevation in each azimuth bin: [T, 180]
        np.maximum.at(profile.T, bins, np.asarray(power).T)
        profile[np.isinf(profile)] = float(np.min(power))  # azimuth bins the grid leaves empty
        ax.imshow(profile.T, aspect="auto", origin="lower", extent=[0, power.shape[0], 0, 360], cmap="magma")
        ax.axhline(float(np.rad2deg(aj.azimuth(talker))), color="c", ls="--", lw=1, label="talker")
        ax.axhline(float(np.rad2deg(aj.azimuth(noise_source))), color="w", ls=":", lw=1, label="noise")
        ax.set(title=title + " (max over elevation)", xlabel="frame")
    axes[0].set_ylabel("azimuth (deg)")
    axes[0].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "srp_map.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
    for ax, spec, title in [(axes[0], spec_in, "mic 16 (input)"), (axes[1], spec_out, "MVDR output")]:
        db = 20 * np.log10(np.abs(np.asarray(spec)) + 1e-6)
        ax.imshow(db, aspect="auto", origin="lower", vmin=db.max() - 70, vmax=db.max(), cmap="viridis",
                  extent=[0, spec.shape[1] * 128 / aj.SAMPLE_RATE, 0, aj.SAMPLE_RATE / 2000])
        ax.set(title=title, xlabel="time (s)")
    axes[0].set_ylabel("frequency (kHz)")
    fig.tight_layout()
    fig.savefig(out / "spectrograms.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 5))
    m = np.asarray(mics)
    for name, sl in aj.SUBARRAYS.items():
        ax.scatter(m[sl, 0], m[sl, 1], s=18, label=f"sub-array {name}")
    ax.scatter(*np.asarray(talker)[:2], marker="*", s=200, c="c", label="talker")
    ax.scatter(*np.asarray(noise_source)[:2], marker="X", s=120, c="k", label="noise")
    ax.set(aspect="equal", xlabel="x (m)", ylabel="y (m)", title="scene from above")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "scene_top.png", dpi=110)
    plt.close(fig)


def _write_report(out: Path, s: dict) -> None:
    stage_rows = "\n".join(f"| {name} | {sec:.2f} |" for name, sec in s["stage_seconds"].items())
    out.joinpath("report.md").write_text(f"""# armear demo report

Synthetic free-field scene, the arm's 16 mics in the Stat. 1 pose (default layout), oracle masks, SNR {s['snr_db']:.1f} dB on sub-array A, seed {s['seed']}.

| quantity | value |
|---|---|
| talker DoA (truth) | {s['talker_doa_deg']:.1f} deg |
| noise DoA | {s['noise_doa_deg']:.1f} deg |
| whitened SRP-PHAT estimate | {s['doa_whitened_deg']:.1f} deg (error {s['doa_error_deg']['whitened']:.1f} deg) |
| plain SRP-PHAT estimate | {s['doa_plain_deg']:.1f} deg (error {s['doa_error_deg']['plain']:.1f} deg) |
| SI-SDR mic 16 | {s['si_sdr_mic16_db']:.2f} dB |
| SI-SDR MVDR (ref mic 16) | {s['si_sdr_mvdr_db']:.2f} dB |
| best reference by estimated SNR | mic {s['best_reference_mic_by_estimated_snr']} |

![scene](scene_top.png)

![SRP maps](srp_map.png)

![spectrograms](spectrograms.png)

| stage | seconds |
|---|---|
{stage_rows}
""")
