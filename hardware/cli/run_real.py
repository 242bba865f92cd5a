"""The pieces of `armear run --backend real` around the pipeline: the printed plan, the start-move and look-pose
checks (nothing sent), the typed confirmation, the dry run, and the real run's `SessionSummary`
(`armear_jax.session_report`, the layout the simulated run writes too)."""

from __future__ import annotations

import numpy as np

from armear_jax.session_report import degrees

__all__ = ["CONFIRM_WORD", "print_plan", "start_move", "look_plan", "confirm", "dry_run",
           "summarise_real"]

CONFIRM_WORD = "MOVE"


def print_plan(args, config, environment_source: str) -> None:
    """Print the connection, the environment and the five steps before anything moves."""
    env = config.environment
    seconds = 5.0 if args.seconds is None else args.seconds
    print(f"armear run --backend real: the Gen3 at {args.ip}:{args.port}, mics {args.device!r}, "
          f"camera rtsp://{args.ip}/color and /depth")
    print(f"environment ({environment_source}): table z {env.table_z:g} m, floor z {env.floor_z:g} m, room "
          f"{list(env.room_min)} to {list(env.room_max)} m, workspace radius {env.workspace_radius:g} m")
    print("plan:")
    print(f"  1. move to the start pose {args.start_pose} {degrees(config.start_q())} deg unless already there")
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


def start_move(arm, config) -> tuple[float, list[str]]:
    """Duration and violations of the move from where the arm is to the start pose (nothing sent)."""
    from armear_jax.arm.safety import check_pose, check_trajectory, plan_trajectory

    times, waypoints = plan_trajectory(arm.joint_angles(), config.start_q(), config.speed_fraction)
    violations = check_pose(arm.model, config.start_q(), config.environment, config.margins).violations
    violations = violations + check_trajectory(arm.model, waypoints, config.environment, config.margins).violations
    return float(times[-1]), list(violations)


def look_plan(model, azimuth_deg: float, config) -> list:
    """The look poses (`session_report.LookPlan`) `find_talker` would try around `azimuth_deg`, each checked
    (nothing sent)."""
    from armear_jax.arm.safety import check_pose
    from armear_jax.session_report import LookPlan
    from armear_jax.vision.search import look_pose, scan_azimuths

    out = []
    for azimuth in scan_azimuths(azimuth_deg, config.scan_step_deg, config.scan_steps):
        q = look_pose(np.deg2rad(azimuth))
        report = check_pose(model, q, config.environment, config.margins)
        out.append(LookPlan(float(azimuth), degrees(q), bool(report.ok), list(report.violations)))
    return out


def confirm() -> bool:
    """Ask for the typed `CONFIRM_WORD`; anything else (or end of input) is a no."""
    try:
        answer = input("The arm will move: to the start pose if needed, to up to 5 look poses around the SSL azimuth, "
                       f"then close to the talker's face. Keep clear, hand on the e-stop. Type {CONFIRM_WORD} to go: ")
    except EOFError:
        return False
    return answer.strip() == CONFIRM_WORD


class _DryRun:
    """The parts of a `PipelineResult` a dry run has (no search, no plan, no second recording)."""

    status, search, plan, second, enhanced_at, stage_seconds, move_seconds = (
        "dry_run", None, None, None, "current", {}, {})
    message = "dry run: recorded and localised at the current pose; nothing was sent to the arm"
    face = None

    def __init__(self, ssl, first, enhanced, reference, transcript):
        self.ssl, self.first, self.enhanced = ssl, first, enhanced
        self.reference, self.transcript = reference, transcript


def dry_run(args, arm, microphones, masker, transcriber, config, q_now, say, t0) -> int:
    """Record at the current pose, localise, enhance and transcribe there; say where it would look. No motion."""
    import jax.numpy as jnp

    from armear_jax import pipeline as P
    from armear_jax.arm.kinematics import mic_positions
    from armear_jax.cli.session_output import finish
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
    looks = look_plan(arm.model, ssl.azimuth_deg, config)
    result = _DryRun(ssl, first, enhanced, chosen, transcript)
    summary = summarise_real(args, result, config, microphones, None, looks)
    print("with --execute it would look at " + ", ".join(
        f"{look.azimuth_deg:.0f}" + ("" if look.safe else " (unsafe, skipped)") for look in looks) + " deg")
    code = finish(args.out, summary, result, t0)
    print("dry run: nothing was sent to the arm; add --execute to run the whole pipeline.")
    return code


def summarise_real(args, result, config, microphones, camera, would_look=None):
    """The `SessionSummary` of a real run (`camera` None: not opened; `would_look`: a dry run's look poses)."""
    from armear_jax.session_report import ArmLink, Hardware, environment_info, summarise

    source = str(args.environment) if args.environment else "defaults"
    hardware = Hardware(ArmLink(str(args.ip), int(args.port), float(args.speed_fraction)),
                        environment_info(config.environment, source),
                        None if camera is None else _camera_info(camera), _recordings(microphones), would_look)
    return summarise(result, config, command="run", backend="real", masks=args.masks, hardware=hardware)


def _camera_info(camera):
    from armear_jax.session_report import CameraInfo

    def sensor(name):
        value = getattr(camera, name, None)
        return None if value is None else [float(v) for v in (value.fx, value.fy, value.cx, value.cy,
                                                               value.width, value.height)]

    source = getattr(camera, "source", None)
    return CameraInfo(None if source is None else str(source), sensor("color"), sensor("depth"))


def _recordings(microphones):
    from armear_jax.session_report import Recordings

    info = microphones.recorder.last
    return Recordings([f"takes/take_{k:03d}.wav" for k in range(microphones.takes)],
                      None if info is None else str(info.device),
                      None if info is None else int(info.device_samplerate),
                      None if info is None else int(info.overruns))
