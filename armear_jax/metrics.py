"""Evaluation metrics: SI-SDR (JAX) and WER (jiwer, host-side), with the paper's averaging.

SI-SDR follows Le Roux et al., "SDR - half-baked or well done?", ICASSP 2019, against the
clean speech image at the reference mic. WER lower-cases and strips punctuation, then
clips each segment at 100 % as the paper does; averages weight SI-SDR by duration and WER by
reference word count.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import _checks
from armear_jax.numerics import abs_sq, safe_divide

__all__ = [
    "si_sdr",
    "si_sdr_improvement",
    "normalise_text",
    "word_error_rate",
    "weighted_mean",
]


def si_sdr(estimate: jax.Array, reference: jax.Array) -> jax.Array:
    """Scale-invariant SDR in dB of one signal ``[N]`` against its reference ``[N]``.

    Both are made zero-mean; ``α = <ŝ, s> / ||s||²``, ``SI-SDR = 10 log10(||α s||² / ||α s - ŝ||²)``.
    Finite for silent inputs (a floor on both energies). Batch with `jax.vmap`.
    """
    _checks.check_rank(estimate, 1, "estimate", "[N]")
    _checks.check_same_shape(estimate, reference, "estimate", "reference")
    estimate = estimate - jnp.mean(estimate)
    reference = reference - jnp.mean(reference)
    scale = safe_divide(jnp.sum(estimate * reference), jnp.sum(abs_sq(reference)))
    target = scale * reference
    floor = jnp.finfo(estimate.dtype).tiny * 1e6
    return 10.0 * (jnp.log10(jnp.sum(abs_sq(target)) + floor) - jnp.log10(jnp.sum(abs_sq(target - estimate)) + floor))


def si_sdr_improvement(estimate: jax.Array, mixture: jax.Array, reference: jax.Array) -> jax.Array:
    """``SI-SDR(estimate) - SI-SDR(mixture)`` in dB, all ``[N]`` at the reference mic."""
    return si_sdr(estimate, reference) - si_sdr(mixture, reference)


_PUNCTUATION = re.compile(r"[^\w\s']|(?<!\w)'|'(?!\w)")


def normalise_text(text: str) -> str:
    """Lower-case, strip punctuation (keeping in-word apostrophes) and collapse spaces."""
    return " ".join(_PUNCTUATION.sub(" ", text.lower()).split())


def word_error_rate(references: Sequence[str] | str, hypotheses: Sequence[str] | str) -> tuple[np.ndarray, float]:
    """Per-segment WER clipped at 1 and their word-count-weighted mean.

    Args:
      references: transcripts (one string or a sequence).
      hypotheses: ASR outputs, same length.

    Returns:
      ``(per_segment [S] in [0, 1], weighted mean)``.

    Raises:
      ValueError: different numbers of segments, or a reference with no words.
    """
    import jiwer

    references = [references] if isinstance(references, str) else list(references)
    hypotheses = [hypotheses] if isinstance(hypotheses, str) else list(hypotheses)
    if len(references) != len(hypotheses):
        raise ValueError(f"got {len(references)} references but {len(hypotheses)} hypotheses; expected equal counts.")
    refs = [normalise_text(r) for r in references]
    hyps = [normalise_text(h) for h in hypotheses]
    empty = [i for i, r in enumerate(refs) if not r]
    if empty:
        raise ValueError(f"reference segments {empty} have no words after normalisation; WER is undefined there.")
    per_segment = np.array([min(jiwer.wer(r, h), 1.0) for r, h in zip(refs, hyps, strict=True)])
    words = np.array([len(r.split()) for r in refs], float)
    return per_segment, float(weighted_mean(per_segment, words))


def weighted_mean(values, weights) -> float:
    """``Σ w v / Σ w`` (SI-SDR by duration, WER by word count); refuses non-positive total weight."""
    values, weights = np.asarray(values, float), np.asarray(weights, float)
    if values.shape != weights.shape:
        raise ValueError(f"values {values.shape} and weights {weights.shape} must have the same shape.")
    if np.any(weights < 0) or weights.sum() <= 0:
        raise ValueError("weights must be non-negative with a positive sum.")
    return float(np.sum(values * weights) / np.sum(weights))
