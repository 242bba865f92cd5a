"""The SSL study: the paper's grid, the table of rates within 15 degrees and the claims that follow them."""

import csv

import numpy as np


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
    # each rate with its 95 % Wilson interval: 2 of 4 -> [15.0, 85.0], 0 of 4 -> [0.0, 49.0]
    assert "| 0 | 50.0 [15.0, 85.0] % | 93.78 % | 50.0 [15.0, 85.0] % | 90.43 % | 0.0 [0.0, 49.0] % |" in text
    assert text.startswith("**Stale:** commit unknown")  # no marker in tmp_path
    assert "- not checked: results are stale" in text  # stale results: no verdicts


def test_ssl_claims_follow_the_rates():
    """Kills: oracle and DNN swapped, the SNR order reversed in the "rises" check, the paper's figure tested
    against the wrong mask kind, the whitened and plain columns swapped."""
    from studies.ssl.summary import claims

    def rows(snr, masks, within, plain_within=0):
        return [dict(snr_db=snr, masks=masks, whitened_error_deg=3.0 if k < within else 90.0,
                     plain_error_deg=3.0 if k < plain_within else 90.0) for k in range(20)]

    data = (rows(-5.0, "oracle", 18, 4) + rows(-5.0, "dnn", 8) + rows(10.0, "oracle", 20, 8)
            + rows(10.0, "dnn", 19))
    text = "\n".join(claims(data))
    assert "oracle ahead (or tied) at 2 of 2 SNRs, intervals apart at 1" in text  # 90 vs 40 apart; 100 vs 95 not
    assert "the gap is +50.0, +5.0 points at -5/10 dB (the paper's +9.6, +0.2)" in text
    assert "rises (or holds) at 1 of 1 steps with oracle masks and 1 with DNN masks" in text
    assert "the gap shrinks at 1 of 1 steps, +50.0 to +5.0 points" in text
    assert "oracle at -5, 10 dB, DNN at 10 dB of 2 SNRs" in text  # 89.45 in [69.9, 97.2]; 79.89 not in DNN's -5
    assert "against plain SRP-PHAT, oracle masks: ahead (or tied) at 2 of 2 SNRs, intervals apart at 2" in text
    assert claims(data, stale="commit unknown") == ["- not checked: results are stale (commit unknown)."]
