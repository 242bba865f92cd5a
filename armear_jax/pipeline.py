"""The paper's system end to end, over three small backend interfaces (arm, microphones, camera).

record at the start pose → masks → SSL on sub-arrays A+B (online SCMs, α, median azimuth) →
turn and take the face-detection configuration (scan if no face) → face, depth, 3-D position →
IK to the listening pose (checked) → move (timed by the joint-speed limits, checked) → record →
masks → MVDR with reference mic 16 → enhanced audio → ASR. The localiser and the beamformer are chosen by name
(`localisation.LOCALISERS`, `beamforming.BEAMFORMERS`; the paper's by default).

The simulated backends are in `armear_jax.simulation`; the real ones in `hardware/`. Every
failure (no face, talker too close, out of reach, unsafe move) ends in a `PipelineResult` whose
`status` and `message` say what happened, with the speech enhanced at the pose the arm is in.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import time
from collections.abc import Callable
from typing import NamedTuple, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import _checks
from armear_jax.arm.kinematics import ArmModel, mic_positions
from armear_jax.arm.listening import ListeningPlan, ListeningSpec, ListeningStatus, listening_pose
from armear_jax.arm.poses import named_pose
from armear_jax.arm.safety import Environment, Margins, check_trajectory, plan_trajectory
from armear_jax.beamforming import BEAMFORMERS, REFERENCE_MIC, apply_weights, beamformer_weights, select_reference
from armear_jax.covariance import masked_scms
from armear_jax.grids import azimuth, icosphere, wrap_radians
from armear_jax.localisation import LOCALISER_TITLES, LOCALISERS, frame_azimuths, localisation_map, median_azimuth, srp_weights
from armear_jax.masks import ideal_ratio_mask, pool_masks
from armear_jax.stft import istft, stft
from armear_jax.synthetic import SUBARRAYS

__all__ = ["PipelineStatus", "Recording", "ArmBackend", "MicrophoneBackend", "CameraBackend", "PipelineConfig", "SslResult",
           "PipelineResult", "oracle_masker", "dnn_masker", "localise", "enhance", "run_pipeline",
           "talker_azimuth_deg"]


class PipelineStatus(enum.StrEnum):
    """How a run ended (a string: ``PipelineStatus.OK == "ok"``, written as "ok"): OK, or the stage that stopped
    the approach, after which the speech is enhanced at the pose the arm is in."""

    OK = "ok"
    NO_FACE = "no_face"  # the camera saw no face around the SSL azimuth
    TOO_CLOSE = "too_close"  # `ListeningStatus` of the listening pose
    UNREACHABLE = "unreachable"
    UNSAFE = "unsafe"  # the listening pose or the move to it failed the safety checks


class Recording(NamedTuple):
    """A 16-channel recording ``[C, N]`` at 16 kHz made at joint angles `q` ``[7]``; simulation also
    returns the speech and noise images ``[C, N]`` (oracle masks and SI-SDR need them), hardware None."""

    audio: np.ndarray
    q: np.ndarray
    speech: np.ndarray | None = None
    noise: np.ndarray | None = None


class ArmBackend(Protocol):
    """An arm: where it is, and executing a trajectory that the pipeline has already checked against
    `environment` and `margins` (a backend that checks again uses them)."""

    def joint_angles(self) -> np.ndarray: ...  # [7] rad

    def move(self, times: np.ndarray, waypoints: np.ndarray, environment: Environment | None = None,
             margins: Margins | None = None) -> None: ...  # a checked trajectory [K], [K, 7]


class MicrophoneBackend(Protocol):
    """The 16 mics: one recording, made now, with the arm at `q` (metadata for hardware, geometry for simulation)."""

    def record(self, q: np.ndarray) -> Recording: ...


class CameraBackend(Protocol):
    """The wrist RGB-D camera: colour, depth frames and the optical frames' poses at `q`."""

    def capture(self, q: np.ndarray, frames: int = 5): ...  # -> vision.Capture


Masker = Callable[[Recording, jax.Array], jax.Array]  # (recording, stft [C, F, T]) -> masks [C, F, T]


@dataclasses.dataclass(frozen=True)
class PipelineConfig:
    """Settings of `run_pipeline` (the paper's defaults).

    Attributes:
      start_pose: named pose or ``[7]`` radians the arm records from first (the paper's Stat. 1).
      ssl_subarrays: sub-arrays whose mics localise (the paper: A and B).
      alpha: oSCM adaptation rate.
      grid_subdivisions: icosphere level of the SSL grid (4: 2,562 directions).
      reference: 0-based MVDR reference channel (15 = mic 16), "auto" (estimated output SNR) or "auto-sdr"
        (estimated SDR against each reference's image; `select_reference`).
      speed_fraction: share of each joint's speed limit a move uses.
      scan_step_deg, scan_steps: the face search around the SSL azimuth.
      environment, margins: what every pose and move is checked against.
      listening: `ListeningSpec` of the approach.
      localiser: a name in `localisation.LOCALISERS` (the paper: "whitened-srp-phat").
      beamformer: a name in `beamforming.BEAMFORMERS` (the paper: "mvdr").
    """

    start_pose: str | tuple[float, ...] = "stat_1"
    ssl_subarrays: tuple[str, ...] = ("A", "B")
    alpha: float = 0.1
    grid_subdivisions: int = 4
    reference: int | str = REFERENCE_MIC
    speed_fraction: float = 0.3
    scan_step_deg: float = 20.0
    scan_steps: int = 2
    environment: Environment = Environment()
    margins: Margins = Margins()
    listening: ListeningSpec = ListeningSpec()
    localiser: str = "whitened-srp-phat"
    beamformer: str = "mvdr"

    def __post_init__(self):
        if self.localiser not in LOCALISERS:
            raise ValueError(f"`localiser` must be one of {tuple(LOCALISERS)}; got {self.localiser!r}.")
        if self.beamformer not in BEAMFORMERS:
            raise ValueError(f"`beamformer` must be one of {tuple(BEAMFORMERS)}; got {self.beamformer!r}.")

    def start_q(self) -> np.ndarray:
        return named_pose(self.start_pose) if isinstance(self.start_pose, str) else np.asarray(self.start_pose, float)


class SslResult(NamedTuple):
    """`azimuth_deg` (median over frames), the map ``[T, G]`` on `grid` ``[G, 3]``, per-frame azimuths ``[T]`` (deg)."""

    azimuth_deg: float
    power_map: np.ndarray
    grid: np.ndarray
    frame_azimuths_deg: np.ndarray


@dataclasses.dataclass(frozen=True)
class PipelineResult:
    """What happened. `status`: a `PipelineStatus`; `enhanced` ``[N]`` is always there, made at `enhanced_at` ("listening"
    or "start"). `stage_seconds` is wall time; `move_seconds` the planned durations of the moves."""

    status: PipelineStatus
    message: str
    ssl: SslResult
    search: object | None  # vision.SearchResult
    plan: ListeningPlan | None
    first: Recording
    second: Recording | None
    enhanced: np.ndarray
    enhanced_at: str
    reference: int
    transcript: str | None
    stage_seconds: dict[str, float]
    move_seconds: dict[str, float]

    @property
    def face(self) -> np.ndarray | None:
        return None if self.search is None or not self.search.found else self.search.position


def oracle_masker(recording: Recording, spectrum: jax.Array) -> jax.Array:
    """The paper's oracle IRMs (eq. 1) from a simulated recording's speech and noise images."""
    if recording.speech is None or recording.noise is None:
        raise ValueError("oracle masks need the speech and noise images, which only a simulated recording has; "
                         "use the DNN masks (`dnn_masker`) with a real recording.")
    return ideal_ratio_mask(stft(jnp.asarray(recording.speech)), stft(jnp.asarray(recording.noise)))


def dnn_masker(weights=None) -> Masker:
    """The BLSTM masker (`mask_net.load_mask_net(weights)`, default the shipped small model), jitted."""
    from armear_jax.mask_net import load_mask_net, predict_masks

    config, variables = load_mask_net(weights)
    predict = jax.jit(functools.partial(predict_masks, config))
    return lambda recording, spectrum: predict(variables, spectrum)


@functools.partial(jax.jit, static_argnames=("alpha", "localiser"))
def _ssl_map(spectrum, masks, weights, alpha, localiser):
    return localisation_map(spectrum, pool_masks(masks), weights, alpha, localiser)


def localise(spectrum: jax.Array, masks: jax.Array, mics: jax.Array, grid: jax.Array | None = None,
             alpha: float = 0.1, localiser: str = "whitened-srp-phat") -> SslResult:
    """SSL with the named localiser (default the paper's whitened SRP-PHAT on online SCMs), median azimuth
    over frames.

    Args:
      spectrum: ``[C, F, T]`` STFT of the SSL channels; masks ``[C, F, T]`` their speech masks
        (pooled by max); mics ``[C, 3]`` their positions (m); grid ``[G, 3]`` (default icosphere(4));
        localiser: a name in `localisation.LOCALISERS`.
    """
    if localiser not in LOCALISERS:
        raise ValueError(f"`localiser` must be one of {tuple(LOCALISERS)}; got {localiser!r}.")
    _checks.check_rank(spectrum, 3, "spectrum", "[C, F, T]")
    _checks.check_rank(mics, 2, "mics", "[C, 3]")
    if mics.shape != (spectrum.shape[0], 3):
        raise ValueError(f"`mics` must be [C, 3] = {(spectrum.shape[0], 3)} for `spectrum` {tuple(spectrum.shape)}; "
                         f"got {tuple(mics.shape)}.")
    grid = icosphere(4) if grid is None else grid
    power = _ssl_map(spectrum, masks, srp_weights(mics, grid), alpha, localiser)
    frames = frame_azimuths(power, grid)
    median = float(np.rad2deg(median_azimuth(frames))) % 360.0
    return SslResult(median, np.asarray(power), np.asarray(grid), np.rad2deg(np.asarray(frames)) % 360.0)


AUTO_REFERENCES = {"auto": "snr", "auto-sdr": "sdr"}  # `reference` names -> `select_reference` criteria


@functools.partial(jax.jit, static_argnames=("criterion", "beamformer"))
def _beamform(spectrum, masks, reference, criterion=None, beamformer="mvdr"):
    phi_xx, phi_bb = masked_scms(spectrum, masks)
    chosen = reference if criterion is None else select_reference(phi_xx, phi_bb, criterion=criterion)
    return apply_weights(beamformer_weights(phi_xx, phi_bb, chosen, beamformer), spectrum), chosen


def enhance(spectrum: jax.Array, masks: jax.Array, reference: int | str = REFERENCE_MIC,
            length: int | None = None, beamformer: str = "mvdr") -> tuple[np.ndarray, int]:
    """Mask-based beamforming (per-channel masks, full-utterance SCMs; default the paper's Souden MVDR):
    ``[C, F, T], [C, F, T] -> [N]`` and the reference used (0-based; ``"auto"`` picks it by the MVDR's estimated
    output SNR, ``"auto-sdr"`` by its estimated SDR against each reference's own image, `select_reference`,
    whichever `beamformer`, a name in `beamforming.BEAMFORMERS`, then filters)."""
    _checks.check_rank(spectrum, 3, "spectrum", "[C, F, T]")
    if masks.shape != spectrum.shape:
        raise ValueError(f"`masks` must be [C, F, T] = {tuple(spectrum.shape)}; got {tuple(masks.shape)}.")
    if beamformer not in BEAMFORMERS:
        raise ValueError(f"`beamformer` must be one of {tuple(BEAMFORMERS)}; got {beamformer!r}.")
    if isinstance(reference, str) and reference in AUTO_REFERENCES:
        output, chosen = _beamform(spectrum, masks, jnp.asarray(0), AUTO_REFERENCES[reference], beamformer)
    elif isinstance(reference, (int, np.integer)) and 0 <= int(reference) < spectrum.shape[0]:
        output, chosen = _beamform(spectrum, masks, jnp.asarray(int(reference)), None, beamformer)
    else:
        raise ValueError(f"`reference` must be one of {tuple(AUTO_REFERENCES)} or a channel index "
                         f"0..{spectrum.shape[0] - 1}; got {reference!r}.")
    return np.asarray(istft(output[None], length)[0]), int(chosen)


class _Clock:
    def __init__(self, progress):
        self.progress, self.seconds, self._name, self._t = progress, {}, None, 0.0

    def stage(self, name: str):
        self.stop()
        if self.progress is not None:
            self.progress(name)
        self._name, self._t = name, time.perf_counter()

    def stop(self):
        if self._name is not None:
            self.seconds[self._name] = time.perf_counter() - self._t
            self._name = None


def _move(arm: ArmBackend, model: ArmModel, q_goal, config: PipelineConfig, environment) -> tuple[str, float]:
    """Plan, check and execute a joint-space move; returns ("", duration) or (reason, 0)."""
    times, waypoints = plan_trajectory(arm.joint_angles(), q_goal, config.speed_fraction)
    report = check_trajectory(model, waypoints, environment, config.margins)
    if not report.ok:
        return "; ".join(report.violations), 0.0
    arm.move(times, waypoints, environment=environment, margins=config.margins)
    return "", float(times[-1])


def run_pipeline(arm: ArmBackend, microphones: MicrophoneBackend, camera: CameraBackend, detector,
                 model: ArmModel, masker: Masker, config: PipelineConfig = PipelineConfig(),
                 transcriber=None, progress: Callable[[str], None] | None = None) -> PipelineResult:
    """Run the system once. `detector` is a `vision.FaceDetector`; `model` the `ArmModel` whose
    kinematics and layout match the arm; `transcriber` anything with ``transcribe([N]) -> str``
    (None: no ASR); `progress(stage)` is called as each stage starts."""
    from armear_jax.vision.search import find_talker

    clock, moves = _Clock(progress), {}
    environment = config.environment
    status, message = PipelineStatus.OK, ""
    q_start = config.start_q()
    offset = wrap_radians(arm.joint_angles() - q_start)  # 180 deg and -180 deg are one angle
    if np.max(np.abs(offset)) > np.deg2rad(0.5):
        clock.stage("move to the start pose")
        reason, moves["to start pose"] = _move(arm, model, q_start, config, environment)
        if reason:
            raise RuntimeError(f"cannot reach the start pose safely: {reason}")
    clock.stage("record at the start pose")
    first = microphones.record(arm.joint_angles())
    spectrum = stft(jnp.asarray(first.audio))
    clock.stage("masks at the start pose")
    masks = masker(first, spectrum)
    clock.stage(f"SSL: {LOCALISER_TITLES[config.localiser]}, sub-arrays " + "+".join(config.ssl_subarrays))
    channels = np.concatenate([np.arange(16)[SUBARRAYS[s]] for s in config.ssl_subarrays])
    mics = mic_positions(model, jnp.asarray(first.q, model.chain.body_pos.dtype))
    ssl = localise(spectrum[channels], masks[channels], mics[channels], icosphere(config.grid_subdivisions),
                   config.alpha, config.localiser)
    clock.stage("turn, look for the face")
    q_before = arm.joint_angles()
    search = find_talker(model, camera, detector, ssl.azimuth_deg, q_before, environment, config.margins,
                         config.scan_step_deg, config.scan_steps,
                         move=lambda times, waypoints: arm.move(times, waypoints, environment=environment,
                                                                margins=config.margins))
    if search.tried:
        moves["turn and look"] = float(plan_trajectory(q_before, search.q, config.speed_fraction)[0][-1])
    plan, second = None, None
    if not search.found:
        status = PipelineStatus.NO_FACE
        message = (f"no face seen looking at {', '.join(f'{a:.0f}' for a in search.tried)} deg around the SSL azimuth "
                   f"{ssl.azimuth_deg:.0f} deg" + (f" ({len(search.skipped)} look poses unsafe)" if search.skipped else "")
                   + "; enhanced at the start pose")
    else:
        clock.stage("IK: listening pose")
        plan = listening_pose(model, search.position, search.q, environment, config.margins, config.listening)
        if plan.status != ListeningStatus.OK:
            status, message = PipelineStatus(plan.status), f"listening pose: {plan.reason}; enhanced at the start pose"
        else:
            clock.stage("move to the listening pose")
            move_environment = dataclasses.replace(environment, talker=tuple(map(float, search.position)))
            reason, moves["to listening pose"] = _move(arm, model, plan.q, config, move_environment)
            if reason:
                status, message = PipelineStatus.UNSAFE, f"the move to the listening pose is unsafe: {reason}; enhanced at the start pose"
            else:
                clock.stage("record at the listening pose")
                second = microphones.record(arm.joint_angles())
    recording = second if second is not None else first
    clock.stage(f"masks and {config.beamformer.upper()}" + (" at the listening pose" if second is not None else " at the start pose"))
    spectrum = stft(jnp.asarray(recording.audio))
    masks = masker(recording, spectrum) if second is not None else masks
    enhanced, reference = enhance(spectrum, masks, config.reference, recording.audio.shape[-1], config.beamformer)
    transcript = None
    if transcriber is not None:
        clock.stage("ASR")
        transcript = transcriber.transcribe(enhanced)
    clock.stop()
    return PipelineResult(status, message, ssl, search, plan, first, second, enhanced,
                          "listening" if second is not None else "start", reference, transcript, clock.seconds, moves)


def talker_azimuth_deg(position) -> float:
    """Azimuth (deg, [0, 360)) of a base-frame position ``[3]``."""
    return float(np.rad2deg(azimuth(jnp.asarray(position, jnp.float32)))) % 360.0
