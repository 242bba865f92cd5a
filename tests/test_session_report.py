"""The one summary layout (`armear_jax.session_report`): built from a pipeline result, read back field by field,
and every divergence named."""

import dataclasses
import json

import numpy as np
import pytest

from armear_jax.cli.session_output import format_console, format_report
from armear_jax.session_report import SessionSummary, summarise, summary_from_dict


class _Search:
    found, position, tried, skipped = True, np.array([0.1, 1.4, 0.8]), [95.0], [(115.0, "self-collision")]
    q = np.zeros(7)


class _Plan:
    status, target, distance, position_error, reason = "ok", np.array([0.1, 0.7, 0.8]), 0.74, 1e-4, ""


class _Ssl:
    azimuth_deg, frame_azimuths_deg = 96.0, np.zeros(12)


class _Result:
    status, message, ssl, search, plan, enhanced_at, reference, transcript = (
        "ok", "", _Ssl(), _Search(), _Plan(), "listening", 15, "hello")
    first = second = type("Recording", (), {"q": np.zeros(7)})()
    face = _Search.position
    stage_seconds, move_seconds = {"SSL": 1.5}, {"turn and look": 4.0}


def _summary() -> dict:
    from armear_jax.pipeline import PipelineConfig

    summary = summarise(_Result(), PipelineConfig(), command="run", backend="sim", masks="dnn", truth_doa_deg=94.0,
                        truth_face_m=(0.1, 1.41, 0.8))
    return json.loads(json.dumps(dataclasses.asdict(summary)))


def test_a_summary_reads_back_as_written():
    data = _summary()
    summary = summary_from_dict(data)
    assert isinstance(summary, SessionSummary) and dataclasses.asdict(summary) == data
    assert summary.doa.error_deg == pytest.approx(2.0) and summary.face.error_m == pytest.approx(0.01)
    assert summary.asr.mvdr_final.text == "hello" and summary.asr.mvdr_final.wer is None
    assert summary.methods.reference == "16" and summary.face.skipped[0].reason == "self-collision"


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["doa"].pop("frames"), r"summary.doa: missing frames"),
    (lambda d: d["face"].update(error_cm=1.0), r"summary.face: unknown error_cm"),
    (lambda d: d.update(si_sdr_db={"mic16_start": 1.0}), r"summary.si_sdr_db: missing mvdr_start"),
    (lambda d: d["poses_deg"].update(start="home"), r"summary.poses_deg.start must be a list"),
    (lambda d: d.update(reference_mic=16.0), r"summary.reference_mic must be int"),
    (lambda d: d["moves"]["planned_seconds"].update(back=True), r"summary.moves.planned_seconds.back must be float"),
])
def test_every_divergence_from_the_layout_is_named(edit, message):
    data = _summary()
    edit(data)
    with pytest.raises(ValueError, match=message):
        summary_from_dict(data)


def test_the_report_and_console_read_a_summary_without_a_scene(tmp_path):
    summary = summary_from_dict(_summary() | {"stage_seconds": {"SSL": 1.5, "total": 3.0}})
    report = format_report(summary)
    assert report.startswith("# armear run report (sim)") and "96.0 deg (truth 94.0, error 2.0 deg)" in report
    assert "| MVDR at the listening pose (output) | — | — | hello |" in report
    console = format_console(summary, tmp_path)
    assert "status: ok" in console and "transcript: hello" in console


def test_a_summary_records_the_code_that_made_it(tmp_path, monkeypatch):
    """Kills: no commit in summary.json or report.md, "+dirty" dropped, a failure of git raised instead of
    recorded as unknown."""
    import subprocess

    import armear_jax
    from armear_jax.cli import session_output

    summary = summary_from_dict(_summary())
    assert summary.source.version == armear_jax.__version__
    monkeypatch.setattr(session_output, "source_commit", lambda: "abc1234+dirty")
    monkeypatch.setattr(session_output, "write_audio", lambda out, result: [])
    session_output.finish(tmp_path, summary, _Result(), 0.0)
    written = json.loads((tmp_path / "summary.json").read_text())
    assert written["source"] == {"version": armear_jax.__version__, "commit": "abc1234+dirty"}
    assert "at commit abc1234+dirty" in (tmp_path / "report.md").read_text()
    monkeypatch.undo()

    def no_git(*args, **kwargs):
        raise FileNotFoundError("git")

    monkeypatch.setattr(subprocess, "run", no_git)
    assert session_output.source_commit() == "unknown"
