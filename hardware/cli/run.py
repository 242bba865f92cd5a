"""`armear run --backend sim|real`: the paper's pipeline once (`armear_jax.pipeline.run_pipeline`).

``--backend sim`` (the default): the demo's setting, a 5 x 5 x 2.75 m room (RT60 0.4 s), a talker
(face poster on a loudspeaker) 1.5 m away reading two shipped test sentences and one industrial
noise loudspeaker, on `armear_jax.simulation`'s backends; the same scene as ``armear demo --seed N``
(the same draws from the seed). Prints each stage as it starts; writes ``summary.json``,
``report.md``, ``enhanced.wav`` and the 16-channel takes to ``--out``.

``--backend real``: the same pipeline on the Gen3 (`KortexArm`), the 16SoundsUSB
(`RealMicrophones`) and the vision module (`VisionStreams`), MediaPipe faces and Whisper. The plan is
printed before anything moves. Without ``--execute`` it is a dry run: it connects (reads the joint
angles, sends no motion), records ``--seconds`` at the pose the arm is in, localises, enhances and
transcribes there, and says which look poses it would take. With ``--execute`` (and the typed
confirmation, unless ``--yes``) it runs the whole pipeline; every move is planned and checked against
``--environment`` by the pipeline, and checked again by `KortexArm` before it is sent.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import time
from pathlib import Path

import numpy as np

from armear_jax.beamforming import BEAMFORMERS
from armear_jax.cli.arguments import parse_reference
from armear_jax.grids import azimuth_error_deg
from armear_jax.localisation import LOCALISERS
from armear_jax.room.industrial import NOISE_TYPES
from hardware.cli import (
    add_connection_arguments,
    add_recorder_arguments,
    recorder_config,
)

PROG = "armear run"
CONFIRM_WORD = "MOVE"
ENVIRONMENT_KEYS = ("table_z", "floor_z", "room_min", "room_max", "workspace_radius")
NOISES = NOISE_TYPES  # the paper's six, in one place: armear_jax.room.industrial
SIM_ONLY = ("seed", "snr", "noise", "talker_doa", "noise_doa", "realism")
REAL_ONLY = ("execute", "yes", "seconds", "environment", "color_backend")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--backend", choices=("sim", "real"), default="sim",
                        help="simulated room and arm (default) or the real Gen3, 16SoundsUSB and vision module")
    parser.add_argument("--masks", choices=("dnn", "oracle"), default="dnn",
                        help="the BLSTM masks (default) or oracle IRMs (simulation only: they need the clean speech)")
    parser.add_argument("--weights", type=Path, default=None, help="mask network weights (default: the shipped model)")
    parser.add_argument("--reference", default="16", help="MVDR reference mic, 1-16, 'auto' or 'auto-sdr' (default 16)")
    parser.add_argument("--localiser", choices=tuple(LOCALISERS), default="whitened-srp-phat",
                        help="SSL method (default: the paper's whitened SRP-PHAT)")
    parser.add_argument("--beamformer", choices=tuple(BEAMFORMERS), default="mvdr",
                        help="enhancement filter (default: the paper's Souden MVDR)")
    parser.add_argument("--start-pose", default="stat_1",
                        help="the pose the pipeline records from first: a named pose, 7 comma-separated angles in "
                             "degrees or a pose file (JSON with \"q_deg\"; default stat_1)")
    parser.add_argument("--speed-fraction", type=float, default=0.2,
                        help="share of each joint's speed limit a move uses (default 0.2; the real arm's cap too)")
    parser.add_argument("--no-asr", action="store_true", help="skip Whisper")
    parser.add_argument("--out", type=Path, default=Path("armear_out/run"), help="output folder")
    sim = parser.add_argument_group("--backend sim")
    sim.add_argument("--seed", type=int, default=None, help="random seed: DoAs, noise type, sentences (default 0)")
    sim.add_argument("--snr", type=float, default=None, help="SNR in dB on sub-array A (default 0)")
    sim.add_argument("--noise", choices=NOISES, default=None, help="industrial noise type (default: by seed)")
    sim.add_argument("--talker-doa", type=float, default=None, help="talker azimuth in degrees (default: by seed)")
    sim.add_argument("--noise-doa", type=float, default=None, help="noise azimuth in degrees (default: by seed)")
    sim.add_argument("--realism", choices=("lab", "ideal"), default=None,
                     help="simulated hardware: 'lab' (default; docs/realism.md) or 'ideal'")
    real = parser.add_argument_group("--backend real")
    real.add_argument("--execute", action="store_true",
                      help="really move the arm (default: dry run, recording and localising at the current pose)")
    real.add_argument("--yes", action="store_true", help=f"skip the typed {CONFIRM_WORD} confirmation")
    real.add_argument("--seconds", type=float, default=None, help="length of each recording (s, default 5)")
    real.add_argument("--environment", type=Path, default=None,
                      help="JSON of the cell every move is checked against: table_z, floor_z (m), room_min, room_max "
                           "([x, y, z] m, base frame), optional workspace_radius (default: a 5 x 5 m room, table z 0)")
    real.add_argument("--color-backend", choices=("ffmpeg", "gstreamer"), default=None,
                      help="how OpenCV reads the colour stream (default ffmpeg; depth always uses GStreamer)")
    add_connection_arguments(real)
    add_recorder_arguments(real)


# ------------------------------------------------------------------------------------------ arguments


def _check_args(args) -> str | None:
    """The first misuse of the options, or None."""
    if args.backend == "sim":
        given = [name for name in REAL_ONLY if getattr(args, name) not in (None, False)]
        if given:
            return (f"--{given[0].replace('_', '-')} is for --backend real (the simulated backend moves no real arm); "
                    "add --backend real or leave it out.")
    else:
        given = [name for name in SIM_ONLY if getattr(args, name) is not None]
        if given:
            return f"--{given[0].replace('_', '-')} sets up the simulated room; it means nothing with --backend real."
        if args.masks == "oracle":
            return "--masks oracle needs the clean speech and noise, which only the simulation has; use --masks dnn."
        if args.seconds is not None and not args.seconds > 0:
            return f"--seconds must be > 0; got {args.seconds:g}."
        if args.yes and not args.execute:
            return "--yes confirms a move; it needs --execute."
    if not 0.0 < args.speed_fraction <= 1.0:
        return f"--speed-fraction must be in (0, 1]; got {args.speed_fraction:g}."
    return None


def load_environment(path):
    """The `Environment` of an ``--environment`` JSON ``{"table_z", "floor_z", "room_min", "room_max",
    "workspace_radius" (optional)}``, checked; None: the library's defaults. ValueError names what is wrong."""
    from armear_jax.arm.safety import Environment

    if path is None:
        return Environment()
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"cannot read the environment file {str(path)!r}: {error}") from None
    if not isinstance(data, dict):  # a user-input error like the others: the CLI turns ValueError into exit 2
        raise ValueError(  # noqa: TRY004
            f"environment file {str(path)!r} must hold a JSON object with {', '.join(ENVIRONMENT_KEYS)}.")
    unknown = sorted(set(data) - set(ENVIRONMENT_KEYS))
    if unknown:
        raise ValueError(f"environment file {str(path)!r}: unknown key{'s' if len(unknown) > 1 else ''} "
                         f"{', '.join(map(repr, unknown))}; expected {', '.join(ENVIRONMENT_KEYS)} (metres, base frame; "
                         "the talker is found by the camera).")
    values = {}
    for key, value in data.items():
        size = 3 if key in ("room_min", "room_max") else None
        try:
            number = np.asarray(value, float)
        except (TypeError, ValueError):
            number = np.zeros(0)
        if number.shape != ((size,) if size else ()) or not np.all(np.isfinite(number)) or isinstance(value, bool):
            what = "3 finite numbers [x, y, z]" if size else "a finite number"
            raise ValueError(f"environment file {str(path)!r}: {key!r} must be {what} (m); got {value!r}.")
        values[key] = tuple(map(float, number)) if size else float(number)
    environment = Environment(**values)
    lo, hi = np.asarray(environment.room_min), np.asarray(environment.room_max)
    problems = []
    if not np.all(lo < hi):
        problems.append(f"room_min {list(lo)} must be below room_max {list(hi)} on every axis")
    if not (lo[0] < 0 < hi[0] and lo[1] < 0 < hi[1]):
        problems.append("the arm's base (x = y = 0) must be inside the room")
    if not lo[2] <= environment.floor_z <= environment.table_z < hi[2]:
        problems.append(f"need room_min z <= floor_z <= table_z < room_max z; got {lo[2]:g}, {environment.floor_z:g}, "
                        f"{environment.table_z:g}, {hi[2]:g}")
    if not environment.workspace_radius > 0:
        problems.append(f"workspace_radius must be > 0; got {environment.workspace_radius:g}")
    if problems:
        raise ValueError(f"environment file {str(path)!r}: " + "; ".join(problems) + ".")
    return environment


def _config(args, environment, reference):
    from armear_jax.arm.poses import named_poses
    from armear_jax.pipeline import PipelineConfig
    from hardware.cli import resolve_pose

    start = args.start_pose if args.start_pose in named_poses() else tuple(map(float, resolve_pose(args.start_pose)))
    return PipelineConfig(start_pose=start, reference=reference, speed_fraction=args.speed_fraction,
                          environment=environment, localiser=args.localiser, beamformer=args.beamformer)


def _clock():
    t0 = time.perf_counter()

    def say(text: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f} s] {text}", flush=True)

    return say, t0


def _transcriber(args):
    """Whisper base, or None with --no-asr; raises with a readable message when it cannot load."""
    if args.no_asr:
        return None
    from armear_jax.asr import Transcriber

    try:
        return Transcriber()
    except (FileNotFoundError, ImportError, ValueError) as error:
        raise RuntimeError(f"cannot load Whisper ({error}); pass --no-asr to run without ASR.") from None


def _detector():
    from armear_jax.vision import FaceDetector

    try:
        return FaceDetector()
    except (FileNotFoundError, ValueError) as error:
        raise RuntimeError(f"cannot load the face detector ({error}); `armear fetch-models` puts the models into the "
                           "local cache.") from None


def _masker(args):
    from armear_jax import pipeline as P

    if args.masks == "oracle":
        return P.oracle_masker
    try:
        return P.dnn_masker(args.weights)
    except (FileNotFoundError, ValueError) as error:
        raise ValueError(f"cannot load the mask network: {error}") from None


def run(args: argparse.Namespace) -> int:
    problem = _check_args(args)
    try:
        if problem is not None:
            raise ValueError(problem)
        reference = parse_reference(args.reference)
    except ValueError as error:
        print(f"{PROG}: {error}")
        return 2
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("GLOG_minloglevel", "2")  # MediaPipe's C++ start-up chatter
    return _run_sim(args, reference) if args.backend == "sim" else _run_real(args, reference)


# ------------------------------------------------------------------------------------------ simulation


def _run_sim(args, reference) -> int:
    say, t0 = _clock()
    seed = 0 if args.seed is None else args.seed
    snr = 0.0 if args.snr is None else args.snr
    say("loading JAX, MuJoCo, MediaPipe" + ("" if args.no_asr else " and Whisper base"))
    import armear_jax as aj
    from armear_jax import pipeline as P
    from armear_jax import simulation as S

    setting = S.draw_setting(seed, args.talker_doa, args.noise_doa, args.noise)
    speech, truth = setting.speech, setting.text
    world = S.make_world(setting.talker_doa, setting.noise_doa, setting.noise, snr, seed=seed)
    try:
        config = _config(args, world.environment, reference)
        masker = _masker(args)
        transcriber = _transcriber(args)
    except ValueError as error:
        print(f"{PROG}: {error}")
        return 2
    except RuntimeError as error:
        print(f"{PROG}: {error}")
        return 1
    from armear_jax.room.realism import realism_preset

    realism = args.realism or "lab"
    arm, microphones, camera, model = S.simulated_backends(world, speech, config.start_q(), seed=seed,
                                                           realism=realism_preset(realism))
    say(f"simulated room: talker at {setting.talker_doa:.0f} deg, {setting.noise} noise at "
        f"{setting.noise_doa:.0f} deg, SNR {snr:g} dB, {args.masks} masks, {realism} realism")
    try:
        detector = _detector()
    except RuntimeError as error:
        print(f"{PROG}: {error}")
        return 1
    with camera, detector:
        result = P.run_pipeline(arm, microphones, camera, detector, model, masker, config, transcriber, say)
    say("writing the summary, report and audio")
    summary = _summary(result, "sim", config)
    ref, first, second = aj.REFERENCE_MIC, result.first, result.second
    final = second if second is not None else first
    truth_doa = P.talker_azimuth_deg(world.scene.talker.position)
    face = result.face
    summary["scene"] = {"seed": seed, "snr_db": snr, "masks": args.masks, "realism": realism, "noise": setting.noise,
                        "noise_doa_deg": setting.noise_doa, "talker_doa_deg": setting.talker_doa,
                        "utterances": [u.id for u in setting.utterances], "text": truth}
    summary["doa"] |= {"truth_deg": truth_doa,
                       "error_deg": float(azimuth_error_deg(result.ssl.azimuth_deg, truth_doa))}
    summary["face"] |= {"truth_m": list(world.face),
                        "error_m": None if face is None else float(np.linalg.norm(face - np.asarray(world.face)))}
    summary["si_sdr_db"] = {
        "mic16_start": float(aj.si_sdr(first.audio[ref], first.speech[ref])),
        "mic16_listening": None if second is None else float(aj.si_sdr(second.audio[ref], second.speech[ref])),
        "mvdr_final": float(aj.si_sdr(result.enhanced, final.speech[result.reference]))}
    if result.transcript is not None:
        summary["asr"]["wer"] = float(aj.word_error_rate(truth, result.transcript)[1])
    summary["moves"]["arm_log_seconds"] = arm.seconds_moving
    return _finish(args, summary, result, t0)


# ------------------------------------------------------------------------------------------ real


def open_camera(args, arm):
    """The vision module's streams (`VisionStreams`, intrinsics from the arm's VisionConfig); tests replace this."""
    from hardware.vision_streams import VisionStreams

    return VisionStreams(args.ip, arm=arm, color_backend=args.color_backend or "ffmpeg")


def _deg(q) -> list[float]:
    return [round(float(v), 2) for v in np.rad2deg(np.asarray(q, float))]


def _print_plan(args, config, environment_source: str) -> None:
    env = config.environment
    seconds = 5.0 if args.seconds is None else args.seconds
    print(f"{PROG} --backend real: the Gen3 at {args.ip}:{args.port}, mics {args.device!r}, "
          f"camera rtsp://{args.ip}/color and /depth")
    print(f"environment ({environment_source}): table z {env.table_z:g} m, floor z {env.floor_z:g} m, room "
          f"{list(env.room_min)} to {list(env.room_max)} m, workspace radius {env.workspace_radius:g} m")
    print("plan:")
    print(f"  1. move to the start pose {args.start_pose} {_deg(config.start_q())} deg unless already there")
    print(f"  2. record {seconds:g} s; BLSTM masks; SSL on sub-arrays {'+'.join(config.ssl_subarrays)}")
    print(f"  3. turn to the SSL azimuth in the face-detection configuration; no face: scan "
          f"+-{config.scan_step_deg:g} deg up to {config.scan_steps} times each way")
    print("  4. face + depth -> 3-D position -> IK listening pose (checked, >= "
          f"{config.margins.standoff:g} m from the face) -> move")
    print(f"  5. record {seconds:g} s; masks; MVDR (reference "
          f"{config.reference if isinstance(config.reference, str) else f'mic {config.reference + 1}'})"
          + ("" if args.no_asr else "; Whisper base"))
    print(f"every move: planned at speed fraction <= {args.speed_fraction:g}, checked by the pipeline and again by "
          "KortexArm before it is sent; a failed check ends the run with the speech enhanced where the arm is")


def _start_move(arm, config) -> tuple[float, list[str]]:
    """Duration and violations of the move from where the arm is to the start pose (nothing sent)."""
    from armear_jax.arm.safety import check_pose, check_trajectory, plan_trajectory

    times, waypoints = plan_trajectory(arm.joint_angles(), config.start_q(), config.speed_fraction)
    violations = check_pose(arm.model, config.start_q(), config.environment, config.margins).violations
    violations = violations + check_trajectory(arm.model, waypoints, config.environment, config.margins).violations
    return float(times[-1]), list(violations)


def _look_plan(model, azimuth_deg: float, config) -> list[dict]:
    """The look poses `find_talker` would try around `azimuth_deg`, each checked (nothing sent)."""
    from armear_jax.arm.safety import check_pose
    from armear_jax.vision.search import look_pose, scan_azimuths

    out = []
    for azimuth in scan_azimuths(azimuth_deg, config.scan_step_deg, config.scan_steps):
        q = look_pose(np.deg2rad(azimuth))
        report = check_pose(model, q, config.environment, config.margins)
        out.append({"azimuth_deg": azimuth, "q_deg": _deg(q), "safe": report.ok, "violations": report.violations})
    return out


def _confirm() -> bool:
    try:
        answer = input("The arm will move: to the start pose if needed, to up to 5 look poses around the SSL azimuth, "
                       f"then close to the talker's face. Keep clear, hand on the e-stop. Type {CONFIRM_WORD} to go: ")
    except EOFError:
        return False
    return answer.strip() == CONFIRM_WORD


def _run_real(args, reference) -> int:
    from hardware.kortex_arm import (
        KortexArm,
        KortexConnectionError,
        KortexError,
        KortexSettings,
        load_credentials,
        wrap_angle,
    )
    from hardware.recorder import OverrunError, RealMicrophones, Recorder

    try:
        environment = load_environment(args.environment)
        config = _config(args, environment, reference)
        recorder = Recorder(recorder_config(args))
    except ValueError as error:
        print(f"{PROG}: {error}")
        return 2
    _print_plan(args, config, str(args.environment) if args.environment else "defaults: measure your cell")
    say, t0 = _clock()
    seconds = 5.0 if args.seconds is None else args.seconds
    try:
        credentials = load_credentials(args.credentials) if args.credentials else None
        arm = KortexArm(args.ip, args.port, credentials, environment=config.environment, margins=config.margins,
                        settings=KortexSettings(max_speed_fraction=args.speed_fraction))
        with arm, contextlib.ExitStack() as stack:
            q_now = arm.joint_angles()
            print(f"the arm is at {_deg(q_now)} deg")
            duration, violations = _start_move(arm, config)
            if np.max(np.abs(wrap_angle(q_now - config.start_q()))) < np.deg2rad(0.5):
                print("start pose: already there")
            else:
                print(f"start pose: a {duration:.1f} s move, " + ("safe" if not violations else
                                                                  "UNSAFE: " + "; ".join(violations)))
            say("loading the mask network" + ("" if args.no_asr else " and Whisper base"))
            masker = _masker(args)
            transcriber = _transcriber(args)
            microphones = RealMicrophones(recorder, seconds, save_dir=args.out / "takes")
            if not args.execute:
                return _dry_run(args, arm, microphones, masker, transcriber, config, q_now, say, t0)
            if violations:
                print("the move to the start pose is unsafe: refused; nothing sent.")
                return 1
            say("loading the face detector, opening the camera")
            detector = stack.enter_context(_detector())
            camera = stack.enter_context(open_camera(args, arm))
            camera.capture(q_now, frames=1)  # the streams work and their frame sizes are known, before any move
            if not (args.yes or _confirm()):
                print("not confirmed; nothing sent.")
                return 1
            result = _pipeline(arm, microphones, camera, detector, masker, config, transcriber, say)
            say("writing the summary, report and audio")
            summary = _summary(result, "real", config)
            summary["arm"] = {"ip": args.ip, "port": args.port, "speed_fraction": args.speed_fraction}
            summary["environment"] = _environment_dict(config.environment, args.environment)
            summary["camera"] = _camera_dict(camera)
            summary["recordings"] = _takes(args.out, microphones)
            return _finish(args, summary, result, t0)
    except (ValueError, RuntimeError, OverrunError, OSError, ImportError) as error:  # KortexError is a RuntimeError
        print(f"{PROG}: {error}")
        if isinstance(error, KortexConnectionError):
            print("(the simulated pipeline needs no arm: armear run --backend sim)")
        elif isinstance(error, KortexError):
            print("the session was closed; check the arm's state before the next run")
        return 1
    except KeyboardInterrupt as error:  # Ctrl-C, SIGTERM or SIGHUP: KortexArm sent Base.Stop(), closed the session
        print(f"{PROG}: {error or 'interrupted'}")
        return 128 + getattr(error, "signum", 2)


def _pipeline(arm, microphones, camera, detector, masker, config, transcriber, say):
    from armear_jax import pipeline as P

    return P.run_pipeline(arm, microphones, camera, detector, arm.model, masker, config, transcriber, say)


def _dry_run(args, arm, microphones, masker, transcriber, config, q_now, say, t0) -> int:
    """Record at the current pose, localise, enhance and transcribe there; say where it would look. No motion."""
    import jax.numpy as jnp

    from armear_jax import pipeline as P
    from armear_jax.arm.kinematics import mic_positions
    from armear_jax.grids import icosphere
    from armear_jax.localisation import LOCALISER_TITLES
    from armear_jax.stft import stft
    from armear_jax.synthetic import SUBARRAYS

    say("record at the current pose (dry run)")
    first = microphones.record(q_now)
    spectrum = stft(jnp.asarray(first.audio))
    say("masks")
    masks = masker(first, spectrum)
    say(f"SSL: {LOCALISER_TITLES[config.localiser]}, sub-arrays " + "+".join(config.ssl_subarrays))
    channels = np.concatenate([np.arange(16)[SUBARRAYS[s]] for s in config.ssl_subarrays])
    mics = mic_positions(arm.model, jnp.asarray(first.q, arm.model.chain.body_pos.dtype))
    ssl = P.localise(spectrum[channels], masks[channels], mics[channels], icosphere(config.grid_subdivisions),
                     config.alpha, config.localiser)
    say(f"{config.beamformer.upper()} at the current pose")
    enhanced, chosen = P.enhance(spectrum, masks, config.reference, first.audio.shape[-1], config.beamformer)
    transcript = None
    if transcriber is not None:
        say("ASR")
        transcript = transcriber.transcribe(enhanced)
    looks = _look_plan(arm.model, ssl.azimuth_deg, config)
    result = _DryRun(ssl, first, enhanced, chosen, transcript)
    summary = _summary(result, "real", config)
    summary["status"], summary["dry_run"] = "dry_run", True
    summary["message"] = "dry run: recorded and localised at the current pose; nothing was sent to the arm"
    summary["would_look"] = looks
    summary["arm"] = {"ip": args.ip, "port": args.port, "speed_fraction": args.speed_fraction}
    summary["environment"] = _environment_dict(config.environment, args.environment)
    summary["recordings"] = _takes(args.out, microphones)
    print("with --execute it would look at " + ", ".join(
        f"{look['azimuth_deg']:.0f}" + ("" if look["safe"] else " (unsafe, skipped)") for look in looks) + " deg")
    code = _finish(args, summary, result, t0)
    print("dry run: nothing was sent to the arm; add --execute to run the whole pipeline.")
    return code


class _DryRun:
    """The parts of a `PipelineResult` a dry run has (no search, no plan, no second recording)."""

    status, message, search, plan, second, enhanced_at, stage_seconds, move_seconds = (
        "dry_run", "", None, None, None, "current", {}, {})
    face = None

    def __init__(self, ssl, first, enhanced, reference, transcript):
        self.ssl, self.first, self.enhanced, self.reference, self.transcript = ssl, first, enhanced, reference, transcript


def _environment_dict(environment, path) -> dict:
    return {"source": str(path) if path else "defaults", "table_z": environment.table_z,
            "floor_z": environment.floor_z, "room_min": list(environment.room_min),
            "room_max": list(environment.room_max), "workspace_radius": environment.workspace_radius}


def _camera_dict(camera) -> dict:
    out = {"intrinsics_source": getattr(camera, "source", None)}
    for sensor in ("color", "depth"):
        value = getattr(camera, sensor, None)
        out[sensor] = None if value is None else [value.fx, value.fy, value.cx, value.cy, value.width, value.height]
    return out


def _takes(out: Path, microphones) -> dict:
    info = microphones.recorder.last
    return {"takes": [f"takes/take_{k:03d}.wav" for k in range(microphones.takes)],
            "device": None if info is None else info.device,
            "device_samplerate": None if info is None else info.device_samplerate,
            "overruns_last_take": None if info is None else info.overruns}


# ------------------------------------------------------------------------------------------ output


def _summary(result, backend: str, config) -> dict:
    search, plan, first, second = result.search, result.plan, result.first, result.second
    face = result.face
    return {
        "backend": backend, "status": result.status, "message": result.message,
        "methods": {"localiser": config.localiser, "beamformer": config.beamformer},
        "doa": {"estimate_deg": result.ssl.azimuth_deg, "frames": len(result.ssl.frame_azimuths_deg)},
        "face": {"estimate_m": None if face is None else np.asarray(face).tolist(),
                 "looked_at_deg": [] if search is None else list(search.tried),
                 "skipped": [] if search is None else [{"azimuth_deg": a, "reason": r} for a, r in search.skipped]},
        "poses_deg": {"start": _deg(first.q), "look": None if search is None else _deg(search.q),
                      "listening": None if second is None else _deg(second.q)},
        "listening": None if plan is None else {
            "status": plan.status, "target_m": np.asarray(plan.target).tolist(), "distance_to_face_m": plan.distance,
            "ik_error_m": plan.position_error, "reason": plan.reason},
        "reference_mic": int(result.reference) + 1, "enhanced_at": result.enhanced_at,
        "asr": {"transcript": result.transcript},
        "moves": {"planned_seconds": dict(result.move_seconds)},
        "stage_seconds": dict(result.stage_seconds),
    }


def _write_audio(out: Path, result) -> None:
    import soundfile as sf

    from armear_jax.stft import SAMPLE_RATE

    peak = float(np.max(np.abs(result.first.audio))) or 1.0  # one scale for every file: levels stay comparable
    sf.write(out / "start_16ch.wav", result.first.audio.T / peak, SAMPLE_RATE, subtype="FLOAT")
    if result.second is not None:
        sf.write(out / "listening_16ch.wav", result.second.audio.T / peak, SAMPLE_RATE, subtype="FLOAT")
    sf.write(out / "enhanced.wav", np.asarray(result.enhanced) / peak, SAMPLE_RATE, subtype="FLOAT")


def _finish(args, summary: dict, result, t0: float) -> int:
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    _write_audio(out, result)
    summary["stage_seconds"]["total"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_jsonable) + "\n")
    (out / "report.md").write_text(_report(summary))
    _print(summary, out)
    return 0 if summary["status"] in ("ok", "dry_run") else 1


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def _fmt(value, unit: str = "", digits: int = 1) -> str:
    return "—" if value is None else f"{value:.{digits}f}{unit}"


def _report(s: dict) -> str:
    doa, face, listening = s["doa"], s["face"], s["listening"] or {}
    status = ("the pipeline ran to the end" if s["status"] == "ok" else
              f"**{s['status']}**: {s['message']}")
    scene = s.get("scene")
    where = (f"Simulated room 5 x 5 x 2.75 m, RT60 0.4 s; talker 1.5 m away at {scene['talker_doa_deg']:.1f} deg; "
             f"{scene['noise']} noise at {scene['noise_doa_deg']:.1f} deg; SNR {scene['snr_db']:g} dB on sub-array A; "
             f"{scene['masks']} masks; {scene.get('realism', 'ideal')} realism; seed {scene['seed']}." if scene else
             f"The Gen3 at {s['arm']['ip']}; environment: {s['environment']['source']}.")
    truth = f" (truth {doa['truth_deg']:.1f}, error {doa['error_deg']:.1f} deg)" if "truth_deg" in doa else ""
    face_error = (f"; error {_fmt(None if face.get('error_m') is None else face['error_m'] * 100, ' cm')}"
                  if "truth_m" in face else "")
    face_at = "no face" if face["estimate_m"] is None else f"face {np.round(face['estimate_m'], 3).tolist()} m"
    listening_row = "not planned" if not listening else (f"{listening.get('status', '—')}: {_fmt(listening.get('distance_to_face_m'), ' m', 2)} from the "
                     "face, IK error "
                     f"{_fmt(None if listening.get('ik_error_m') is None else listening['ik_error_m'] * 1000, ' mm')}")
    rows = [
        ("SSL (whitened SRP-PHAT, A+B)", f"{doa['estimate_deg']:.1f} deg{truth}"),
        ("face search", (f"looked at {', '.join(f'{a:.0f}' for a in face['looked_at_deg']) or 'nothing'} deg; "
                         f"{face_at}{face_error}")),
        ("listening pose", listening_row),
        ("joint angles (deg)", (f"start {s['poses_deg']['start']}, look {s['poses_deg']['look']}, "
                                f"listening {s['poses_deg']['listening']}")),
        ("moves (planned)", ", ".join(f"{k} {v:.1f} s" for k, v in s["moves"]["planned_seconds"].items()) or "none"),
        ("MVDR", f"reference mic {s['reference_mic']}, at the {s['enhanced_at']} pose"),
    ]
    if "si_sdr_db" in s:
        si = s["si_sdr_db"]
        rows.append(("SI-SDR", (f"mic 16 at start {_fmt(si['mic16_start'], ' dB', 2)}, at the listening pose "
                                f"{_fmt(si['mic16_listening'], ' dB', 2)}; MVDR output {_fmt(si['mvdr_final'], ' dB', 2)}")))
    if s["asr"]["transcript"] is not None:
        wer = f" (WER {s['asr']['wer'] * 100:.0f} %)" if "wer" in s["asr"] else ""
        rows.append(("Whisper base", f"\"{s['asr']['transcript']}\"{wer}"))
    if scene:
        rows.append(("reference text", f"\"{scene['text']}\""))
    if s.get("would_look"):
        rows.append(("would look at", ", ".join(f"{w['azimuth_deg']:.0f} deg" + ("" if w["safe"] else " (unsafe)")
                                                for w in s["would_look"])))
    table = "\n".join(f"| {k} | {v} |" for k, v in rows)
    stages = "\n".join(f"| {k} | {v:.2f} |" for k, v in s["stage_seconds"].items())
    return f"""# armear run report ({s['backend']})

{where}
Status: {status}.

| stage | result |
|---|---|
{table}

| stage | wall time (s) |
|---|---|
{stages}

Audio: `enhanced.wav`, `start_16ch.wav`{', `listening_16ch.wav`' if s['poses_deg']['listening'] else ''}; everything
in `summary.json`.
"""


def _print(s: dict, out: Path) -> None:
    doa, face = s["doa"], s["face"]
    print()
    print(f"status: {s['status']}" + (f" ({s['message']})" if s["message"] else ""))
    truth = f" (truth {doa['truth_deg']:.1f} deg, error {doa['error_deg']:.1f} deg)" if "truth_deg" in doa else ""
    print(f"SSL azimuth: {doa['estimate_deg']:.1f} deg{truth}")
    if face["estimate_m"] is not None:
        error = f", error {face['error_m'] * 100:.1f} cm" if face.get("error_m") is not None else ""
        print(f"face at {np.round(face['estimate_m'], 3).tolist()} m{error}; listening pose "
              f"{s['poses_deg']['listening']} deg")
    if "si_sdr_db" in s:
        si = s["si_sdr_db"]
        print(f"SI-SDR: mic 16 at start {si['mic16_start']:.1f} dB -> MVDR at the {s['enhanced_at']} pose "
              f"{si['mvdr_final']:.1f} dB")
    if s["asr"]["transcript"] is not None:
        print(f"transcript: {s['asr']['transcript']}")
    print(f"wrote {out / 'summary.json'}, {out / 'report.md'} and {out / 'enhanced.wav'} "
          f"(total {s['stage_seconds']['total']:.0f} s)")
