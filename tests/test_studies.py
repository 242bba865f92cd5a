"""Study plumbing: the resumable results table, the study grids, and the summary recomputed from rows."""

import csv

import numpy as np
import pytest

from studies._store import ResultStore
from studies.pose_optimisation import run as study
from studies.pose_optimisation.summary import summarise

FIELDS = ["case", "snr", "value"]


def test_store_resumes_without_losing_or_double_counting(tmp_path):
    store = ResultStore(tmp_path / "r.csv", FIELDS, key_size=2)
    store.add({"case": "a", "snr": 0, "value": 1.5})
    store.add({"case": "a", "snr": 5, "value": 2.5})
    store.add({"case": "a", "snr": 5, "value": 9.9})  # a repeat of a finished key is ignored
    with open(tmp_path / "r.csv", "a") as f:
        f.write("b,0")  # a torn last line: the run died mid-write
    again = ResultStore(tmp_path / "r.csv", FIELDS, key_size=2)
    assert again.done("a", 0) and again.done("a", 5) and not again.done("b", 0)
    assert [r["value"] for r in again.rows()] == ["1.5", "2.5"]
    again.add({"case": "b", "snr": 0, "value": 3.0})
    with open(tmp_path / "r.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["case"], r["snr"]) for r in rows] == [("a", "0"), ("a", "5"), ("b", "0")]
    with pytest.raises(ValueError, match="columns"):
        ResultStore(tmp_path / "r.csv", ["other", "columns"], key_size=1)


def test_study_grids_cover_the_issue():
    quick, full = study.geometries("quick"), study.geometries("full")
    assert {g.talker_doa for g in full} == {45.0, 135.0, 225.0, 315.0}
    assert {g.distance for g in full} == {1.0, 1.5, 2.0, 2.5} and len({g.face_height for g in full}) == 3
    assert len(full) == 4 * 4 * 3 * 4 and len(quick) == 8
    assert len({g.name for g in full}) == len(full)  # keys are unique
    assert all(abs((g.noise_doa - g.talker_doa + 180) % 360 - 180) >= 60 for g in full)


def test_summary_recomputes_the_means_from_the_rows(tmp_path):
    rows = []
    for geometry, seconds in (("g1", 2.0), ("g2", 6.0)):
        for device, si in (("optim", 10.0), ("paper", 8.0)):
            for masks in ("oracle", "dnn"):
                rows.append(dict(geometry=geometry, snr_db=0.0, device=device, masks=masks, talker_doa=45,
                                 distance=1.5, face_height=0.85, noise_doa=135, noise="drill", reference=16,
                                 si_sdr_db=si + (1.0 if geometry == "g2" else 0.0), wer=0.1 if device == "optim"
                                 else 0.3, words=8, seconds=seconds, proxy_db=si + 20, text="x"))
    path = tmp_path / "results.csv"
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=study.FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    text = summarise(path, tmp_path)
    assert "| Optim. (gradient) | 10.75 |" in text  # (10 * 2 + 11 * 6) / 8, duration-weighted
    assert "| Optim. (paper's IK) | 30.0 |" in text  # WER in %
    assert "agree on which is better in 100 %" in text
    assert (tmp_path / "metrics_vs_snr.png").stat().st_size > 10_000


def test_ssl_grid_is_the_papers_and_the_table_counts_within_15_degrees(tmp_path):
    from studies.ssl import run as ssl
    from studies.ssl.summary import summarise as ssl_summary

    paper = list(ssl.cases("paper"))
    assert len(paper) == 1944 * 4 and len({c for c in paper}) == len(paper)
    assert {c[0] for c in paper} == set(range(0, 360, 20)) and {c[1] for c in paper} == set(range(10, 360, 20))
    np.testing.assert_allclose(ssl._error([355.0, 10.0, 200.0], 5.0), [10.0, 5.0, 165.0])
    rows = [dict(speech_doa=0.0, noise_doa=90.0, noise="drill", snr_db=0.0, masks=m, truth_deg=0.0,
                 whitened_deg=e, whitened_error_deg=e, plain_deg=90.0, plain_error_deg=90.0, pra_deg="",
                 pra_error_deg="") for m in ("oracle", "dnn") for e in (3.0, 14.9, 15.1, 40.0)]
    path = tmp_path / "results.csv"
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=ssl.FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    text = ssl_summary(path, tmp_path)
    assert "| 0 | 50.0 % | 93.78 % | 50.0 % | 90.43 % | 0.0 % |" in text
