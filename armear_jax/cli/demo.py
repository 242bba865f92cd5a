"""`armear demo`: the paper's whole system once, in simulation, with a report.

A 5 x 5 x 2.75 m room (RT60 0.4 s), a talker (a face poster on a loudspeaker, 1.5 m away, at a
random DoA) reading two shipped test sentences, one industrial noise loudspeaker, 0 dB SNR on
sub-array A. The arm records in Stat. 1, localises with the BLSTM masks, turns, finds the face
with MediaPipe in the simulated wrist camera, moves to the listening pose by IK and records
again; the MVDR (reference mic 16) output is transcribed by Whisper base.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from armear_jax.beamforming import BEAMFORMERS
from armear_jax.grids import azimuth_error_deg
from armear_jax.localisation import LOCALISERS
from armear_jax.room.industrial import NOISE_TYPES

NOISES = NOISE_TYPES  # the paper's six, in one place: armear_jax.room.industrial


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=int, default=0, help="random seed: talker and noise DoAs, noise type, sentences")
    parser.add_argument("--snr", type=float, default=0.0, help="SNR in dB on sub-array A (default 0)")
    parser.add_argument("--noise", choices=NOISES, default=None, help="industrial noise type (default: by seed)")
    parser.add_argument("--talker-doa", type=float, default=None, help="talker azimuth in degrees (default: by seed)")
    parser.add_argument("--noise-doa", type=float, default=None, help="noise azimuth in degrees (default: by seed)")
    parser.add_argument("--talker-distance", type=float, default=1.5, help="talker distance from the base (m)")
    parser.add_argument("--masks", choices=("dnn", "oracle"), default="dnn",
                        help="the BLSTM masks (default, as deployed) or oracle IRMs (eq. 1)")
    parser.add_argument("--weights", type=Path, default=None, help="mask network weights (default: the shipped model)")
    parser.add_argument("--reference", default="16", help="MVDR reference mic, 1-16, 'auto' or 'auto-sdr' (default 16)")
    parser.add_argument("--localiser", choices=tuple(LOCALISERS), default="whitened-srp-phat",
                        help="SSL method (default: the paper's whitened SRP-PHAT)")
    parser.add_argument("--beamformer", choices=tuple(BEAMFORMERS), default="mvdr",
                        help="enhancement filter (default: the paper's Souden MVDR)")
    parser.add_argument("--realism", choices=("lab", "ideal"), default="lab",
                        help="simulated hardware: 'lab' (default: link scattering, mic mismatch, noise floors; "
                             "docs/realism.md) or 'ideal' (free-field point mics)")
    parser.add_argument("--no-asr", action="store_true", help="skip Whisper (faster)")
    parser.add_argument("--out", type=Path, default=Path("armear_out/demo"), help="output folder")


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("GLOG_minloglevel", "2")  # MediaPipe's C++ start-up chatter
    from armear_jax.cli.arguments import parse_reference

    try:
        reference = parse_reference(args.reference)
    except ValueError as error:
        print(f"armear demo: {error}")
        return 2
    t0 = time.perf_counter()
    say = lambda text: print(f"[{time.perf_counter() - t0:6.1f} s] {text}", flush=True)  # noqa: E731
    say("loading JAX, MuJoCo, MediaPipe" + ("" if args.no_asr else " and Whisper base"))
    from armear_jax import pipeline as P
    from armear_jax import simulation as S
    from armear_jax.vision import FaceDetector

    setting = S.draw_setting(args.seed, args.talker_doa, args.noise_doa, args.noise)
    speech, truth = setting.speech, setting.text
    world = S.make_world(setting.talker_doa, setting.noise_doa, setting.noise, args.snr, seed=args.seed,
                         talker_distance=args.talker_distance)
    config = P.PipelineConfig(reference=reference, environment=world.environment, localiser=args.localiser,
                              beamformer=args.beamformer)
    from armear_jax.room.realism import realism_preset

    arm, microphones, camera, model = S.simulated_backends(world, speech, config.start_q(), seed=args.seed,
                                                           realism=realism_preset(args.realism))
    masker = P.oracle_masker if args.masks == "oracle" else P.dnn_masker(args.weights)
    transcriber = None
    if not args.no_asr:
        from armear_jax.asr import Transcriber

        transcriber = Transcriber()
    say(f"talker at {setting.talker_doa:.0f} deg, {setting.noise} noise at {setting.noise_doa:.0f} deg, "
        f"SNR {args.snr:g} dB, {args.masks} masks, {args.realism} realism")
    with camera, FaceDetector() as detector:
        result = P.run_pipeline(arm, microphones, camera, detector, model, masker, config, transcriber, say)
        say("evaluating, writing audio, figures and the report")
        summary = _evaluate(args, setting, world, result, truth, transcriber, masker)
        out = args.out
        out.mkdir(parents=True, exist_ok=True)
        _write_audio(out, result)
        _figures(out, world, result, model, camera)
    summary["stage_seconds"] = result.stage_seconds | {"total": time.perf_counter() - t0}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "report.md").write_text(_report(summary))
    say("done")
    _print(summary, out)
    return 0 if result.status == "ok" else 1


def _evaluate(args, setting, world, result, truth, transcriber, masker) -> dict:
    import armear_jax as aj
    from armear_jax import pipeline as P

    ref = aj.REFERENCE_MIC
    first, second = result.first, result.second
    final = second if second is not None else first
    spectrum = aj.stft(first.audio)
    start_mvdr, _ = P.enhance(spectrum, masker(first, spectrum), result.reference, first.audio.shape[-1],
                              args.beamformer)
    si = {"mic16_start": float(aj.si_sdr(first.audio[ref], first.speech[ref])),
          "mvdr_start": float(aj.si_sdr(start_mvdr, first.speech[result.reference])),
          "mic16_listening": None if second is None else float(aj.si_sdr(second.audio[ref], second.speech[ref])),
          "mvdr_final": float(aj.si_sdr(result.enhanced, final.speech[result.reference]))}
    asr = {"reference": truth}
    if transcriber is not None:
        clips = {"mic16_start": first.audio[ref], "mvdr_final": result.enhanced}
        if second is not None:
            clips["mic16_listening"] = second.audio[ref]
        for name, clip in clips.items():
            text = result.transcript if name == "mvdr_final" else transcriber.transcribe(clip)
            asr[name] = {"text": text, "wer": float(aj.word_error_rate(truth, text)[1])}
    truth_doa = P.talker_azimuth_deg(world.scene.talker.position)
    face = result.face
    return {
        "status": result.status, "message": result.message, "seed": args.seed, "snr_db": args.snr,
        "masks": args.masks, "realism": args.realism, "noise": setting.noise, "noise_doa_deg": setting.noise_doa,
        "methods": {"localiser": args.localiser, "beamformer": args.beamformer},
        "utterances": [u.id for u in setting.utterances],
        "doa": {"truth_deg": truth_doa, "estimate_deg": result.ssl.azimuth_deg,
                "error_deg": float(azimuth_error_deg(result.ssl.azimuth_deg, truth_doa))},
        "face": {"truth_m": list(world.face), "estimate_m": None if face is None else face.tolist(),
                 "error_m": None if face is None else float(np.linalg.norm(face - np.asarray(world.face))),
                 "looked_at_deg": [] if result.search is None else list(result.search.tried)},
        "poses_deg": {"start": np.rad2deg(first.q).round(2).tolist(),
                      "look": None if result.search is None else np.rad2deg(result.search.q).round(2).tolist(),
                      "listening": None if second is None else np.rad2deg(second.q).round(2).tolist()},
        "listening": None if result.plan is None else {
            "status": result.plan.status, "target_m": result.plan.target.tolist(),
            "distance_to_face_m": result.plan.distance, "ik_error_m": result.plan.position_error,
            "reason": result.plan.reason},
        "reference_mic": result.reference + 1, "enhanced_at": result.enhanced_at,
        "si_sdr_db": si, "asr": asr, "move_seconds": result.move_seconds,
    }


def _write_audio(out: Path, result) -> None:
    import soundfile as sf

    import armear_jax as aj

    peak = float(np.max(np.abs(result.first.audio))) or 1.0
    sf.write(out / "start_16ch.wav", result.first.audio.T / peak, aj.SAMPLE_RATE, subtype="FLOAT")
    sf.write(out / "mic16_start.wav", result.first.audio[aj.REFERENCE_MIC] / peak, aj.SAMPLE_RATE, subtype="FLOAT")
    if result.second is not None:
        sf.write(out / "listening_16ch.wav", result.second.audio.T / peak, aj.SAMPLE_RATE, subtype="FLOAT")
    sf.write(out / "enhanced.wav", result.enhanced / peak, aj.SAMPLE_RATE, subtype="FLOAT")


def _figures(out: Path, world, result, model, camera) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import jax.numpy as jnp
    import matplotlib.pyplot as plt
    import mujoco

    import armear_jax as aj
    from armear_jax.arm import forward_kinematics

    poses = {"start": result.first.q}
    if result.second is not None:
        poses["listening"] = result.second.q
    frames = {k: forward_kinematics(model, jnp.asarray(q, jnp.float32)) for k, q in poses.items()}

    # the scene from above
    fig, ax = plt.subplots(figsize=(6, 6))
    lo, hi = world.environment.room_min, world.environment.room_max
    ax.add_patch(plt.Rectangle(lo[:2], hi[0] - lo[0], hi[1] - lo[1], fill=False, lw=1.5, color="0.3"))
    for (name, f), color in zip(frames.items(), ("0.55", "tab:blue"), strict=False):
        start, end = np.asarray(f.capsule_start), np.asarray(f.capsule_end)
        for s, e in zip(start, end, strict=True):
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
    fig.savefig(out / "scene_top.png", dpi=110)
    plt.close(fig)

    # the arm at its poses (MuJoCo, overview camera) and the wrist camera's view
    data = mujoco.MjData(model.mj_model)
    option = mujoco.MjvOption()
    option.sitegroup[:] = 1
    option.geomgroup[3] = 1  # the link capsules
    view = mujoco.MjvCamera()  # from the side of the base-talker line, the talker on the right
    view.type = mujoco.mjtCamera.mjCAMERA_FREE
    toward = np.arctan2(face[1], face[0])
    view.lookat[:] = [0.6 * np.cos(toward), 0.6 * np.sin(toward), 0.45]
    view.distance, view.azimuth, view.elevation = 3.2, float(np.rad2deg(toward)) - 90.0, -12.0
    images = []
    with mujoco.Renderer(model.mj_model, 480, 640) as renderer:
        for q in poses.values():
            data.qpos[:] = q
            mujoco.mj_forward(model.mj_model, data)
            renderer.update_scene(data, camera=view, scene_option=option)
            images.append(renderer.render().copy())
    wrist = None if result.search is None or result.search.image is None else result.search.image
    panels = list(zip(poses, images, strict=True)) + ([("wrist camera at the look pose", wrist)] if wrist is not None else [])
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.9))
    for ax, (title, image) in zip(np.atleast_1d(axes), panels, strict=True):
        ax.imshow(image)
        if title.startswith("wrist") and result.search.face is not None:
            x, y, w, h = result.search.face.box
            ax.add_patch(plt.Rectangle((x, y), w, h, fill=False, color="lime", lw=2))
            ax.text(x, y - 6, f"face {result.search.face.score:.2f}", color="lime", fontsize=8)
        ax.set_title(title if title.startswith("wrist") else f"{title} pose", fontsize=10)
        ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(out / "arm_poses.png", dpi=100)
    plt.close(fig)

    # the SRP map: max over elevation in 2-degree azimuth bins, per frame
    power, grid = result.ssl.power_map, result.ssl.grid
    bins = (np.rad2deg(np.arctan2(grid[:, 1], grid[:, 0])) % 360 // 2).astype(int)
    profile = np.full((power.shape[0], 180), -np.inf)
    np.maximum.at(profile.T, bins, power.T)
    profile[np.isinf(profile)] = float(power.min())
    fig, ax = plt.subplots(figsize=(8, 3.4))
    ax.imshow(profile.T, aspect="auto", origin="lower", extent=[0, power.shape[0] * 128 / aj.SAMPLE_RATE, 0, 360],
              cmap="magma")
    ax.axhline(np.rad2deg(np.arctan2(face[1], face[0])) % 360, color="c", ls="--", lw=1, label="talker")
    ax.axhline(np.rad2deg(np.arctan2(noise[1], noise[0])) % 360, color="w", ls=":", lw=1, label="noise")
    ax.axhline(result.ssl.azimuth_deg, color="lime", lw=1, label="median estimate")
    ax.set(xlabel="time (s)", ylabel="azimuth (deg)", title="whitened SRP-PHAT, sub-arrays A+B (max over elevation)")
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(out / "srp_map.png", dpi=110)
    plt.close(fig)

    # spectrograms
    clips = [("mic 16, start pose", result.first.audio[aj.REFERENCE_MIC])]
    if result.second is not None:
        clips.append(("mic 16, listening pose", result.second.audio[aj.REFERENCE_MIC]))
    clips.append((f"MVDR output (ref. mic {result.reference + 1})", result.enhanced))
    fig, axes = plt.subplots(1, len(clips), figsize=(4.6 * len(clips), 3.4), sharey=True)
    top = max(float(np.max(20 * np.log10(np.abs(np.asarray(aj.stft(c[None].astype(np.float32))[0])) + 1e-6)))
              for _, c in clips)
    for ax, (title, clip) in zip(axes, clips, strict=True):
        db = 20 * np.log10(np.abs(np.asarray(aj.stft(clip[None].astype(np.float32))[0])) + 1e-6)
        ax.imshow(db, aspect="auto", origin="lower", vmin=top - 70, vmax=top, cmap="viridis",
                  extent=[0, db.shape[1] * 128 / aj.SAMPLE_RATE, 0, aj.SAMPLE_RATE / 2000])
        ax.set(title=title, xlabel="time (s)")
    axes[0].set_ylabel("frequency (kHz)")
    fig.tight_layout()
    fig.savefig(out / "spectrograms.png", dpi=110)
    plt.close(fig)


def _fmt(value, unit="", digits=1):
    return "—" if value is None else f"{value:.{digits}f}{unit}"


def _report(s: dict) -> str:
    si, asr, doa, face = s["si_sdr_db"], s["asr"], s["doa"], s["face"]
    rows = [("mic 16, start pose (input)", si["mic16_start"], "mic16_start"),
            ("MVDR at the start pose (no arm motion)", si["mvdr_start"], None),
            ("mic 16, listening pose", si["mic16_listening"], "mic16_listening"),
            (f"MVDR at the {s['enhanced_at']} pose (output)", si["mvdr_final"], "mvdr_final")]
    table = "\n".join(
        f"| {name} | {_fmt(value, ' dB', 2)} | "
        + (f"{asr[key]['wer'] * 100:.0f} % | {asr[key]['text']} |" if key in asr else "— | — |")
        for name, value, key in rows)
    stages = "\n".join(f"| {k} | {v:.2f} |" for k, v in s["stage_seconds"].items())
    moves = ", ".join(f"{k} {v:.1f} s" for k, v in s["move_seconds"].items()) or "none"
    status = "the pipeline ran to the end" if s["status"] == "ok" else f"**stopped early ({s['status']})**: {s['message']}"
    listening = s["listening"] or {}
    return f"""# armear demo report

Simulated room 5 x 5 x 2.75 m, RT60 0.4 s; talker 1.5 m away at {doa['truth_deg']:.1f} deg; {s['noise']} noise at
{s['noise_doa_deg']:.1f} deg; SNR {s['snr_db']:g} dB on sub-array A; {s['masks']} masks; {s['realism']} realism
(docs/realism.md); seed {s['seed']}.
Status: {status}.

| stage | result |
|---|---|
| SSL (whitened SRP-PHAT, A+B, α = 0.1) | {doa['estimate_deg']:.1f} deg (truth {doa['truth_deg']:.1f}, error {doa['error_deg']:.1f} deg) |
| face search | looked at {', '.join(f'{a:.0f}' for a in face['looked_at_deg']) or 'nothing'} deg; face error {_fmt(None if face['error_m'] is None else face['error_m'] * 100, ' cm')} |
| listening pose | {listening.get('status', '—')}: end effector {_fmt(listening.get('distance_to_face_m'), ' m', 2)} from the face, IK error {_fmt(None if listening.get('ik_error_m') is None else listening['ik_error_m'] * 1000, ' mm')} |
| joint angles (deg) | start {s['poses_deg']['start']}, listening {s['poses_deg']['listening']} |
| arm motion (planned durations) | {moves} |
| MVDR reference | mic {s['reference_mic']} |

| signal | SI-SDR | WER | Whisper base transcript |
|---|---|---|---|
{table}

Reference text: "{asr['reference']}"

![scene from above](scene_top.png)

![arm poses and wrist camera](arm_poses.png)

![SRP map](srp_map.png)

![spectrograms](spectrograms.png)

| stage | wall time (s) |
|---|---|
{stages}

Audio: `start_16ch.wav`, `listening_16ch.wav` (16 channels), `mic16_start.wav`, `enhanced.wav`; all figures
in `summary.json`.
"""


def _print(s: dict, out: Path) -> None:
    doa, face, si = s["doa"], s["face"], s["si_sdr_db"]
    print()
    print(f"status: {s['status']}" + (f" ({s['message']})" if s["message"] else ""))
    print(f"DoA: truth {doa['truth_deg']:.1f} deg, SSL {doa['estimate_deg']:.1f} deg (error {doa['error_deg']:.1f} deg)")
    if face["error_m"] is not None:
        print(f"face: error {face['error_m'] * 100:.1f} cm; listening pose (deg) {s['poses_deg']['listening']}")
    print(f"SI-SDR: mic 16 at start {si['mic16_start']:.1f} dB -> MVDR at the {s['enhanced_at']} pose "
          f"{si['mvdr_final']:.1f} dB (MVDR without moving {si['mvdr_start']:.1f} dB)")
    if "mvdr_final" in s["asr"]:
        print(f"WER: mic 16 at start {s['asr']['mic16_start']['wer'] * 100:.0f} % -> enhanced "
              f"{s['asr']['mvdr_final']['wer'] * 100:.0f} %")
    print(f"report: {out / 'report.md'} (total {s['stage_seconds']['total']:.0f} s)")
