"""The side-by-side algorithm tables (`studies.methods_tables`) on made-up results folders."""

from __future__ import annotations

import csv

import pytest

from studies import methods_tables


def _write(folder, fields, rows):
    folder.mkdir(parents=True)
    with open(folder / "results.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fields)
        writer.writeheader()
        writer.writerows(rows)


@pytest.fixture
def studies_root(tmp_path, monkeypatch):
    monkeypatch.setattr(methods_tables, "HERE", tmp_path)
    monkeypatch.setattr("studies.provenance.staleness", lambda folder, study, root=None: None)
    return tmp_path


def test_ssl_rows_are_paired_by_mixture_and_the_difference_is_new_minus_paper(studies_root):
    """Kills: the difference taken the wrong way round, rows compared by position instead of by mixture, a
    mixture held by one folder only counted."""
    fields = [*methods_tables.KEYS["ssl"], methods_tables.ER_COLUMN]
    paper = [dict(speech_doa=d, noise_doa=0, noise="drill", snr_db=-5.0, masks="dnn", whitened_error_deg=e)
             for d, e in ((0, 40.0), (10, 40.0), (20, 3.0), (30, 3.0))]
    other = [dict(row, whitened_error_deg=2.0) for row in reversed(paper[:3])]  # other order, one fewer
    _write(studies_root / "ssl" / "results" / "quick-lab", fields, paper)
    _write(studies_root / "ssl" / "results" / "quick-lab-gevd-music", fields, other)
    text = methods_tables.block("ssl")
    row = next(line for line in text.splitlines() if line.startswith("| -5 | dnn"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2].startswith("33.3 [") and cells[3].startswith("100.0 [")  # 1 of 3 paired, 3 of 3
    assert cells[4].startswith("+66.7 [") and cells[5] == "3"


def test_enhancement_compares_the_listening_pose_and_weights_by_duration(studies_root):
    """Kills: devices mixed into the comparison, the difference unweighted or reversed, no table when the
    other folder is missing."""
    fields = [*methods_tables.KEYS["enhancement"], "si_sdr_db", "seconds"]
    base = dict(speech_doa=45.0, noise_doa=130.0, noise="drill", snr_db=0.0, masks="oracle")
    paper = [dict(base, segment=s, device=dev, si_sdr_db=10.0, seconds=sec)
             for s, sec in ((0, 1.0), (1, 3.0)) for dev in ("optim", "stat_1")]
    _write(studies_root / "enhancement" / "results" / "quick-lab", fields, paper)
    assert methods_tables.block("enhancement") is None
    other = [dict(row, si_sdr_db=(12.0 if row["segment"] == 0 else 14.0) if row["device"] == "optim" else -50.0)
             for row in paper]
    _write(studies_root / "enhancement" / "results" / "quick-lab-gev", fields, other)
    row = next(line for line in methods_tables.block("enhancement").splitlines() if line.startswith("| 0 | oracle"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[3].startswith("13.5 [") and cells[4].startswith("+3.5 [") and cells[-1] == "2"  # (2*1+4*3)/4
    assert cells[5:8] == ["–", "–", "–"]  # no transcripts in these folders


def test_enhancement_wer_is_word_weighted_and_paired(studies_root):
    """Kills: an unweighted mean of per-mixture WERs, the WER difference taken the wrong way round."""
    fields = [*methods_tables.KEYS["enhancement"], "si_sdr_db", "seconds", "wer", "words"]
    base = dict(speech_doa=45.0, noise_doa=130.0, noise="drill", snr_db=5.0, masks="dnn", device="optim",
                si_sdr_db=10.0, seconds=1.0)
    paper = [dict(base, segment=0, wer=0.5, words=10), dict(base, segment=1, wer=0.0, words=30)]
    other = [dict(paper[0], wer=0.4), dict(paper[1], wer=0.1)]
    _write(studies_root / "enhancement" / "results" / "quick-lab", fields, paper)
    _write(studies_root / "enhancement" / "results" / "quick-lab-gev", fields, other)
    row = next(line for line in methods_tables.block("enhancement").splitlines() if line.startswith("| 5 | dnn"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[5].startswith("12.5 [") and cells[6].startswith("17.5 [")  # 5/40 and (4+3)/40, not 25 and 25
    assert cells[7].startswith("+5.0 [")
