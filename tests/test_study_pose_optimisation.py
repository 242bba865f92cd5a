"""The pose-optimisation study: its geometry grids, the summary recomputed from rows, paired gains and the WER
of a no-ASR run."""

import csv

import numpy as np
import pytest

from studies.pose_optimisation import run as study
from studies.pose_optimisation.summary import summarise


def test_study_grids_cover_the_issue():
    quick, full = study.geometries("quick"), study.geometries("full")
    assert {g.talker_doa for g in full} == {45.0, 135.0, 225.0, 315.0}
    assert {g.distance for g in full} == {1.0, 1.5, 2.0, 2.5} and len({g.face_height for g in full}) == 3
    assert len(full) == 4 * 4 * 3 * 4 and len(quick) == 8
    assert len({g.name for g in full}) == len(full)  # keys are unique
    wide = study.geometries("wide")
    assert len(wide) == 48 and {(g.distance, g.face_height) for g in wide} == {(g.distance, g.face_height)
                                                                                  for g in full}
    assert all(abs((g.noise_doa - g.talker_doa + 180) % 360 - 180) >= 60 for g in full)


def test_summary_recomputes_the_means_from_the_rows(tmp_path):
    rows = []
    for geometry, seconds in (("g1", 2.0), ("g2", 6.0)):
        for device, si in (("optim", 10.0), ("optim_sdr", 7.0), ("paper", 8.0)):
            for masks in ("oracle", "dnn"):
                rows.append(dict(geometry=geometry, snr_db=0.0, device=device, masks=masks, talker_doa=45,
                                 distance=1.5, face_height=0.85, noise_doa=135, noise="drill", reference=16,
                                 si_sdr_db=si + (1.0 if geometry == "g2" else 0.0), wer=0.1 if device == "optim"
                                 else 0.3, words=8, seconds=seconds, proxy_db=si + 20,
                                 proxy_sdr_db=si - 3 if device == "optim_sdr" else si - 5, text="x"))
                if masks == "oracle":  # two more tail realisations: b moves the paper pose above optim, c is a
                    a = rows[-1]["si_sdr_db"]
                    rows[-1].update(si_sdr_tail_b_db=a + {"optim": -1.0, "paper": 2.0}.get(device, 0.0),
                                    si_sdr_tail_c_db=a)
    path = tmp_path / "results.csv"
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=study.FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    text = summarise(path, tmp_path)
    assert "| Optim. (SINR gradient) | 10.75 |" in text  # (10 * 2 + 11 * 6) / 8, duration-weighted
    assert "| Optim. (paper's IK) | 30.0 |" in text  # WER in %
    assert "SINR proxy: Optim. (SINR gradient) vs the paper's pose: the proxy and the rendered oracle-mask SI-SDR " \
           "agree on which is better in 100 %" in text
    # the SDR proxy prefers the SDR pose (4 > 3 dB), the rendered SI-SDR the paper pose (7 < 8 dB)
    assert "SDR proxy: Optim. (SDR gradient) vs the paper's pose: the proxy and the rendered oracle-mask SI-SDR " \
           "agree on which is better in 0 %" in text
    assert "(Spearman, mean over geometries): a-b 0.50, a-c 1.00, b-c 0.50" in text
    assert "Optim. (SINR gradient) − paper's pose: +1.00 dB on the mean of the three realisations; better in 67 % " \
           "of the 6 (geometry, realisation) pairs; per realisation +2.00, -1.00, +2.00 dB" in text
    assert "| 1.5 m, oracle | 10.75 | 7.75 | 8.75 |" in text  # by distance, one SNR
    assert "| 1.5 m | 10.0 | 30.0 | 30.0 | 16 |" in text  # WER by distance: optim, optim_sdr, paper; paper's words
    assert "| Optim. (SINR gradient) | SI-SDR, oracle masks (dB) | +2.00 [+2.00, +2.00] |" in text  # paired gains
    assert "| Optim. (SINR gradient) | WER, DNN masks (points) | -20.0 [-20.0, -20.0] |" in text
    assert "| Optim. (SDR gradient) | SI-SDR, DNN masks (dB) | -1.00 [-1.00, -1.00] |" in text
    assert (tmp_path / "metrics_vs_snr.png").stat().st_size > 10_000


def test_paired_gain_interval_is_the_normal_one_for_many_geometries_and_names_bad_input():
    from studies.pose_optimisation.summary import paired_gain

    diffs = np.random.default_rng(3).normal(0.5, 1.0, 400)
    gain, low, high = paired_gain(diffs, np.ones(400), resamples=4000)
    half = 1.96 * diffs.std() / np.sqrt(diffs.size)  # the central limit theorem's 95 % interval
    assert gain == pytest.approx(diffs.mean()) and low < gain < high
    assert (high - low) / 2 == pytest.approx(half, rel=0.1) and (low + high) / 2 == pytest.approx(gain, abs=0.02)
    heavy = paired_gain([0.0, 1.0], [1.0, 3.0])  # weights count: (0 * 1 + 1 * 3) / 4
    assert heavy[0] == pytest.approx(0.75) and heavy[1] == 0.0 and heavy[2] == 1.0
    with pytest.raises(ValueError, match=r"got \(3,\) and \(2,\)"):
        paired_gain([1.0, 2.0, 3.0], [1.0, 1.0])


def test_a_no_asr_run_gets_its_wer_from_transcripts_at_its_recorded_poses(tmp_path):
    base = dict(snr_db=0.0, talker_doa=45, distance=1.5, face_height=0.85, noise_doa=135, noise="drill", reference=16,
                words=10, seconds=3.0, proxy_db="", proxy_sdr_db="", si_sdr_tail_b_db="", si_sdr_tail_c_db="",
                text="", wer="")
    q = {d: " ".join(f"{10.0 * k + i:.3f}" for i in range(7)) for k, d in enumerate(study.DEVICES[:4])}
    rows = [dict(base, geometry=g, device=d, masks="dnn", si_sdr_db=8.0, q_deg=q[d]) for g in ("g1", "g2")
            for d in study.DEVICES[:4]]
    rows[-1]["q_deg"] = ""  # g2 lacks one pose: nothing recorded to transcribe at
    for name, table in (("results.csv", rows), ("transcripts.csv", [dict(r, wer=0.2, text="said", si_sdr_db=8.25)
                                                                    for r in rows[:4]])):
        with open(tmp_path / name, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=study.FIELDS)
            writer.writeheader()
            writer.writerows(table)
    poses = study.recorded_poses(rows, "g1")
    np.testing.assert_allclose(poses["optim_sdr"], np.deg2rad(np.arange(10.0, 17.0)))  # DEVICES[1]
    assert set(poses) == set(study.DEVICES[:4]) and study.recorded_poses(rows, "g2") is None
    text = summarise(tmp_path / "results.csv", tmp_path)
    assert "| Optim. (paper's IK) | 20.0 |" in text and "(word-weighted mean, %; 1 geometries per cell)" in text
    assert "The WER of 4 rows comes from `transcripts.csv`" in text and "reproduced within 0.250 dB" in text
