"""The reference-selection study: each strategy scored at its pick."""

import numpy as np

from tests.study_helpers import write_csv as _write


def test_reference_selection_summary_scores_each_strategy_at_its_pick(tmp_path):
    from studies.reference_selection import run as ref_study
    from studies.reference_selection.summary import strategy_scores, summarise as ref_summary

    scores = np.arange(16.0)  # mic r scores r dB: mic 16 is the best
    rows = [dict(geometry=f"g{k}", snr_db=0.0, distance=1.0, noise="drill", seconds=seconds, pick_snr=3, pick_sdr=15,
                 best=16, si_sdr_by_reference_db=" ".join(f"{v + k:.4f}" for v in scores))
            for k, seconds in enumerate((1.0, 3.0))]
    got = strategy_scores([{k: str(v) for k, v in r.items()} for r in rows])
    np.testing.assert_allclose(got["pick_snr"], [2.0, 3.0])  # 1-based picks: mic 3 scores 2 dB (+k)
    np.testing.assert_allclose(got["fixed"], got["best"])
    np.testing.assert_allclose(got["pick_sdr"], [14.0, 15.0])
    text = ref_summary(_write(tmp_path / "results.csv", ref_study.FIELDS, rows), tmp_path)
    assert "| estimated output SNR (Erdogan) | 2.75 [2.00, 3.00] |" in text  # (2 * 1 + 3 * 3) / 4, duration-weighted
    assert "| fixed mic 16 (the paper) | -1.00 [-1.00, -1.00] |" in text and "mic 16 in 100 %" in text
    assert (tmp_path / "si_sdr_vs_snr.png").stat().st_size > 5_000
