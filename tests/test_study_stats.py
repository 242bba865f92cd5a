"""The study tables' intervals (`studies.stats`) against independent references. Each test names the bug
(mutant) it is there to catch."""

import math

import numpy as np
import pytest

from studies.stats import bootstrap_mean, bootstrap_ratio, format_interval, overlap, wilson

Z95 = 1.959963984540054  # the standard normal's 97.5th percentile


# --- bootstrap_mean ------------------------------------------------------------------------------------------


def test_bootstrap_mean_is_the_normal_interval_for_many_samples():
    """Kills: the interval of the values instead of their mean (no 1/sqrt(n)), a 90 % instead of a 95 % level
    (half-width 16 % short), the bootstrap's average reported instead of the sample mean."""
    x = np.random.default_rng(7).normal(3.0, 2.0, 400)
    mean, lo, hi = bootstrap_mean(x)
    assert mean == pytest.approx(x.mean(), rel=1e-12, abs=1e-12)
    assert lo < mean < hi
    half = Z95 * x.std(ddof=1) / np.sqrt(x.size)  # the central limit theorem's 95 % half-width
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.15)
    assert (lo + hi) / 2 == pytest.approx(mean, abs=0.25 * half)


def test_bootstrap_mean_weights_nans_level_and_seed():
    """Kills: weights ignored, NaNs kept (a NaN mean) or counted as zeros, `level` ignored, the seed ignored."""
    rng = np.random.default_rng(1)
    x, w = rng.normal(0, 1, 50), rng.uniform(0.5, 3.0, 50)
    assert bootstrap_mean(x, weights=w)[0] == pytest.approx(np.sum(w * x) / np.sum(w))
    assert bootstrap_mean(x, weights=np.full(50, 2.5)) == pytest.approx(bootstrap_mean(x))  # same draws
    with_nan = np.concatenate([x, [np.nan, np.nan]])
    assert bootstrap_mean(with_nan, seed=3) == bootstrap_mean(x, seed=3)
    assert all(math.isnan(v) for v in bootstrap_mean([]))
    assert all(math.isnan(v) for v in bootstrap_mean([np.nan, np.nan]))
    wide, narrow = bootstrap_mean(x), bootstrap_mean(x, level=0.5)
    assert narrow[2] - narrow[1] < 0.6 * (wide[2] - wide[1])  # 0.674 / 1.96 = 0.34 for a normal mean
    assert bootstrap_mean(x, seed=5) == bootstrap_mean(x, seed=5)  # reproducible
    assert bootstrap_mean(x, seed=5)[1:] != bootstrap_mean(x, seed=6)[1:]
    assert bootstrap_mean([4.0]) == (4.0, 4.0, 4.0)
    with pytest.raises(ValueError, match="same shape"):
        bootstrap_mean([1.0, 2.0], weights=[1.0])


def test_stratified_bootstrap_keeps_each_strata_share_and_matches_the_stratified_variance():
    """Kills: `strata` ignored (the between-strata spread counted: a wide interval where within-stratum values
    are constant), a stratum resampled at the wrong size (n instead of its n_h), labels misaligned with values
    after the NaN drop, a label array of the wrong length accepted."""
    constant = np.repeat([0.0, 10.0, 20.0], 30)
    labels = np.repeat(["a", "b", "c"], 30)
    assert bootstrap_mean(constant, strata=labels) == pytest.approx((10.0, 10.0, 10.0))
    assert bootstrap_mean(constant)[2] - bootstrap_mean(constant)[1] > 2.0  # unstratified: the strata's spread
    rng = np.random.default_rng(4)
    sizes, sds = (200, 100, 300), (1.0, 3.0, 0.5)
    x = np.concatenate([rng.normal(10 * h, sd, n) for h, (n, sd) in enumerate(zip(sizes, sds))])
    strata = np.repeat([0, 1, 2], sizes)
    n = x.size
    variance = sum((n_h / n) ** 2 * np.var(x[strata == h], ddof=1) / n_h for h, n_h in enumerate(sizes))
    mean, lo, hi = bootstrap_mean(x, strata=strata, num=4000)
    assert mean == pytest.approx(x.mean())
    assert (hi - lo) / 2 == pytest.approx(Z95 * np.sqrt(variance), rel=0.15)
    with_nan = np.concatenate([[np.nan], x])
    assert bootstrap_mean(with_nan, strata=np.concatenate([[2], strata]), seed=1) == \
        bootstrap_mean(x, strata=strata, seed=1)
    errors, words = _segments(60)
    groups = np.arange(60) % 3
    ratio = bootstrap_ratio(errors, words, strata=groups)
    assert ratio[0] == pytest.approx(errors.sum() / words.sum()) and ratio[1] < ratio[0] < ratio[2]
    with pytest.raises(ValueError, match="one label per value"):
        bootstrap_ratio(errors, words, strata=groups[:-1])


# --- bootstrap_ratio -----------------------------------------------------------------------------------------


def _segments(n, seed=2):
    rng = np.random.default_rng(seed)
    words = rng.integers(5, 40, n).astype(float)
    wer = np.clip(rng.gamma(2.0, 0.08, n), 0, 1)
    return wer * words, words


def test_bootstrap_ratio_is_the_corpus_wer_and_shrinks_as_one_over_sqrt_n():
    """Kills: the mean of the per-segment WERs (segments unweighted by words), an interval that does not
    shrink with the data (a fixed width, or the per-segment spread without 1/sqrt(n))."""
    errors, words = _segments(100)
    ratio, lo, hi = bootstrap_ratio(errors, words)
    assert ratio == pytest.approx(errors.sum() / words.sum(), rel=1e-12)
    assert ratio != pytest.approx(np.mean(errors / words), rel=1e-3)  # the unweighted mean differs here
    assert lo < ratio < hi
    big = bootstrap_ratio(np.tile(errors, 4), np.tile(words, 4))
    assert big[0] == pytest.approx(ratio, rel=1e-12)
    assert 0.4 <= (big[2] - big[1]) / (hi - lo) <= 0.6  # 4x the segments: half the width


def test_bootstrap_ratio_resamples_whole_segments():
    """Kills: errors and words resampled independently (the cluster broken). With the same WER in every
    segment each resample of whole segments gives that WER exactly, whatever the words."""
    words = np.array([3.0, 10.0, 25.0, 7.0, 40.0, 12.0])
    ratio, lo, hi = bootstrap_ratio(0.25 * words, words)
    assert ratio == pytest.approx(0.25) and lo == pytest.approx(0.25) and hi == pytest.approx(0.25)


def test_bootstrap_ratio_drops_nan_rows_and_is_reproducible():
    """Kills: a NaN WER kept (NaN everywhere) or its words still counted, the seed ignored."""
    errors, words = _segments(30)
    e, w = np.append(errors, [np.nan, 3.0]), np.append(words, [50.0, np.nan])
    assert bootstrap_ratio(e, w) == bootstrap_ratio(errors, words)
    assert bootstrap_ratio(errors, words, seed=4) == bootstrap_ratio(errors, words, seed=4)
    assert bootstrap_ratio(errors, words, seed=4)[1:] != bootstrap_ratio(errors, words, seed=9)[1:]
    assert all(math.isnan(v) for v in bootstrap_ratio([], []))
    assert all(math.isnan(v) for v in bootstrap_ratio([0.0], [0.0]))  # no words


# --- wilson --------------------------------------------------------------------------------------------------


def _wilson_reference(k, n, z=Z95):
    """The closed form (Wilson 1927), written out independently of `studies.stats`."""
    p = k / n
    centre = (2 * k + z**2) / (2 * (n + z**2))
    half = z * math.sqrt(n * p * (1 - p) + z**2 / 4) / (n + z**2)
    return centre - half, centre + half


@pytest.mark.parametrize("k, n", [(0, 4), (2, 4), (4, 4), (53, 54), (49, 54), (1, 1), (0, 1), (300, 1000)])
def test_wilson_matches_the_closed_form(k, n):
    """Kills: the Wald interval p ± z sqrt(p(1-p)/n) (zero width at 0 and n of n), the wrong z, the centre
    taken as p."""
    p, lo, hi = wilson(k, n)
    ref_lo, ref_hi = _wilson_reference(k, n)
    assert p == pytest.approx(k / n)
    assert lo == pytest.approx(max(ref_lo, 0.0), abs=1e-12) and hi == pytest.approx(min(ref_hi, 1.0), abs=1e-12)
    assert 0.0 <= lo <= p <= hi <= 1.0 and hi > lo


def test_wilson_agrees_with_scipy_and_names_bad_input():
    """Kills: a level other than the one asked for (checked at 90 % as well)."""
    stats = pytest.importorskip("scipy.stats")
    for k, n in ((0, 10), (3, 10), (17, 54), (54, 54), (812, 1944)):
        for level in (0.95, 0.9):
            ci = stats.binomtest(k, n).proportion_ci(confidence_level=level, method="wilson")
            _, lo, hi = wilson(k, n, level=level)
            assert (lo, hi) == pytest.approx((ci.low, ci.high), abs=1e-9)
    assert all(math.isnan(v) for v in wilson(0, 0))
    with pytest.raises(ValueError, match="successes"):
        wilson(5, 4)


# --- format_interval and overlap -----------------------------------------------------------------------------


def test_format_interval():
    """Kills: digits ignored, the bounds swapped, NaN printed as "nan"."""
    assert format_interval(12.34, 11.81, 12.93) == "12.3 [11.8, 12.9]"
    assert format_interval(12.34, 11.81, 12.93, digits=2) == "12.34 [11.81, 12.93]"
    assert format_interval(1.25, -0.5, 2.0, signed=True) == "+1.2 [-0.5, +2.0]"
    assert format_interval(float("nan"), float("nan"), float("nan")) == "–"
    assert format_interval(3.0, float("nan"), float("nan")) == "3.0"
    assert overlap((1, 0, 2), (3, 1.5, 4)) and not overlap((1, 0, 2), (3, 2.5, 4))
    assert not overlap((3, 2.5, 4), (1, 0, 2))
