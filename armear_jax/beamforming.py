"""Mask-based beamformers from the speech and noise SCMs: the paper's Souden MVDR, GEV-BAN and the MWF.

One interface: a beamformer maps ``Φ_XX, Φ_BB [F, C, C]`` to weights for every reference ``[R, F, C]``
(R = C; `BEAMFORMERS`, by name); `beamformer_weights` takes one reference's ``[F, C]``. Output
``Z(t, f) = w(f)^H Y(t, f)`` (`apply_weights`).

- ``"mvdr"`` (the paper): ``w = Φ_BB^-1 Φ_XX u / tr(Φ_BB^-1 Φ_XX)``, u the one-hot reference (mic 16,
  index 15, by default). Distortionless at the reference for a rank-1 Φ_XX.
- ``"gev"``: the principal generalised eigenvector of ``(Φ_XX, Φ_BB)``, the filter of maximum output SNR
  (Warsitz and Haeb-Umbach 2007), scaled by blind analytic normalisation
  ``g = sqrt(wᴴ Φ_BB Φ_BB w / C) / (wᴴ Φ_BB w)`` and phase-aligned with the reference's speech
  (``arg wᴴ Φ_XX u = 0``) so the bins add up coherently.
- ``"mwf"``: the multichannel Wiener filter ``w = (Φ_XX + Φ_BB)^-1 Φ_XX u``, the minimum mean-square error
  estimate of the reference's speech image (trades speech distortion for less residual noise).

References:
  M. Souden, J. Benesty, S. Affes, "On optimal frequency-domain multichannel linear filtering
  for noise reduction", IEEE TASLP 18(2), 2010.
  E. Warsitz, R. Haeb-Umbach, "Blind acoustic beamforming based on generalized eigenvalue
  decomposition", IEEE TASLP 15(5), 2007 (GEV and BAN).
  J. Heymann, L. Drude, R. Haeb-Umbach, "Neural network based spectral mask estimation for acoustic
  beamforming", ICASSP 2016 (mask-based GEV-BAN).
  H. Erdogan et al., "Improved MVDR beamforming using single-channel mask prediction
  networks", Interspeech 2016 (reference selection by estimated output SNR).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from armear_jax import _checks
from armear_jax.numerics import (
    abs_sq, diagonal_load, principal_generalised_eigenvector, safe_abs, safe_divide, safe_sqrt,
    solve_hermitian_pd,
)

__all__ = ["REFERENCE_MIC", "LOADING", "REFERENCE_CRITERIA", "BEAMFORMERS", "beamformer_weights", "mvdr_weights",
           "mvdr_weights_per_reference", "gev_weights_per_reference", "mwf_weights_per_reference", "apply_weights",
           "output_snr", "predicted_distortion", "select_reference"]

REFERENCE_MIC = 15  # mic 16 in the paper's 1-based numbering
# Default diagonal loading of Φ_BB, relative to its mean eigenvalue. 1e-6 was too little for float32: a strong
# low-frequency noise (vacuum pump, -5 dB) leaves some bins' Φ_BB with a condition number near 1e36, the loaded
# matrix still near 1e7, and the jitted solve returned weights that gave -20.6 dB SI-SDR where float64 gives 11.1 dB
# and 1e-4 gives 11.0 dB (tests/test_beamforming.py keeps that case).
LOADING = 1e-4


def _check_scms(phi_xx: jax.Array, phi_bb: jax.Array):
    _checks.check_rank(phi_xx, 3, "phi_xx", "[F, C, C]")
    _checks.check_complex(phi_xx, "phi_xx")
    _checks.check_same_shape(phi_xx, phi_bb, "phi_xx", "phi_bb")
    if phi_xx.shape[1] != phi_xx.shape[2]:
        raise ValueError(f"`phi_xx` must be [F, C, C] (square per bin); got {tuple(phi_xx.shape)}.")


def _check_reference(reference, num_channels: int):
    if isinstance(reference, int) and not 0 <= reference < num_channels:
        raise ValueError(
            f"`reference` must be a 0-based channel index in 0..{num_channels - 1} (mic 16 is 15); got {reference}."
        )


def _whitened_speech(phi_xx: jax.Array, phi_bb: jax.Array, loading: float) -> jax.Array:
    return solve_hermitian_pd(diagonal_load(phi_bb, loading), phi_xx)  # [F, C, C]


def mvdr_weights(
    phi_xx: jax.Array, phi_bb: jax.Array, reference: int | jax.Array = REFERENCE_MIC, loading: float = LOADING
) -> jax.Array:
    """Souden MVDR weights per bin.

    Args:
      phi_xx: ``[F, C, C]`` speech SCM (`masked_scms`).
      phi_bb: ``[F, C, C]`` noise SCM.
      reference: 0-based reference channel (default 15 = mic 16); may be traced.
      loading: diagonal loading of Φ_BB relative to its mean eigenvalue (`LOADING`, 1e-4, keeps the loaded
        Φ_BB's condition number below about 1e4 C, which a float32 solve handles).

    Returns:
      ``[F, C]`` complex weights. With ``Φ_XX = σ² d d^H`` the response ``w^H d`` equals
      ``d[reference]`` (distortionless at the reference). Bins where Φ_XX is zero (an empty
      mask) get zero weights, a documented finite result rather than a NaN.

    Raises:
      ValueError: wrong ranks or shapes, or a reference outside ``0..C-1``.

    >>> import jax.numpy as jnp, numpy as np
    >>> rng = np.random.default_rng(0)
    >>> phase = rng.uniform(-np.pi, np.pi, (257, 16))
    >>> phase[:, 15] = 0.0  # relative to the reference mic: d[15] = 1
    >>> d = jnp.asarray(np.exp(1j * phase))  # [F, C] talker steering
    >>> b = rng.standard_normal((257, 16, 32)) + 1j * rng.standard_normal((257, 16, 32))
    >>> phi_xx = jnp.einsum("fc,fd->fcd", d, jnp.conj(d))  # rank-1 speech SCM
    >>> phi_bb = jnp.asarray(b @ np.conj(np.swapaxes(b, 1, 2)) / 32)  # full-rank noise SCM
    >>> weights = mvdr_weights(phi_xx, phi_bb)
    >>> weights.shape
    (257, 16)
    >>> response = jnp.einsum("fc,fc->f", jnp.conj(weights), d)  # w^H d = d[15] = 1: distortionless
    >>> round(float(jnp.min(jnp.real(response))), 3), round(float(jnp.max(jnp.abs(jnp.imag(response)))), 3)
    (1.0, 0.0)
    """
    _check_scms(phi_xx, phi_bb)
    _check_reference(reference, phi_xx.shape[-1])
    numerator = _whitened_speech(phi_xx, phi_bb, loading)
    trace = jnp.trace(numerator, axis1=-2, axis2=-1)[:, None]  # [F, 1]
    return safe_divide(numerator[:, :, reference], jnp.broadcast_to(trace, numerator.shape[:2]))


def apply_weights(weights: jax.Array, stft: jax.Array) -> jax.Array:
    """Beamformer output ``Z(t, f) = w(f)^H Y(t, f)``: ``[F, C], [C, F, T] -> [F, T]``.

    >>> import jax.numpy as jnp, numpy as np
    >>> rng = np.random.default_rng(0)
    >>> y = jnp.asarray(rng.standard_normal((4, 257, 10)) + 1j * rng.standard_normal((4, 257, 10)), jnp.complex64)
    >>> select_mic_2 = jnp.zeros((257, 4), jnp.complex64).at[:, 2].set(1)  # [F, C] one-hot weights
    >>> z = apply_weights(select_mic_2, y)
    >>> z.shape
    (257, 10)
    >>> bool(jnp.all(z == y[2]))
    True
    """
    _checks.check_rank(weights, 2, "weights", "[F, C]")
    _checks.check_rank(stft, 3, "stft", "[C, F, T]")
    if weights.shape != (stft.shape[1], stft.shape[0]):
        raise ValueError(
            f"`weights` must be [F, C] = {(stft.shape[1], stft.shape[0])} for `stft` {tuple(stft.shape)} [C, F, T]; "
            f"got {tuple(weights.shape)}."
        )
    return jnp.einsum("fc,cft->ft", jnp.conj(weights), stft)


def output_snr(weights: jax.Array, phi_xx: jax.Array, phi_bb: jax.Array) -> jax.Array:
    """Broadband output SNR ``Σ_f w^H Φ_XX w / Σ_f w^H Φ_BB w`` (linear) of ``[F, C]`` weights.

    >>> import jax.numpy as jnp, numpy as np
    >>> from armear_jax.synthetic import example_scms
    >>> d, phi_xx, phi_bb = example_scms(257, 4)  # [F, C] steering; rank-1 speech, full-rank noise SCMs
    >>> snr = output_snr(mvdr_weights(phi_xx, phi_bb, 0), phi_xx, phi_bb)
    >>> snr.shape, bool(snr > output_snr(jnp.zeros((257, 4), d.dtype).at[:, 0].set(1), phi_xx, phi_bb))
    ((), True)
    """
    _check_scms(phi_xx, phi_bb)
    _checks.check_rank(weights, 2, "weights", "[F, C]")
    speech, noise = _quadratic_forms(weights[None], phi_xx, phi_bb)
    return safe_divide(speech[0], noise[0])


def mvdr_weights_per_reference(phi_xx: jax.Array, phi_bb: jax.Array, loading: float = LOADING) -> jax.Array:
    """Souden MVDR weights for every reference channel at once: ``[F, C, C], [F, C, C] -> [R, F, C]`` (R = C).

    Row r equals ``mvdr_weights(phi_xx, phi_bb, r, loading)``; one whitening solve serves all references
    (reference selection, the paper's minimum WER over reference channels).

    >>> import jax.numpy as jnp, numpy as np
    >>> from armear_jax.synthetic import example_scms
    >>> d, phi_xx, phi_bb = example_scms(257, 4)  # [F, C] steering; rank-1 speech, full-rank noise SCMs
    >>> weights = mvdr_weights_per_reference(phi_xx, phi_bb)
    >>> weights.shape
    (4, 257, 4)
    >>> bool(jnp.allclose(weights[2], mvdr_weights(phi_xx, phi_bb, 2)))
    True
    """
    _check_scms(phi_xx, phi_bb)
    numerator = _whitened_speech(phi_xx, phi_bb, loading)  # [F, C, R]: column r is w for reference r, unscaled
    trace = jnp.trace(numerator, axis1=-2, axis2=-1)[:, None, None]
    return jnp.einsum("fcr->rfc", safe_divide(numerator, jnp.broadcast_to(trace, numerator.shape)))


def gev_weights_per_reference(phi_xx: jax.Array, phi_bb: jax.Array, loading: float = LOADING) -> jax.Array:
    """GEV-BAN weights for every reference: ``[F, C, C], [F, C, C] -> [R, F, C]``.

    ``w`` the principal generalised eigenvector of ``Φ_XX w = λ Φ_BB' w`` (Φ_BB' = Φ_BB loaded by `loading`
    relative to its mean eigenvalue; `principal_generalised_eigenvector`), scaled by the blind analytic
    normalisation ``g = sqrt(wᴴ Φ_BB' Φ_BB' w / C) / (wᴴ Φ_BB' w)``; for reference r its phase makes
    ``wᴴ Φ_XX u_r`` real and positive. The references differ only in that phase; the output SNR
    ``wᴴ Φ_XX w / wᴴ Φ_BB w`` is the largest any filter reaches in each bin. Zero weights where Φ_XX is zero.
    """
    _check_scms(phi_xx, phi_bb)
    loaded = diagonal_load(phi_bb, loading)
    w, _ = principal_generalised_eigenvector(phi_xx, loaded)  # [F, C], wᴴ Φ_BB' w = 1
    whitened = jnp.einsum("fcd,fd->fc", loaded, w)
    ban = safe_sqrt(jnp.sum(abs_sq(whitened), axis=-1) / w.shape[-1])  # [F]; the denominator is 1
    cross = jnp.einsum("fc,fcr->rf", jnp.conj(w), phi_xx)  # [R, F] wᴴ Φ_XX u_r
    magnitude = safe_abs(cross)  # exact at any level: the phase of a quiet bin is as good as a loud one's
    positive = magnitude > 0
    phase = jnp.where(positive, cross / jnp.where(positive, magnitude, 1.0).astype(cross.dtype), 1.0)
    return w[None] * (ban[None].astype(w.dtype) * phase.astype(w.dtype))[..., None]


def mwf_weights_per_reference(phi_xx: jax.Array, phi_bb: jax.Array, loading: float = LOADING) -> jax.Array:
    """Multichannel Wiener filters for every reference: ``[F, C, C], [F, C, C] -> [R, F, C]``.

    ``w_r = (Φ_XX + Φ_BB')^-1 Φ_XX u_r``, Φ_BB' loaded by `loading` (as the MVDR): the minimiser of
    ``E|wᴴ Y - X_r|²`` when speech and noise are uncorrelated. One solve serves every reference.
    """
    _check_scms(phi_xx, phi_bb)
    return jnp.einsum("fcr->rfc", solve_hermitian_pd(phi_xx + diagonal_load(phi_bb, loading), phi_xx))


# name -> (Φ_XX, Φ_BB, loading) -> weights for every reference [R, F, C]
BEAMFORMERS = {"mvdr": mvdr_weights_per_reference, "gev": gev_weights_per_reference,
               "mwf": mwf_weights_per_reference}


def _beamformer(name: str):
    if name not in BEAMFORMERS:
        raise ValueError(f"`beamformer` must be one of {tuple(BEAMFORMERS)}; got {name!r}.")
    return BEAMFORMERS[name]


def beamformer_weights(phi_xx: jax.Array, phi_bb: jax.Array, reference: int | jax.Array = REFERENCE_MIC,
                       beamformer: str = "mvdr", loading: float = LOADING) -> jax.Array:
    """Weights ``[F, C]`` of the named beamformer (`BEAMFORMERS`) at one 0-based reference (may be traced).

    ``"mvdr"`` is `mvdr_weights`; the others index their every-reference weights.

    >>> import jax.numpy as jnp, numpy as np
    >>> from armear_jax.synthetic import example_scms
    >>> d, phi_xx, phi_bb = example_scms(257, 4)  # [F, C] steering; rank-1 speech, full-rank noise SCMs
    >>> beamformer_weights(phi_xx, phi_bb, 0, "mwf").shape
    (257, 4)
    >>> bool(jnp.all(beamformer_weights(phi_xx, phi_bb, 0, "mvdr") == mvdr_weights(phi_xx, phi_bb, 0)))
    True
    """
    function = _beamformer(beamformer)
    _check_scms(phi_xx, phi_bb)
    _check_reference(reference, phi_xx.shape[-1])
    if beamformer == "mvdr":
        return mvdr_weights(phi_xx, phi_bb, reference, loading)
    return function(phi_xx, phi_bb, loading)[reference]


def _quadratic_forms(weights: jax.Array, phi_xx: jax.Array, phi_bb: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``Σ_f w^H Φ w`` for speech and noise: ``[R, F, C]`` weights -> two ``[R]``."""
    speech = jnp.real(jnp.einsum("rfc,fcd,rfd->r", jnp.conj(weights), phi_xx, weights))
    noise = jnp.real(jnp.einsum("rfc,fcd,rfd->r", jnp.conj(weights), phi_bb, weights))
    return speech, noise


def predicted_distortion(phi_xx: jax.Array, phi_bb: jax.Array, reference: int = REFERENCE_MIC,
                         loading: float = LOADING):
    """The Souden MVDR's target power, speech distortion and residual noise per bin, each ``[F]``.

    ``w`` from `mvdr_weights` at `reference` with `loading` (u the reference's unit vector): target
    ``Φ_XX[r, r]``, distortion ``(w - u)ᴴ Φ_XX (w - u)``, residual noise ``wᴴ Φ_BB w``. For a rank-1 Φ_XX
    the distortion is zero and target / noise is the narrow-band output SINR.

    >>> import jax.numpy as jnp, numpy as np
    >>> from armear_jax.synthetic import example_scms
    >>> d, phi_xx, phi_bb = example_scms(257, 4)  # [F, C] steering; rank-1 speech, full-rank noise SCMs
    >>> target, distortion, noise = predicted_distortion(phi_xx, phi_bb, reference=0)
    >>> target.shape, distortion.shape, noise.shape
    ((257,), (257,), (257,))
    >>> round(float(jnp.max(distortion / target)), 4)  # rank-1 speech: no distortion
    0.0
    """
    w = mvdr_weights(phi_xx, phi_bb, reference, loading)  # [F, C]
    error = w - jax.nn.one_hot(reference, w.shape[-1], dtype=w.dtype)[None]
    quadratic = lambda v, phi: jnp.real(jnp.einsum("fc,fcd,fd->f", jnp.conj(v), phi, v))  # noqa: E731
    return jnp.real(phi_xx[:, reference, reference]), quadratic(error, phi_xx), quadratic(w, phi_bb)


REFERENCE_CRITERIA = ("snr", "sdr")


def select_reference(phi_xx: jax.Array, phi_bb: jax.Array, loading: float = LOADING,
                     criterion: str = "snr") -> jax.Array:
    """The reference channel that maximises an estimate of the MVDR's quality, from the same SCMs.

    `criterion` "snr" (Erdogan et al. 2016): the broadband output SNR
    ``Σ_f wᵣᴴ Φ_XX wᵣ / Σ_f wᵣᴴ Φ_BB wᵣ``. "sdr": the broadband SDR against reference r's own speech image,
    ``Σ_f Φ_XX[r, r] / Σ_f ((wᵣ - uᵣ)ᴴ Φ_XX (wᵣ - uᵣ) + wᵣᴴ Φ_BB wᵣ)`` (`predicted_distortion` for every r at
    once). For a rank-1 Φ_XX the narrow-band SNR is the same for every reference; a full-rank (reverberant) Φ_XX
    makes the distortion term tell the references apart. Returns the 0-based index as a scalar int array;
    jit-able.
    """
    if criterion not in REFERENCE_CRITERIA:
        raise ValueError(f"`criterion` must be one of {REFERENCE_CRITERIA}; got {criterion!r}.")
    weights = mvdr_weights_per_reference(phi_xx, phi_bb, loading)  # [R, F, C]
    speech, noise = _quadratic_forms(weights, phi_xx, phi_bb)
    if criterion == "snr":
        return jnp.argmax(safe_divide(speech, noise))
    units = jnp.eye(weights.shape[0], dtype=weights.dtype)[:, None, :]  # [R, 1, C]
    distortion, _ = _quadratic_forms(weights - units, phi_xx, phi_bb)
    target = jnp.sum(jnp.real(jnp.diagonal(phi_xx, axis1=1, axis2=2)), axis=0)  # [R]
    return jnp.argmax(safe_divide(target, distortion + noise))
