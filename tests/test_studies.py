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
    again.add_many([{"case": "b", "snr": 0, "value": 3.0}, {"case": "a", "snr": 0, "value": 7.0}])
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


def _write(path, fields, rows):
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    return path


def test_enhancement_overall_and_min_wer_grids_are_the_papers():
    from studies.enhancement import run as enhancement
    from studies.min_wer import run as min_wer
    from studies.overall import run as overall

    paper = enhancement.groups("paper")
    assert len(paper) * 4 * 4 == 6912 and len(set(paper)) == len(paper)  # 4 DoAs x 4 segments x 18 x 6 x 4 SNRs
    assert {g.speech_doa for g in paper} == {45.0, 135.0, 225.0, 315.0}
    assert {g.noise_doa for g in paper} == set(map(float, range(10, 360, 20)))
    quick = enhancement.groups("quick")
    assert len(quick) == 6 and {g.noise for g in quick} == set(enhancement.NOISES)
    assert {g.speech_doa for g in quick} == {45.0, 135.0, 225.0, 315.0}
    assert all(g.noise_doa in enhancement.NOISE_DOAS for g in quick)
    assert len(min_wer.GRIDS["quick"]["groups"]()) == 2
    cases = overall.cases("paper")
    assert len(cases) == 6 * 4 * 6 * 4 and len(set(cases)) == len(cases)
    assert {(c[1], c[2]) for c in overall.cases("quick")} == set(overall.PAIRS)
    assert len(overall.cases("quick")) == 24 and {c[5] for c in overall.cases("quick")} == {-5.0, 0.0, 5.0, 10.0}
    wer = enhancement.groups("wer")
    assert len(wer) == 24 and len({g.segments for g in wer}) == 24  # one segment each, none shared
    assert not {s for g in wer for s in g.segments} & {s for g in paper for s in g.segments}
    for k in (6, 12, 18, 24):  # every prefix of 6k groups holds each noise type k / 6 times
        assert sorted(g.noise for g in wer[:k]) == sorted(enhancement.NOISES * (k // 6))
    assert {(g.speech_doa, g.noise) for g in wer} == {(s, n) for s in enhancement.SPEECH_DOAS
                                                      for n in enhancement.NOISES}
    assert {g.noise_doa for g in wer} == set(enhancement.NOISE_DOAS)
    with pytest.raises(ValueError, match="one of .*'wer'"):
        enhancement.groups("full")


def test_enhancement_intervals_are_stratified_by_noise_type_when_each_type_repeats():
    """Kills: strata ignored in a stratified cell (the types' spread counted), strata used where each type occurs
    once (a zero-width interval for the quick grid)."""
    from studies.enhancement.summary import interval, noise_strata

    def row(noise, wer, segment):
        return dict(noise=noise, wer=wer, words=10.0, seconds=1.0, si_sdr_db=wer * 10, segment=segment)

    twice = [row("drill", 0.1, 0), row("drill", 0.1, 1), row("engine", 0.5, 2), row("engine", 0.5, 3)]
    assert noise_strata(twice) == ["drill", "drill", "engine", "engine"]
    assert interval(twice, "wer") == pytest.approx((30.0, 30.0, 30.0))  # within-type constant: no sampling error
    once = [row("drill", 0.1, 0), row("engine", 0.5, 1)]
    assert noise_strata(once) is None
    mean, lo, hi = interval(once, "wer")
    assert (mean, lo, hi) == pytest.approx((30.0, 10.0, 50.0))


class _Renderer:
    """A stand-in with the `Renderer` interface: three-channel images, speech 600 samples padded to 1000."""

    n = 1000

    def __init__(self):
        rng = np.random.default_rng(0)
        self.speech = {0: (np.ones(600, np.float32), "one two three")}
        pad = np.zeros((4, 400), np.float32)
        self._speech = {d: np.concatenate([rng.standard_normal((4, 600)).astype(np.float32), pad], 1)
                        for d in ("optim", "stat_1", "stat_2", "stat_3", "stat_4", "shotgun")}
        self._noise = {d: rng.standard_normal((4, 1000)).astype(np.float32) for d in self._speech}

    def speech_images(self, speech_doa, segment):
        return self._speech

    def noise_images(self, speech_doa, noise_doa, noise):
        return self._noise

    def record(self, device, speech_doa, speech, noise, key):  # ideal hardware: the images themselves
        return speech, noise


def test_mixtures_follow_the_papers_rule_and_are_silent_past_the_segment():
    from studies.enhancement import run as enhancement

    group = enhancement.Group(45.0, 130.0, "drill", (0,), (-5.0, 10.0))
    mixtures = enhancement.mixtures(_Renderer(), group, group.segments, group.snrs)
    assert len(mixtures) == 2 * 6
    for m in mixtures:
        assert m.length == 600 and not np.any(m.noise[:, 600:]) and not np.any(m.speech[:, 600:])
        optim = next(o for o in mixtures if o.device == "optim" and o.snr_db == m.snr_db)
        snr = 10 * np.log10(np.sum(optim.speech[:4] ** 2) / np.sum(optim.noise[:4] ** 2))
        assert snr == pytest.approx(m.snr_db, abs=1e-3)  # set on Optim.'s sub-array A ...
        gain = m.noise[0, 0] / _Renderer()._noise[m.device][0, 0]
        assert gain == pytest.approx(optim.noise[0, 0] / _Renderer()._noise["optim"][0, 0], rel=1e-5)  # ... for all


def test_enhancement_summary_recomputes_weighted_means_and_claims(tmp_path):
    from studies.enhancement import run as enhancement
    from studies.enhancement.summary import summarise as enhancement_summary

    rows = []
    for segment, seconds, words in ((0, 2.0, 4), (1, 6.0, 12)):
        for snr in (-5.0, 0.0, 5.0, 10.0):
            for device in enhancement.DEVICES:
                for masks in (("none",) if device == "shotgun" else ("oracle", "dnn")):
                    si = (12.0 if device == "optim" else 8.0) + (2.0 if segment else 0.0)
                    rows.append(dict(speech_doa=45.0, segment=segment, noise_doa=130.0, noise="drill", snr_db=snr,
                                     device=device, masks=masks, reference=16, si_sdr_db=si, si_sdr_filtered_db=si + 9,
                                     input_si_sdr_db=0.0, wer=0.0 if segment else 0.5, words=words,
                                     seconds=seconds, text="x"))
    path = _write(tmp_path / "results.csv", enhancement.FIELDS, rows)
    text = enhancement_summary(path, tmp_path, allow_stale=True)
    # (12 * 2 + 14 * 6) / 8, duration-weighted; two mixtures: the bootstrap's extremes are 12 and 14
    assert "| oracle | -5 | 13.5 [12.0, 14.0] (19.3) | 9.5 [8.0, 10.0] (16.6) |" in text
    assert "| dnn | 0 | 12.5 [0.0, 50.0] (10.5) |" in text  # WER (0.5 * 4 + 0 * 12) / 16 words, in %
    assert "16 to 16 words per cell (min and max over the cells); 0 rows without a WER skipped" in text
    assert "SI-SDR, oracle masks: Optim. best (or tied) at 4 of 4 SNRs" in text
    assert "intervals overlap at 0 of 4 (apart, apart, apart, apart) SNRs" in text  # 13.5 [12, 14] vs 9.5 [8, 10]
    assert text.startswith("**Stale:** commit unknown")
    stale = enhancement_summary(path, tmp_path)  # stale results: no verdicts
    assert "Optim. best" not in stale and "- not checked: results are stale (commit unknown" in stale
    assert (tmp_path / "metrics_vs_snr.png").stat().st_size > 10_000


def test_min_wer_summary_takes_the_minimum_over_the_references(tmp_path):
    from studies.min_wer import run as min_wer
    from studies.min_wer.summary import summarise as min_wer_summary

    rows = []
    for device in ("optim", "stat_1", "stat_2", "stat_3", "stat_4"):
        for snr in (-5.0, 0.0, 5.0, 10.0):
            for r in range(1, 17):
                wer = 0.1 if r == 3 else (0.3 if r == 16 else 0.5)
                wer = wer / 2 if device == "optim" else wer
                rows.append(dict(speech_doa=45.0, segment=0, noise_doa=130.0, noise="drill", snr_db=snr,
                                 device=device, masks="dnn", reference=r, si_sdr_db=5.0, si_sdr_filtered_db=9.0,
                                 estimated_pick=int(r == 7), wer=wer, words=10, seconds=3.0, text="x"))
    text = min_wer_summary(_write(tmp_path / "results.csv", min_wer.FIELDS, rows), tmp_path, allow_stale=True)
    assert "| dnn | -5 | 5.0 [5.0, 5.0] (13.2) | 10.0 [10.0, 10.0] (25.6) |" in text
    # mic 16, the estimated pick (7), the best; mic 16 best in 0 of 1 mixture: Wilson [0, 79] %
    assert "| Optim. | -5 | 15.0 [15.0, 15.0] % | 25.0 [25.0, 25.0] % | 5.0 [5.0, 5.0] % | 0 [0, 79] % |" in text
    assert "10 to 10 words per cell" in text
    assert "Optim.'s minimum WER is the lowest (or tied) at 4 of 4 SNRs (Optim. vs the best static array: 5.0 vs 10.0 %" in text


def test_overall_summary_counts_runs_and_improvements(tmp_path):
    from studies.overall import run as overall
    from studies.overall.summary import summarise as overall_summary

    rows = [dict(case=c, speech_doa=s, noise_doa=d, noise="drill", segment=0, snr_db=snr, status="ok",
                 doa_estimate_deg=s + 3, doa_error_deg=3.0 if c != 2 else 40.0, face_error_m=0.01,
                 distance_to_face_m=0.8, input_si_sdr_db=snr, output_si_sdr_db=snr + 6, oracle_output_si_sdr_db=snr + 8,
                 start_si_sdr_db=snr - 3, input_wer=0.4, output_wer=0.1, words=10, seconds=5.0, seconds_run=12.0,
                 input_text="a", output_text="b")
            for c, (s, d) in enumerate(overall.PAIRS, 1) for snr in (-5.0, 0.0, 5.0, 10.0)]
    text = overall_summary(_write(tmp_path / "results.csv", overall.FIELDS, rows), tmp_path)
    assert ("| -5 | 6 | 100 [61, 100] % | 83 [44, 97] % | 1.0 [1.0, 1.0] cm | -5.0 [-5.0, -5.0] | 1.0 [1.0, 1.0] "
            "(+6.0 [+6.0, +6.0]) | 3.0 [3.0, 3.0] | 40.0 [40.0, 40.0] | 10.0 [10.0, 10.0] | 0 [0, 39] % |") in text
    assert "60 to 60 words per line" in text
    assert (tmp_path / "improvement.png").stat().st_size > 10_000
    assert "- not checked: results are stale" in text


def test_overall_claims_follow_the_runs():
    """Kills: the WER improvement's sign flipped, runs made worse counted as better, a failed run counted ok."""
    from studies.overall.summary import claims

    def run(snr, wer_in, wer_out, status="ok", si_in=0.0, si_out=3.0):
        return dict(snr_db=snr, input_wer=wer_in, output_wer=wer_out, words=10.0, status=status, doa_error_deg=3.0,
                    input_si_sdr_db=si_in, output_si_sdr_db=si_out, seconds=1.0)

    rows = [run(-5.0, 0.6, 0.2), run(-5.0, 0.5, 0.3), run(10.0, 0.1, 0.2, status="no_face"), run(10.0, 0.1, 0.1)]
    text = "\n".join(claims(rows))
    assert "-5 dB: +30.0 [+20.0, +40.0] (55.0 [50.0, 60.0] -> 25.0 [20.0, 30.0])" in text
    assert "10 dB: -5.0 [-10.0, +0.0]" in text and "above zero at 1 of 2 SNRs" in text
    assert "above the input's in 25 [5, 70] % of 4 runs" in text
    assert "75 [30, 95] % of the 4 runs ended ok (statuses: no_face 1, ok 3)" in text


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


def test_realism_claim_refuses_a_folder_of_the_other_preset(tmp_path):
    import json

    from studies import _realism
    from studies.min_wer import run as min_wer
    from studies.overall import run as overall
    from studies.reference_selection import run as ref_study

    assert _realism.results_dir(tmp_path, "quick", "ideal") == tmp_path / "results" / "quick"
    assert _realism.results_dir(tmp_path, "quick", "lab") == tmp_path / "results" / "quick-lab"
    assert ref_study.results_dir("ideal").name == "results" and ref_study.results_dir("lab").name == "results-lab"
    lab = _realism.claim(tmp_path, "lab")
    assert not lab.ideal and json.loads((tmp_path / _realism.MARKER).read_text())["preset"] == "lab"
    assert _realism.claim(tmp_path, "lab") == lab  # the same preset resumes
    with pytest.raises(ValueError, match="realism 'lab'"):
        _realism.claim(tmp_path, "ideal")
    # each study claims its folder before any work: a lab folder is refused under ideal (and vice versa)
    for start in (lambda: min_wer.run("quick", tmp_path, realism="ideal"),
                  lambda: overall.run("quick", tmp_path, realism="ideal"),
                  lambda: ref_study.run(tmp_path, realism="ideal")):
        with pytest.raises(ValueError, match="realism 'lab'"):
            start()
    assert not (tmp_path / "results.csv").exists()


def test_methods_claim_keeps_each_beamformer_and_localiser_in_its_own_folder(tmp_path):
    from studies import _realism
    from studies.enhancement import run as enhancement
    from studies.ssl import run as ssl

    assert _realism.method_suffix("mvdr", "mvdr") == "" and _realism.method_suffix("gev", "mvdr") == "-gev"
    fresh = tmp_path / "gev"
    _realism.claim_methods(fresh, {"beamformer": "gev"}, {"beamformer": "mvdr"})
    (fresh / "results.csv").write_text("x\n")
    _realism.claim_methods(fresh, {"beamformer": "gev"}, {"beamformer": "mvdr"})  # the same methods resume
    with pytest.raises(ValueError, match=r"made with \{'beamformer': 'gev'\}; asked for \{'beamformer': 'mwf'\}"):
        _realism.claim_methods(fresh, {"beamformer": "mwf"}, {"beamformer": "mvdr"})
    old = tmp_path / "paper_methods"  # results from before the marker existed are the paper's
    _realism.claim(old, "lab")
    (old / "results.csv").write_text("x\n")
    with pytest.raises(ValueError, match="made with {'localiser': 'whitened-srp-phat'}"):
        _realism.claim_methods(old, {"localiser": "gevd-music"}, {"localiser": "whitened-srp-phat"})
    assert _realism.methods_of(old, {"localiser": "whitened-srp-phat"}) == {"localiser": "whitened-srp-phat"}
    # both studies claim before any work
    with pytest.raises(ValueError, match="asked for {'beamformer': 'gev'}"):
        enhancement.run("quick", old, realism="lab", beamformer="gev")
    with pytest.raises(ValueError, match="asked for {'localiser': 'gevd-music'}"):
        ssl.run("quick", old, realism="lab", localiser="gevd-music")
