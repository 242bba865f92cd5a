"""95 % intervals for the study tables: pure NumPy, seeded, NaN-safe.

- `bootstrap_mean`: percentile bootstrap of a (optionally weighted) mean over independent items (mixtures).
- `bootstrap_ratio`: cluster bootstrap of ``Σ errors / Σ words`` (WER): whole segments are resampled, so the
  words of one segment stay together.
- Both take `strata` (a label per item): a stratified design (say, equal segments per noise type) is resampled
  within each stratum, so the interval holds the sampling error of the design that ran, not the spread between
  strata that the design fixed.
- `wilson`: the Wilson score interval of a binomial proportion (ER₁₅, success rates).
- `format_interval`: ``"12.3 [11.8, 12.9]"``, or ``"–"`` for a missing value.

Every function returns ``(estimate, low, high)`` with the estimate computed on all the data (not the bootstrap
average) and NaNs for an empty input. The bootstraps draw their resamples from ``np.random.default_rng(seed)``,
so a table is the same every time it is made.
"""

from __future__ import annotations

from statistics import NormalDist

import numpy as np

NAN3 = (float("nan"),) * 3
_CHUNK = 2_000_000  # indices drawn at once (memory bound: 16 MB of int64)


def _resampled_sums(numerators: np.ndarray, denominators: np.ndarray, num: int,
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``num`` bootstrap replicates of ``(Σ numerators, Σ denominators)`` over rows drawn with replacement."""
    n = numerators.size
    top, bottom = np.empty(num), np.empty(num)
    step = max(1, _CHUNK // n)
    for start in range(0, num, step):
        idx = rng.integers(0, n, size=(min(step, num - start), n))
        top[start:start + idx.shape[0]] = numerators[idx].sum(1)
        bottom[start:start + idx.shape[0]] = denominators[idx].sum(1)
    return top, bottom


def _resampled_ratio(numerators: np.ndarray, denominators: np.ndarray, num: int, seed: int,
                     strata: np.ndarray | None = None) -> np.ndarray:
    """``num`` bootstrap replicates of ``Σ numerators / Σ denominators`` over rows drawn with replacement; with
    `strata` (one label per row), each stratum's rows are drawn within it, as many as it has (a stratified
    bootstrap: the design's fixed share of each stratum is kept)."""
    rng = np.random.default_rng(seed)
    labels = np.zeros(numerators.size, int) if strata is None else strata
    top, bottom = np.zeros(num), np.zeros(num)
    for label in np.unique(labels):
        t, b = _resampled_sums(numerators[labels == label], denominators[labels == label], num, rng)
        top, bottom = top + t, bottom + b
    with np.errstate(invalid="ignore", divide="ignore"):
        return top / bottom


def _strata(strata, n: int) -> np.ndarray | None:
    if strata is None:
        return None
    labels = np.asarray(strata).ravel()
    if labels.shape != (n,):
        raise ValueError(f"`strata` needs one label per value: got {labels.shape[0]} labels for {n} values.")
    return np.unique(labels, return_inverse=True)[1]


def _percentiles(replicates: np.ndarray, level: float) -> tuple[float, float]:
    replicates = replicates[np.isfinite(replicates)]
    if not replicates.size:
        return float("nan"), float("nan")
    lo, hi = np.quantile(replicates, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def bootstrap_mean(values, num: int = 2000, seed: int = 0, level: float = 0.95,
                   weights=None, strata=None) -> tuple[float, float, float]:
    """``(mean, low, high)``: the mean of `values` and its percentile-bootstrap `level` interval, from `num`
    resamples of the values with replacement. NaN values (and their weights) are dropped; nothing left gives
    three NaNs. With `weights` (e.g. durations) the statistic is ``Σ w v / Σ w``, resampled in (v, w) pairs.
    With `strata` (a label per value: a stratified design's cells) the resamples draw within each stratum."""
    values = np.asarray(values, float).ravel()
    weights = np.ones_like(values) if weights is None else np.asarray(weights, float).ravel()
    if weights.shape != values.shape:
        raise ValueError(f"values {values.shape} and weights {weights.shape} must have the same shape.")
    labels = _strata(strata, values.size)
    keep = np.isfinite(values) & np.isfinite(weights)
    values, weights = values[keep], weights[keep]
    labels = None if labels is None else labels[keep]
    if not values.size or weights.sum() <= 0:
        return NAN3
    estimate = float(np.sum(values * weights) / np.sum(weights))
    return (estimate, *_percentiles(_resampled_ratio(values * weights, weights, num, seed, labels), level))


def bootstrap_ratio(errors, words, num: int = 2000, seed: int = 0, level: float = 0.95,
                    strata=None) -> tuple[float, float, float]:
    """``(ratio, low, high)``: ``Σ errors / Σ words`` (a corpus WER, with ``errors = wer * words`` per
    segment) and its cluster-bootstrap `level` interval: each of the `num` resamples draws whole segments (rows)
    with replacement (within each stratum, given `strata`). Rows with a NaN in either column are dropped; none
    left, or no words, gives three NaNs."""
    errors, words = np.asarray(errors, float).ravel(), np.asarray(words, float).ravel()
    if errors.shape != words.shape:
        raise ValueError(f"errors {errors.shape} and words {words.shape} must have the same shape.")
    labels = _strata(strata, errors.size)
    keep = np.isfinite(errors) & np.isfinite(words)
    errors, words = errors[keep], words[keep]
    labels = None if labels is None else labels[keep]
    if not errors.size or words.sum() <= 0:
        return NAN3
    return (float(errors.sum() / words.sum()),
            *_percentiles(_resampled_ratio(errors, words, num, seed, labels), level))


def wilson(successes, n, level: float = 0.95) -> tuple[float, float, float]:
    """``(p, low, high)``: the proportion ``successes / n`` and its Wilson score `level` interval (as
    fractions; the call sites multiply by 100). ``n == 0`` gives three NaNs."""
    k, n = float(successes), float(n)
    if n <= 0:
        return NAN3
    if not 0 <= k <= n:
        raise ValueError(f"need 0 <= successes <= n, got {successes} of {n}.")
    z = NormalDist().inv_cdf((1 + level) / 2)
    p = k / n
    denominator = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z / denominator * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # the interval always holds p; min / max only undo rounding (k = 0 or n)
    return p, float(max(0.0, min(p, centre - half))), float(min(1.0, max(p, centre + half)))


def format_interval(mean: float, lo: float, hi: float, digits: int = 1, signed: bool = False) -> str:
    """``"12.3 [11.8, 12.9]"`` (``"+1.2 [+0.4, +2.0]"`` when `signed`); ``"–"`` when `mean` is NaN, and the
    bare value when only the interval is missing."""
    if mean is None or np.isnan(mean):
        return "–"
    f = f"{{:{'+' if signed else ''}.{digits}f}}".format
    if lo is None or hi is None or np.isnan(lo) or np.isnan(hi):
        return f(mean)
    return f"{f(mean)} [{f(lo)}, {f(hi)}]"


def overlap(a: tuple[float, float, float], b: tuple[float, float, float]) -> bool:
    """Whether the intervals of two ``(estimate, low, high)`` overlap (apart intervals: a difference at least at
    the intervals' level; overlapping ones do not show there is none)."""
    return not (a[1] > b[2] or b[1] > a[2])


def scale(interval: tuple[float, float, float], factor: float) -> tuple[float, float, float]:
    """``(estimate, low, high)`` times `factor` (fractions to percent)."""
    return tuple(float(v) * factor for v in interval)
