"""One summary layout for every run of the system: `armear demo`, `armear run --backend sim` and
`armear run --backend real` write the same `SessionSummary` (its JSON is `dataclasses.asdict`).

`summarise` builds it from a `pipeline.PipelineResult`; `summary_from_dict` reads one back and raises
ValueError naming the first field that is missing, unknown or of the wrong type. Sections that a backend
cannot fill are None: `scene` and `si_sdr_db` (simulation only: they need the clean speech), `hardware`
(the real arm only). Pure: no files, no printing.
"""

from __future__ import annotations

import dataclasses
import types
import typing

import numpy as np

from armear_jax import __version__
from armear_jax.grids import azimuth_error_deg

__all__ = ["SCHEMA", "Methods", "Scene", "Doa", "SkippedLook", "Face", "Poses", "Listening", "SiSdr", "Transcript",
           "Asr", "Moves", "ArmLink", "EnvironmentInfo", "CameraInfo", "Recordings", "LookPlan", "Hardware", "Files",
           "SessionSummary", "summarise", "summary_from_dict", "environment_info", "degrees"]

SCHEMA = "armear-session/1"


@dataclasses.dataclass(frozen=True)
class Methods:
    """The methods by name: mask source ("dnn" or "oracle"), localiser, beamformer, MVDR reference as asked for
    ("16", "auto", "auto-sdr")."""

    masks: str
    localiser: str
    beamformer: str
    reference: str


@dataclasses.dataclass(frozen=True)
class Scene:
    """The simulated room's draw (`simulation.draw_setting`): seed, SNR on sub-array A, hardware realism, noise type and
    azimuth, talker azimuth and distance, the test utterances and their text."""

    seed: int
    snr_db: float
    realism: str
    noise: str
    noise_doa_deg: float
    talker_doa_deg: float
    talker_distance_m: float
    utterances: list[str]
    text: str


@dataclasses.dataclass(frozen=True)
class Doa:
    """SSL: median azimuth over `frames` frames; the truth and the error where the simulation knows them (deg)."""

    estimate_deg: float
    frames: int
    truth_deg: float | None
    error_deg: float | None


@dataclasses.dataclass(frozen=True)
class SkippedLook:
    """A look pose the face search did not take, and why."""

    azimuth_deg: float
    reason: str


@dataclasses.dataclass(frozen=True)
class Face:
    """The face's 3-D position (m, base frame; None: not found), the truth and error where known, the look azimuths."""

    estimate_m: list[float] | None
    truth_m: list[float] | None
    error_m: float | None
    looked_at_deg: list[float]
    skipped: list[SkippedLook]


@dataclasses.dataclass(frozen=True)
class Poses:
    """Joint angles (deg) of the start, look and listening poses (None: not reached)."""

    start: list[float]
    look: list[float] | None
    listening: list[float] | None


@dataclasses.dataclass(frozen=True)
class Listening:
    """The IK listening plan (`arm.ListeningPlan`): status, target (m), distance to the face (m), IK error (m),
    reason."""

    status: str
    target_m: list[float]
    distance_to_face_m: float
    ik_error_m: float
    reason: str


@dataclasses.dataclass(frozen=True)
class SiSdr:
    """SI-SDR (dB) of mic 16 and the beamformer output at the start and listening poses (simulation only)."""

    mic16_start: float
    mvdr_start: float
    mic16_listening: float | None
    mvdr_final: float


@dataclasses.dataclass(frozen=True)
class Transcript:
    """Whisper's text of one signal; its WER against the reference text where there is one."""

    text: str
    wer: float | None


@dataclasses.dataclass(frozen=True)
class Asr:
    """The reference text (simulation) and the transcripts (None: not transcribed; all None without ASR)."""

    reference: str | None
    mic16_start: Transcript | None
    mic16_listening: Transcript | None
    mvdr_final: Transcript | None


@dataclasses.dataclass(frozen=True)
class Moves:
    """Planned duration of each move (s), and the time the arm spent moving where the backend logs it."""

    planned_seconds: dict[str, float]
    executed_seconds: float | None


@dataclasses.dataclass(frozen=True)
class ArmLink:
    ip: str
    port: int
    speed_fraction: float


@dataclasses.dataclass(frozen=True)
class EnvironmentInfo:
    """The cell every move was checked against (`arm.safety.Environment`) and where it came from."""

    source: str
    table_z: float
    floor_z: float
    room_min: list[float]
    room_max: list[float]
    workspace_radius: float


@dataclasses.dataclass(frozen=True)
class CameraInfo:
    """Where the intrinsics came from; colour and depth ``[fx, fy, cx, cy, width, height]``."""

    intrinsics_source: str | None
    color: list[float] | None
    depth: list[float] | None


@dataclasses.dataclass(frozen=True)
class Recordings:
    """The takes written (relative paths) and the capture device of the last one."""

    takes: list[str]
    device: str | None
    device_samplerate: int | None
    overruns_last_take: int | None


@dataclasses.dataclass(frozen=True)
class LookPlan:
    """A look pose a dry run would try, checked (nothing sent)."""

    azimuth_deg: float
    q_deg: list[float]
    safe: bool
    violations: list[str]


@dataclasses.dataclass(frozen=True)
class Hardware:
    """The real backend: the arm link, the checked environment, the camera (None: not opened), the takes, and the
    look poses a dry run would try (None: not a dry run)."""

    arm: ArmLink
    environment: EnvironmentInfo
    camera: CameraInfo | None
    recordings: Recordings
    would_look: list[LookPlan] | None


@dataclasses.dataclass(frozen=True)
class Files:
    """The audio and figure files written beside ``summary.json`` (names in the output folder)."""

    audio: list[str]
    figures: list[str]


@dataclasses.dataclass(frozen=True)
class Source:
    """The code that made the summary: the package version and the git commit of its checkout ("+dirty" when
    tracked files differ from it; "unknown" outside a git checkout)."""

    version: str
    commit: str


@dataclasses.dataclass(frozen=True)
class SessionSummary:
    """What one run did. `command`: "demo" or "run"; `backend`: "sim" or "real"; `status`: a `PipelineStatus` or
    "dry_run"; `reference_mic` is 1-based; `enhanced_at` names the pose the output was made at."""

    schema: str
    source: Source
    command: str
    backend: str
    status: str
    message: str
    methods: Methods
    scene: Scene | None
    doa: Doa
    face: Face
    poses_deg: Poses
    listening: Listening | None
    reference_mic: int
    enhanced_at: str
    si_sdr_db: SiSdr | None
    asr: Asr
    moves: Moves
    stage_seconds: dict[str, float]
    hardware: Hardware | None
    files: Files


def degrees(q) -> list[float]:
    """Joint angles ``[7]`` rad -> degrees rounded to 0.01."""
    return [round(float(v), 2) for v in np.rad2deg(np.asarray(q, float))]


def _floats(x) -> list[float]:
    return [float(v) for v in np.asarray(x, float).ravel()]


def environment_info(environment, source: str) -> EnvironmentInfo:
    """The `EnvironmentInfo` of an `arm.safety.Environment` read from `source` (a path or "defaults")."""
    return EnvironmentInfo(source, float(environment.table_z), float(environment.floor_z),
                           _floats(environment.room_min), _floats(environment.room_max),
                           float(environment.workspace_radius))


def summarise(result, config, *, command: str, backend: str, masks: str, scene: Scene | None = None,
              truth_doa_deg: float | None = None, truth_face_m=None, si_sdr_db: SiSdr | None = None,
              asr: Asr | None = None, executed_seconds: float | None = None,
              hardware: Hardware | None = None) -> SessionSummary:
    """The `SessionSummary` of a `PipelineResult` (or anything with its attributes) run with `config`
    (`PipelineConfig`). The truths, `si_sdr_db` and `asr` come from the simulation's evaluation; without `asr`,
    the result's own transcript (no WER). `stage_seconds` gets no total and `files` stays empty: the writer fills
    both."""
    search, plan, first, second, face = result.search, result.plan, result.first, result.second, result.face
    estimate = float(result.ssl.azimuth_deg)
    error = None if truth_doa_deg is None else float(azimuth_error_deg(estimate, truth_doa_deg))
    face_error = None
    if face is not None and truth_face_m is not None:
        face_error = float(np.linalg.norm(np.asarray(face, float) - np.asarray(truth_face_m, float)))
    reference = config.reference if isinstance(config.reference, str) else str(int(config.reference) + 1)
    if asr is None:
        text = result.transcript
        asr = Asr(None, None, None, None if text is None else Transcript(text, None))
    return SessionSummary(
        schema=SCHEMA, source=Source(__version__, "unknown"), command=command, backend=backend, status=str(result.status), message=result.message,
        methods=Methods(masks, config.localiser, config.beamformer, reference), scene=scene,
        doa=Doa(estimate, len(result.ssl.frame_azimuths_deg), truth_doa_deg, error),
        face=Face(None if face is None else _floats(face), None if truth_face_m is None else _floats(truth_face_m),
                  face_error, [] if search is None else [float(a) for a in search.tried],
                  [] if search is None else [SkippedLook(float(a), str(r)) for a, r in search.skipped]),
        poses_deg=Poses(degrees(first.q), None if search is None else degrees(search.q),
                        None if second is None else degrees(second.q)),
        listening=None if plan is None else Listening(str(plan.status), _floats(plan.target), float(plan.distance),
                                                      float(plan.position_error), str(plan.reason)),
        reference_mic=int(result.reference) + 1, enhanced_at=result.enhanced_at, si_sdr_db=si_sdr_db, asr=asr,
        moves=Moves({k: float(v) for k, v in result.move_seconds.items()}, executed_seconds),
        stage_seconds={k: float(v) for k, v in result.stage_seconds.items()}, hardware=hardware, files=Files([], []))


def summary_from_dict(data) -> SessionSummary:
    """The `SessionSummary` of a JSON object (``json.loads`` of ``summary.json``), checked field by field.
    Raises ValueError naming the first path (``face.error_m``) that is missing, unknown or of the wrong type."""
    return _read(data, SessionSummary, "summary")


def _read(value, hint, path: str):
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _read(value, inner, path)
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ValueError(f"{path} must be an object ({hint.__name__}); got {type(value).__name__}.")
        hints = typing.get_type_hints(hint)
        missing = [name for name in hints if name not in value]
        unknown = sorted(set(value) - set(hints))
        if missing or unknown:
            what = [f"missing {', '.join(missing)}"] * bool(missing) + [f"unknown {', '.join(unknown)}"] * bool(unknown)
            raise ValueError(f"{path}: {'; '.join(what)} (the {hint.__name__} layout, armear_jax.session_report).")
        return hint(**{name: _read(value[name], h, f"{path}.{name}") for name, h in hints.items()})
    if origin is list:
        if not isinstance(value, list):
            raise ValueError(f"{path} must be a list; got {type(value).__name__}.")
        return [_read(v, args[0], f"{path}[{k}]") for k, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise ValueError(f"{path} must be an object; got {type(value).__name__}.")
        return {str(k): _read(v, args[1], f"{path}.{k}") for k, v in value.items()}
    fits = {float: (int, float), int: (int,), str: (str,), bool: (bool,)}[hint]
    if not isinstance(value, fits) or (hint is not bool and isinstance(value, bool)):
        raise ValueError(f"{path} must be {hint.__name__}; got {value!r}.")
    return float(value) if hint is float else value
