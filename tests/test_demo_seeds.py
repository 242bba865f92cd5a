"""The demo-over-seeds table (`studies.demo_seeds`) on made-up rows."""

from studies.demo_seeds.__main__ import _seeds, summarise


def test_seed_lists_and_the_success_count_per_mask_kind():
    """Kills: a range that drops its last seed, successes counted over both mask kinds, a failed run's
    missing face error printed as 0."""
    assert _seeds("0-2,5") == [0, 1, 2, 5] and _seeds("7") == [7]
    row = dict(seed=0, masks="dnn", status="ok", ssl_error_deg="2.0", face_error_cm="1.1", mic16_start_db="1.0",
               mvdr_start_db="5.0", mvdr_final_db="11.0", enhanced_at="listening", commit="abc")
    rows = [row, dict(row, seed=1, status="no_face", face_error_cm="", mvdr_final_db="5.0", enhanced_at="start"),
            dict(row, masks="oracle")]
    text = summarise(rows, "lab")
    assert "| dnn | 1 of 2: 50.0 [" in text and "| oracle | 1 of 1: 100.0 [" in text
    assert "| 1 | dnn | no_face | 2.0 | – | 1.0 | 5.0 | 5.0 | start | `abc` |" in text
    assert "median 10.0 dB over 3 runs" in text
