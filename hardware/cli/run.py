"""`armear run --backend sim|real`: the paper's pipeline once (`armear_jax.pipeline.run_pipeline`).

``--backend sim`` (the default): `armear demo`'s run without the figures (`armear_jax.cli.session.run_simulated`):
a 5 x 5 x 2.75 m room (RT60 0.4 s), a talker (face poster on a loudspeaker) 1.5 m away reading two shipped test
sentences and one industrial noise loudspeaker, the same draws from ``--seed`` as ``armear demo --seed N``.
Prints each stage as it starts; writes ``summary.json`` (`armear_jax.session_report`), ``report.md`` and the
audio to ``--out``.

``--backend real``: the same pipeline on the Gen3 (`KortexArm`), the 16SoundsUSB (`RealMicrophones`) and the
vision module (`VisionStreams`), MediaPipe faces and Whisper. The plan is printed before anything moves. Without
``--execute`` it is a dry run (`hardware.cli.run_real.dry_run`): it connects, records ``--seconds`` at the pose the
arm is in, localises, enhances and transcribes there, and says which look poses it would take. With ``--execute``
(and the typed confirmation, unless ``--yes``) it runs the whole pipeline; every move is planned and checked against
``--environment`` (`hardware.envfile`) by the pipeline, and checked again by `KortexArm` before it is sent.
"""

from __future__ import annotations

import argparse
import contextlib
import os
from pathlib import Path

import numpy as np

from armear_jax.cli.arguments import add_method_arguments, parse_reference
from armear_jax.room.industrial import NOISE_TYPES
from hardware.cli import add_connection_arguments, add_recorder_arguments, recorder_config

PROG = "armear run"
SIM_ONLY = ("seed", "snr", "noise", "talker_doa", "noise_doa", "realism")
REAL_ONLY = ("execute", "yes", "seconds", "environment", "color_backend")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from hardware.cli.run_real import CONFIRM_WORD

    parser.add_argument("--backend", choices=("sim", "real"), default="sim",
                        help="simulated room and arm (default) or the real Gen3, 16SoundsUSB and vision module")
    parser.add_argument("--masks", choices=("dnn", "oracle"), default="dnn",
                        help="the BLSTM masks (default) or oracle IRMs (simulation only: they need the clean speech)")
    add_method_arguments(parser)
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
    sim.add_argument("--noise", choices=NOISE_TYPES, default=None, help="industrial noise type (default: by seed)")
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


def _config(args, environment, reference):
    from armear_jax.arm.poses import named_poses
    from armear_jax.pipeline import PipelineConfig
    from hardware.cli import resolve_pose

    start = args.start_pose if args.start_pose in named_poses() else tuple(map(float, resolve_pose(args.start_pose)))
    return PipelineConfig(start_pose=start, reference=reference, speed_fraction=args.speed_fraction,
                          environment=environment, localiser=args.localiser, beamformer=args.beamformer)


def run(args: argparse.Namespace) -> int:
    from armear_jax.arm.safety import Environment

    problem = _check_args(args)
    try:
        if problem is not None:
            raise ValueError(problem)
        reference = parse_reference(args.reference)
        config = _config(args, Environment(), reference) if args.backend == "sim" else None
    except ValueError as error:
        print(f"{PROG}: {error}")
        return 2
    return _run_sim(args, config) if args.backend == "sim" else _run_real(args, reference)


def _run_sim(args, config) -> int:
    from armear_jax.cli.session import SimulatedSetup, run_simulated

    setup = SimulatedSetup(seed=0 if args.seed is None else args.seed, snr_db=0.0 if args.snr is None else args.snr,
                           noise=args.noise, talker_doa=args.talker_doa, noise_doa=args.noise_doa,
                           realism=args.realism or "lab", masks=args.masks, weights=args.weights,
                           asr=not args.no_asr)
    return run_simulated("run", setup, config, args.out)


def open_camera(args, arm):
    """The vision module's streams (`VisionStreams`, intrinsics from the arm's VisionConfig); tests replace this."""
    from hardware.vision_streams import VisionStreams

    return VisionStreams(args.ip, arm=arm, color_backend=args.color_backend or "ffmpeg")


def _run_real(args, reference) -> int:
    from armear_jax.cli.session import load_detector, load_masker, load_transcriber
    from armear_jax.cli.session_output import clock, finish
    from armear_jax.pipeline import run_pipeline
    from armear_jax.session_report import degrees
    from hardware.cli import run_real as R
    from hardware.envfile import load_environment
    from hardware.kortex_arm import (
        KortexArm,
        KortexConnectionError,
        KortexError,
        KortexSettings,
        load_credentials,
        wrap_angle,
    )
    from hardware.recorder import OverrunError, RealMicrophones, Recorder

    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("GLOG_minloglevel", "2")  # MediaPipe's C++ start-up chatter
    try:
        environment = load_environment(args.environment)
        config = _config(args, environment, reference)
        recorder = Recorder(recorder_config(args))
    except ValueError as error:
        print(f"{PROG}: {error}")
        return 2
    R.print_plan(args, config, str(args.environment) if args.environment else "defaults: measure your cell")
    say, t0 = clock()
    seconds = 5.0 if args.seconds is None else args.seconds
    try:
        credentials = load_credentials(args.credentials) if args.credentials else None
        arm = KortexArm(args.ip, args.port, credentials, environment=config.environment, margins=config.margins,
                        settings=KortexSettings(max_speed_fraction=args.speed_fraction))
        with arm, contextlib.ExitStack() as stack:
            q_now = arm.joint_angles()
            print(f"the arm is at {degrees(q_now)} deg")
            duration, violations = R.start_move(arm, config)
            if np.max(np.abs(wrap_angle(q_now - config.start_q()))) < np.deg2rad(0.5):
                print("start pose: already there")
            else:
                print(f"start pose: a {duration:.1f} s move, " + ("safe" if not violations else
                                                                  "UNSAFE: " + "; ".join(violations)))
            say("loading the mask network" + ("" if args.no_asr else " and Whisper base"))
            masker = load_masker(args.masks, args.weights)
            transcriber = load_transcriber(not args.no_asr)
            microphones = RealMicrophones(recorder, seconds, save_dir=args.out / "takes")
            if not args.execute:
                return R.dry_run(args, arm, microphones, masker, transcriber, config, q_now, say, t0)
            if violations:
                print("the move to the start pose is unsafe: refused; nothing sent.")
                return 1
            say("loading the face detector, opening the camera")
            detector = stack.enter_context(load_detector())
            camera = stack.enter_context(open_camera(args, arm))
            camera.capture(q_now, frames=1)  # the streams work and their frame sizes are known, before any move
            if not (args.yes or R.confirm()):
                print("not confirmed; nothing sent.")
                return 1
            result = run_pipeline(arm, microphones, camera, detector, arm.model, masker, config, transcriber, say)
            say("writing the summary, report and audio")
            summary = R.summarise_real(args, result, config, microphones, camera)
            return finish(args.out, summary, result, t0)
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

