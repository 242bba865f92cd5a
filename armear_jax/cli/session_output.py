"""What every run of the system writes and prints (`armear demo`, `armear run`): the audio, ``summary.json``
(the `session_report.SessionSummary` layout), ``report.md`` and the closing console lines. An edge: files and
printing; the summary itself is built in `armear_jax.session_report`."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import time
from pathlib import Path

import numpy as np

from armear_jax.localisation import LOCALISER_TITLES
from armear_jax.session_report import SessionSummary

__all__ = ["clock", "write_audio", "format_report", "format_console", "finish"]


def clock():
    """``(say, t0)``: `say(text)` prints text after the seconds since `t0`."""
    t0 = time.perf_counter()

    def say(text: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f} s] {text}", flush=True)

    return say, t0


def write_audio(out: Path, result) -> list[str]:
    """The takes (16 channels), mic 16 at the start pose and the enhanced output as float WAVs at 16 kHz, all on
    one scale (the start take's peak) so their levels compare; returns the file names."""
    import soundfile as sf

    from armear_jax.beamforming import REFERENCE_MIC
    from armear_jax.stft import SAMPLE_RATE

    peak = float(np.max(np.abs(result.first.audio))) or 1.0
    files = {"start_16ch.wav": result.first.audio.T, "mic16_start.wav": result.first.audio[REFERENCE_MIC]}
    if result.second is not None:
        files["listening_16ch.wav"] = result.second.audio.T
    files["enhanced.wav"] = np.asarray(result.enhanced)
    for name, audio in files.items():
        sf.write(out / name, np.asarray(audio) / peak, SAMPLE_RATE, subtype="FLOAT")
    return list(files)


def finish(out: Path, summary: SessionSummary, result, t0: float, draw=None) -> int:
    """Write the audio, the figures (`draw(out) -> names`, if given), ``summary.json`` and ``report.md`` to `out`;
    print the closing lines. Returns the exit code: 0 if the run ended "ok" (or was a dry run), else 1."""
    out.mkdir(parents=True, exist_ok=True)
    audio = write_audio(out, result)
    figures = [] if draw is None else list(draw(out))
    summary = dataclasses.replace(summary, files=dataclasses.replace(summary.files, audio=audio, figures=figures),
                                  source=dataclasses.replace(summary.source, commit=source_commit()),
                                  stage_seconds=summary.stage_seconds | {"total": time.perf_counter() - t0})
    (out / "summary.json").write_text(json.dumps(dataclasses.asdict(summary), indent=2) + "\n")
    (out / "report.md").write_text(format_report(summary))
    print(format_console(summary, out))
    return 0 if summary.status in ("ok", "dry_run") else 1


def source_commit() -> str:
    """The git commit of the checkout this package runs from, "+dirty" when tracked files differ from it;
    "unknown" when it is not a git checkout (an installed wheel) or git is missing."""
    here = str(Path(__file__).resolve().parent)
    try:
        head = subprocess.run(["git", "-C", here, "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              timeout=10)
        if head.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "-C", here, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head.stdout.strip() + ("+dirty" if dirty else "")


def _fmt(value, unit: str = "", digits: int = 1, scale: float = 1.0) -> str:
    return "—" if value is None else f"{value * scale:.{digits}f}{unit}"


def _where(s: SessionSummary) -> str:
    if s.scene is not None:
        c = s.scene
        return (f"Simulated room 5 x 5 x 2.75 m, RT60 0.4 s; talker {c.talker_distance_m:g} m away at "
                f"{s.doa.truth_deg:.1f} deg; {c.noise} noise at {c.noise_doa_deg:.1f} deg; SNR {c.snr_db:g} dB on "
                f"sub-array A; {s.methods.masks} masks; {c.realism} realism (docs/realism.md); seed {c.seed}.")
    if s.hardware is not None:
        return (f"The Gen3 at {s.hardware.arm.ip}:{s.hardware.arm.port}; environment: "
                f"{s.hardware.environment.source}; {s.methods.masks} masks.")
    return f"Backend {s.backend}."


def _stage_rows(s: SessionSummary) -> list[tuple[str, str]]:
    doa, face, poses, listening = s.doa, s.face, s.poses_deg, s.listening
    truth = "" if doa.truth_deg is None else f" (truth {doa.truth_deg:.1f}, error {doa.error_deg:.1f} deg)"
    looked = ", ".join(f"{a:.0f}" for a in face.looked_at_deg) or "nothing"
    found = "no face" if face.estimate_m is None else f"face at {np.round(face.estimate_m, 3).tolist()} m"
    error = "" if face.error_m is None else f", error {_fmt(face.error_m, ' cm', scale=100)}"
    plan = "not planned" if listening is None else (
        f"{listening.status}: end effector {_fmt(listening.distance_to_face_m, ' m', 2)} from the face, IK error "
        f"{_fmt(listening.ik_error_m, ' mm', scale=1000)}")
    rows = [(f"SSL ({LOCALISER_TITLES.get(s.methods.localiser, s.methods.localiser)}, A+B)",
             f"{doa.estimate_deg:.1f} deg{truth}"),
            ("face search", f"looked at {looked} deg; {found}{error}"),
            ("listening pose", plan),
            ("joint angles (deg)", f"start {poses.start}, look {poses.look}, listening {poses.listening}"),
            ("arm motion (planned durations)",
             ", ".join(f"{k} {v:.1f} s" for k, v in s.moves.planned_seconds.items()) or "none"),
            (s.methods.beamformer.upper(), f"reference mic {s.reference_mic}, at the {s.enhanced_at} pose")]
    if s.hardware is not None and s.hardware.would_look is not None:
        rows.append(("would look at", ", ".join(f"{w.azimuth_deg:.0f} deg" + ("" if w.safe else " (unsafe)")
                                                for w in s.hardware.would_look)))
    return rows


def _signal_rows(s: SessionSummary) -> list[str]:
    si, asr, name = s.si_sdr_db, s.asr, s.methods.beamformer.upper()
    rows = [("mic 16, start pose (input)", None if si is None else si.mic16_start, asr.mic16_start),
            (f"{name} at the start pose (no arm motion)", None if si is None else si.mvdr_start, None),
            ("mic 16, listening pose", None if si is None else si.mic16_listening, asr.mic16_listening),
            (f"{name} at the {s.enhanced_at} pose (output)", None if si is None else si.mvdr_final, asr.mvdr_final)]
    return [f"| {title} | {_fmt(value, ' dB', 2)} | "
            + ("— | — |" if text is None else f"{_fmt(text.wer, ' %', 0, 100)} | {text.text} |")
            for title, value, text in rows]


def format_report(s: SessionSummary) -> str:
    """``report.md`` of a summary: where, the status, the stages, the signals (SI-SDR, WER, transcripts), the
    figures, the wall times, the files."""
    status = "the pipeline ran to the end" if s.status == "ok" else f"**{s.status}**: {s.message}"
    stages = "\n".join(f"| {k} | {v} |" for k, v in _stage_rows(s))
    signals = "\n".join(_signal_rows(s))
    reference = "" if s.asr.reference is None else f'\nReference text: "{s.asr.reference}"\n'
    figures = "".join(f"\n![{Path(name).stem.replace('_', ' ')}]({name})\n" for name in s.files.figures)
    times = "\n".join(f"| {k} | {v:.2f} |" for k, v in s.stage_seconds.items())
    audio = ", ".join(f"`{name}`" for name in s.files.audio) or "none"
    return f"""# armear {s.command} report ({s.backend})

{_where(s)}
Status: {status}.
Made by armear_jax {s.source.version} at commit {s.source.commit}.

| stage | result |
|---|---|
{stages}

| signal | SI-SDR | WER | Whisper base transcript |
|---|---|---|---|
{signals}
{reference}{figures}
| stage | wall time (s) |
|---|---|
{times}

Audio: {audio}; everything in `summary.json`.
"""


def format_console(s: SessionSummary, out: Path) -> str:
    """The closing lines printed after a run."""
    doa, face, si, asr = s.doa, s.face, s.si_sdr_db, s.asr
    lines = ["", f"status: {s.status}" + (f" ({s.message})" if s.message else "")]
    truth = "" if doa.truth_deg is None else f" (truth {doa.truth_deg:.1f} deg, error {doa.error_deg:.1f} deg)"
    lines.append(f"SSL azimuth: {doa.estimate_deg:.1f} deg{truth}")
    if face.estimate_m is not None:
        error = "" if face.error_m is None else f", error {face.error_m * 100:.1f} cm"
        lines.append(f"face at {np.round(face.estimate_m, 3).tolist()} m{error}; listening pose "
                     f"{s.poses_deg.listening} deg")
    if si is not None:
        lines.append(f"SI-SDR: mic 16 at start {si.mic16_start:.1f} dB -> {s.methods.beamformer.upper()} at the "
                     f"{s.enhanced_at} pose {si.mvdr_final:.1f} dB (without moving {si.mvdr_start:.1f} dB)")
    if asr.mvdr_final is not None:
        lines.append(f"transcript: {asr.mvdr_final.text}")
        if asr.mic16_start is not None and asr.mvdr_final.wer is not None:
            lines.append(f"WER: mic 16 at start {asr.mic16_start.wer * 100:.0f} % -> enhanced "
                         f"{asr.mvdr_final.wer * 100:.0f} %")
    lines.append(f"wrote {out / 'summary.json'}, {out / 'report.md'} and {len(s.files.audio)} WAVs"
                 + (f", {len(s.files.figures)} figures" if s.files.figures else "")
                 + f" (total {s.stage_seconds['total']:.0f} s)")
    return "\n".join(lines)
