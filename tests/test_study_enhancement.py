"""The enhancement study and the two built on its mixtures (min WER, overall): grids, mixtures, summaries and
claims."""

import numpy as np
import pytest

from tests.study_helpers import write_csv as _write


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

