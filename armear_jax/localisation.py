"""Localisers: noise-whitened SRP-PHAT (the paper's SSL), plain SRP-PHAT and GEVD-MUSIC.

Over 350 lines because about 200 of them are the docstring examples (`tests/test_doctests.py` runs
them); the code is about 230 lines.

One interface: a localiser maps an STFT ``[C, F, T]``, the pooled speech mask ``[F, T]``, the steering
(`SrpWeights`) and the oSCM rate α to a map ``[T, G]`` whose per-frame peak is the direction (`LOCALISERS`,
by name; `localisation_map`). Plain SRP-PHAT ignores the mask; the other two use the online SCMs.

The paper's SSL (eqs. for P, E and W): online SCMs Φ̂_XX(t), Φ̂_BB(t) from the pooled mask,
whitened ``P(t, f) = Φ̂_BB(t, f)^-1 Φ̂_XX(t, f)``, PHAT on its entries ``φ_uv``, then

    E(t, θ) = Σ_{u≠v} Σ_f Re[ W_uv(f, θ) φ̃_uv(t, f) ],   W_uv = exp(-j 2π f (r_u - r_v)·θ / c)

(the sign for a forward transform in e^{-jωt}; see `armear_jax.steering`), i.e.
``W_uv = conj(d_u) d_v`` with the steering ``d``. The u = v terms do not depend on θ and are
left out. Since ``W_vu = conj(W_uv)``, both orders of a pair fold into one term over the
P = C (C - 1) / 2 pairs ``u < v``: ``ψ_p = φ̃_uv + conj(φ̃_vu)``. A per-frame map is one real
matrix product ``[T, F P] @ [F P, G]``; maps are normalised so a coherent source peaks at 1.
The whole map ``[T, G]`` is returned; peak picking and the median over frames are separate.

GEVD-MUSIC (Nakamura et al., "Intelligent sound source localization for dynamic environments", IROS 2009; HARK's
LocalizeMUSIC with GEVD) is MUSIC on the same online SCMs with the noise SCM as the metric: see `gevd_music_map`.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import _checks
from armear_jax.covariance import online_scms, spatial_covariance
from armear_jax.grids import azimuth, wrap_angle
from armear_jax.numerics import (
    abs_sq, diagonal_load, phase_normalise, principal_generalised_eigenvector, safe_sqrt, solve_hermitian_pd,
)
from armear_jax.stft import DEFAULT, SAMPLE_RATE, StftConfig, bin_frequencies
from armear_jax.steering import SPEED_OF_SOUND, far_field_steering, mic_pairs

__all__ = [
    "SrpWeights",
    "srp_weights",
    "srp_map",
    "whitened_scm",
    "srp_phat_map",
    "srp_phat_integrated",
    "whitened_srp_phat_map",
    "gevd_music_map",
    "LOCALISERS",
    "LOCALISER_TITLES",
    "localisation_map",
    "peak_directions",
    "frame_azimuths",
    "median_azimuth",
    "success_rate",
    "local_grid",
]


class SrpWeights(eqx.Module):
    """Steering of one array geometry over one direction grid, on a band of STFT bins.

    Attributes:
      steering: ``[F', C, G]`` complex plane-wave steering ``d = exp(+j 2π f r·θ / c)``
        on the bins ``lo..hi-1`` (`far_field_steering`, rearranged).
      bins: ``(lo, hi)`` the STFT bins used (static).
    """

    steering: jax.Array
    bins: tuple[int, int] = eqx.field(static=True)

    @property
    def num_channels(self) -> int:
        return self.steering.shape[1]


def _bin_range(frequency_range, sample_rate: float, config: StftConfig) -> tuple[int, int]:
    freqs = bin_frequencies(sample_rate, config)
    lo_hz, hi_hz = (freqs[1], freqs[-1]) if frequency_range is None else frequency_range
    selected = np.nonzero((freqs >= lo_hz) & (freqs <= hi_hz) & (freqs > 0))[0]
    if selected.size == 0:
        raise ValueError(f"`frequency_range` {frequency_range} Hz selects no STFT bin above DC.")
    return int(selected[0]), int(selected[-1]) + 1


def srp_weights(
    mic_positions: jax.Array,
    directions: jax.Array,
    sample_rate: float = SAMPLE_RATE,
    config: StftConfig = DEFAULT,
    frequency_range: tuple[float, float] | None = None,
    speed_of_sound: float = SPEED_OF_SOUND,
) -> SrpWeights:
    """Precompute the steering for a geometry and a grid (differentiable in both).

    Args:
      mic_positions: ``[C, 3]`` metres.
      directions: ``[G, 3]`` unit vectors (`azimuth_ring`, `icosphere`, `local_grid`).
      sample_rate: Hz.
      config: the STFT the maps will be fed with.
      frequency_range: ``(lo, hi)`` Hz; default every bin but DC (the paper sums all f).
      speed_of_sound: m/s.

    Returns:
      `SrpWeights` (``8 F' C G`` bytes in complex64).

    >>> from armear_jax.grids import azimuth_ring
    >>> from armear_jax.synthetic import example_array
    >>> weights = srp_weights(example_array(), azimuth_ring(36))  # 16 mics, 36 directions
    >>> weights.steering.shape, weights.bins  # [F', C, G] on bins 1..256 (all but DC)
    ((256, 16, 36), (1, 257))
    """
    lo, hi = _bin_range(frequency_range, sample_rate, config)
    freqs = bin_frequencies(sample_rate, config)[lo:hi]
    steering = far_field_steering(mic_positions, directions, freqs, speed_of_sound)  # [G, F', C]
    return SrpWeights(jnp.transpose(steering, (1, 2, 0)), (lo, hi))


def _normaliser(weights: SrpWeights) -> float:
    c = weights.num_channels
    return float(c * (c - 1) * (weights.bins[1] - weights.bins[0]))


def srp_map(pair_spectra: jax.Array, weights: SrpWeights) -> jax.Array:
    """SRP map from folded pair spectra: ``[T, F', P] -> [T, G]`` (normalised, peak 1).

    ``E(t, g) = Σ_{f, p} Re[ψ_p(t, f) conj(d_u) d_v] / (C (C - 1) F')`` as one real matrix
    product over the ``F' P`` axis.

    Args:
      pair_spectra: ``[T, F', P]`` complex ``ψ_p(t, f)`` on the weights' bins ``lo..hi-1``,
        pairs ``u < v`` in `mic_pairs` order, PHAT already applied.
      weights: `SrpWeights` for the same C.
    """
    f, c, g = weights.steering.shape
    u, v = mic_pairs(c)
    if pair_spectra.shape[1:] != (f, len(u)):
        raise ValueError(
            f"`pair_spectra` must be [T, F', P] = [T, {f}, {len(u)}] for these SrpWeights; got "
            f"{tuple(pair_spectra.shape)}."
        )
    pair_weights = (jnp.conj(weights.steering[:, u, :]) * weights.steering[:, v, :]).reshape(f * len(u), g)
    spectra = pair_spectra.reshape(pair_spectra.shape[0], -1)  # [T, F' P]
    power = jnp.real(spectra) @ jnp.real(pair_weights) - jnp.imag(spectra) @ jnp.imag(pair_weights)
    return power / _normaliser(weights)


def _check_weights(stft: jax.Array, weights: SrpWeights):
    _checks.check_rank(stft, 3, "stft", "[C, F, T]")
    _checks.check_complex(stft, "stft")
    _checks.check_axis(stft, 0, weights.num_channels, "stft", "[C, F, T]", "channels of the SrpWeights")
    if stft.shape[1] < weights.bins[1]:
        raise ValueError(f"`stft` has {stft.shape[1]} bins; the SrpWeights use bins up to {weights.bins[1]}.")


def srp_phat_map(stft: jax.Array, weights: SrpWeights) -> jax.Array:
    """Plain SRP-PHAT per frame (the baseline): ``[C, F, T] -> [T, G]``.

    Uses the instantaneous cross-spectra ``Y_u Y_v^*`` with PHAT, no mask and no whitening.

    >>> import jax.numpy as jnp, numpy as np
    >>> from armear_jax.synthetic import example_recording
    >>> mics, ring, y = example_recording()  # [16, 3] m; [36, 3], 10° apart; [16, 257, 33] from ring[9] = 90°
    >>> weights = srp_weights(mics, ring)
    >>> power = srp_phat_map(y, weights)
    >>> power.shape
    (33, 36)
    >>> mean = power.mean(axis=0)
    >>> int(jnp.argmax(mean)), round(float(jnp.max(mean)), 1)  # the talker, at the normalised peak of 1
    (9, 1.0)
    """
    _check_weights(stft, weights)
    lo, hi = weights.bins
    u, v = mic_pairs(stft.shape[0])
    unit = jnp.moveaxis(phase_normalise(stft[:, lo:hi]), -1, 0)  # [T, C, F']: PHAT per channel
    return srp_map(2.0 * jnp.swapaxes(unit[:, u] * jnp.conj(unit[:, v]), 1, 2), weights)


def srp_phat_integrated(stft: jax.Array, weights: SrpWeights) -> jax.Array:
    """Plain SRP-PHAT averaged over frames (pyroomacoustics' SRP): ``[C, F, T] -> [G]``.

    With PHAT per channel, ``q = Y / |Y|``, the frame-averaged map is the quadratic form
    ``Σ_f d^H R_f d`` of ``R_f = mean_t q q^H`` minus its direction-free diagonal: cost
    ``F' C² G``, independent of T.

    >>> import jax.numpy as jnp, numpy as np
    >>> from armear_jax.synthetic import example_recording
    >>> mics, ring, y = example_recording()  # [16, 3] m; [36, 3], 10° apart; [16, 257, 33] from ring[9] = 90°
    >>> weights = srp_weights(mics, ring)
    >>> power = srp_phat_integrated(y, weights)
    >>> power.shape, int(jnp.argmax(power))
    ((36,), 9)
    """
    _check_weights(stft, weights)
    lo, hi = weights.bins
    r = spatial_covariance(phase_normalise(stft[:, lo:hi])) / stft.shape[-1]  # [F', C, C]
    d_re, d_im, r_re, r_im = jnp.real(weights.steering), jnp.imag(weights.steering), jnp.real(r), jnp.imag(r)
    rd_re, rd_im = r_re @ d_re - r_im @ d_im, r_re @ d_im + r_im @ d_re  # R d in real arithmetic (fast on CPU)
    quadratic = jnp.sum(d_re * rd_re + d_im * rd_im, axis=(0, 1))  # Re(d^H R d)
    diagonal = jnp.sum(jnp.real(jnp.trace(r, axis1=1, axis2=2)))
    return (quadratic - diagonal) / _normaliser(weights)


def whitened_scm(phi_xx: jax.Array, phi_bb: jax.Array, loading: float = 1e-3) -> jax.Array:
    """Noise-whitened SCM ``P = (Φ_BB + δ tr(Φ_BB)/C I)^-1 Φ_XX`` on ``[..., C, C]`` matrices.

    Diagonal loading (relative `loading`, plus the dtype's tiny absolute floor) keeps P finite
    when Φ_BB is singular or zero.

    >>> import jax.numpy as jnp, numpy as np
    >>> from armear_jax.covariance import spatial_covariance
    >>> rng = np.random.default_rng(0)
    >>> y = jnp.asarray(rng.standard_normal((4, 257, 10)) + 1j * rng.standard_normal((4, 257, 10)))  # [C, F, T]
    >>> phi = spatial_covariance(y)
    >>> p = whitened_scm(phi, phi, loading=1e-6)  # speech SCM = noise SCM: P = I
    >>> p.shape, bool(jnp.allclose(p, jnp.eye(4, dtype=p.dtype)[None], atol=1e-3))
    ((257, 4, 4), True)
    >>> bool(jnp.all(jnp.isfinite(whitened_scm(phi, jnp.zeros_like(phi)))))  # no noise at all: still finite
    True
    """
    _checks.check_same_shape(phi_xx, phi_bb, "phi_xx", "phi_bb")
    return solve_hermitian_pd(diagonal_load(phi_bb, loading), phi_xx)


def _online_scms(stft: jax.Array, mask: jax.Array, weights: SrpWeights, alpha: float):
    _check_weights(stft, weights)
    _checks.check_rank(mask, 2, "mask", "[F, T] (pooled)")
    if mask.shape != stft.shape[1:]:
        raise ValueError(f"`mask` must be [F, T] = {tuple(stft.shape[1:])} to match `stft`; got {tuple(mask.shape)}.")
    lo, hi = weights.bins
    return online_scms(stft[:, lo:hi], mask[lo:hi], alpha)


def whitened_srp_phat_map(
    stft: jax.Array,
    mask: jax.Array,
    weights: SrpWeights,
    alpha: float = 0.1,
    loading: float = 1e-3,
) -> jax.Array:
    """The paper's SSL map: SRP-PHAT of the noise-whitened online SCMs, ``[T, G]``.

    Args:
      stft: ``[C, F, T]`` complex STFT of the SSL channels (the paper: sub-arrays A and B).
      mask: ``[F, T]`` pooled speech mask (`pool_masks`).
      weights: `SrpWeights` for these C mics.
      alpha: oSCM adaptation rate (paper: 0.1).
      loading: relative diagonal loading of Φ̂_BB.

    >>> import jax.numpy as jnp, numpy as np
    >>> from armear_jax.grids import azimuth_ring
    >>> from armear_jax.masks import ideal_ratio_mask, pool_masks
    >>> from armear_jax.stft import stft
    >>> from armear_jax.synthetic import example_array, plane_wave
    >>> mics, ring = example_array(), azimuth_ring(36)  # [16, 3] metres; [36, 3], 10° apart
    >>> talker, noise = jnp.asarray(np.random.default_rng(0).standard_normal((2, 4000)), jnp.float32)
    >>> x = stft(plane_wave(talker, mics, ring[9]))  # the talker from 90°
    >>> b = stft(plane_wave(noise, mics, ring[25]))  # an equally loud noise from 250°
    >>> power = whitened_srp_phat_map(x + b, pool_masks(ideal_ratio_mask(x, b)), srp_weights(mics, ring))
    >>> power.shape
    (33, 36)
    >>> int(jnp.argmax(power.mean(axis=0)))  # the talker, not the noise (plain SRP-PHAT sees both alike)
    9
    """
    phi_xx, phi_bb = _online_scms(stft, mask, weights, alpha)  # [T, F', C, C]
    whitened = phase_normalise(whitened_scm(phi_xx, phi_bb, loading))
    u, v = mic_pairs(stft.shape[0])
    folded = whitened[..., u, v] + jnp.conj(whitened[..., v, u])  # [T, F', P]
    return srp_map(folded, weights)


MUSIC_FLOOR = 1e-6  # the noise-subspace power is kept above this share of dᴴ Φ_BB^-1 d (a bounded pseudo-spectrum)


def gevd_music_map(
    stft: jax.Array,
    mask: jax.Array,
    weights: SrpWeights,
    alpha: float = 0.1,
    loading: float = 1e-3,
    frames_per_step: int = 32,
) -> jax.Array:
    """GEVD-MUSIC on the online SCMs, one talker: ``[C, F, T], [F, T] -> [T, G]``.

    MUSIC in the noise-whitened space: with ``Φ̂_BB = L Lᴴ``, whitened steering ``d̃ = L^-1 d`` and the
    orthonormal eigenvectors ``v_m`` of ``L^-1 Φ̂_XX L^-H`` (λ₁ the largest), the pseudo-spectrum per frame t and
    bin f is ``P = ‖d̃‖² / Σ_{m ≥ 2} |d̃ᴴ v_m|²``. With the generalised eigenvectors ``e_m = L^-H v_m``
    (``Φ̂_XX e_m = λ_m Φ̂_BB e_m``, ``e_mᴴ Φ̂_BB e_m = 1``) this is

        P(t, f, θ) = dᴴ Φ̂_BB^-1 d / (dᴴ Φ̂_BB^-1 d - |dᴴ e₁|²),

    one over the whitened steering's share outside the talker's subspace: 1 far from the talker, large at it.
    (With the unwhitened ``dᴴ d`` as numerator, as the formula is sometimes written, a strong directional noise
    makes ``dᴴ Φ̂_BB^-1 d`` small and the map peaks at the noise instead.) The broadband map weights each bin by ``sqrt(λ₁)`` as HARK
    does: ``P(t, θ) = Σ_f sqrt(λ₁(t, f)) P(t, f, θ) / Σ_f sqrt(λ₁(t, f))``. Only the principal eigenvector is
    needed, by power iteration (`principal_generalised_eigenvector`). Φ̂_BB is loaded by `loading` relative to
    its mean eigenvalue; the denominator is floored at `MUSIC_FLOOR` of ``dᴴ Φ̂_BB^-1 d``, so the map is finite
    and, like every term above, independent of the recording's level. ``dᴴ Φ̂_BB^-1 d`` is a quadratic form
    over the mic pairs with the frame-independent pair steering of `srp_map` (cost ``F' C² G / 2`` per frame).
    Frames go `frames_per_step` at a time (memory ``~ frames_per_step F' C² G / 2``).

    Args:
      stft: ``[C, F, T]`` complex STFT; mask: ``[F, T]`` pooled speech mask; weights: `SrpWeights` for these C
        mics; alpha: oSCM rate; loading: relative loading of Φ̂_BB.
    """
    phi_xx, phi_bb = _online_scms(stft, mask, weights, alpha)  # [T, F', C, C]
    steering = weights.steering  # [F', C, G]
    c = stft.shape[0]
    u, v = mic_pairs(c)
    pair_weights = jnp.conj(steering[:, u, :]) * steering[:, v, :]  # [F', P, G], as in `srp_map`
    power = abs_sq(steering)  # [F', C, G]

    def frame(scms):
        speech, noise = scms
        noise = diagonal_load(noise, loading)
        principal, eigenvalue = principal_generalised_eigenvector(speech, noise)  # [F', C], [F']
        inverse = solve_hermitian_pd(noise, jnp.broadcast_to(jnp.eye(c, dtype=noise.dtype), noise.shape))
        # dᴴ Q d for Hermitian Q = Φ̂_BB^-1: the diagonal terms and both orders of each pair u < v in one
        total = (jnp.einsum("fc,fcg->fg", jnp.real(jnp.diagonal(inverse, axis1=1, axis2=2)), power)
                 + 2.0 * jnp.real(jnp.einsum("fp,fpg->fg", inverse[:, u, v], pair_weights)))  # [F', G]
        signal = abs_sq(jnp.einsum("fc,fcg->fg", jnp.conj(principal), steering))
        pseudo = total / jnp.maximum(total - signal, MUSIC_FLOOR * total)
        band = safe_sqrt(jnp.maximum(eigenvalue, 0.0))  # [F']
        return (band @ pseudo) / jnp.maximum(jnp.sum(band), jnp.finfo(band.dtype).tiny)

    return jax.lax.map(frame, (phi_xx, phi_bb), batch_size=frames_per_step)


def _plain_srp_phat(stft: jax.Array, mask: jax.Array, weights: SrpWeights, alpha: float = 0.1) -> jax.Array:
    del mask, alpha  # the baseline uses neither
    return srp_phat_map(stft, weights)


# name -> (stft [C, F, T], pooled mask [F, T], SrpWeights, alpha) -> map [T, G]
LOCALISERS = {"whitened-srp-phat": whitened_srp_phat_map, "srp-phat": _plain_srp_phat,
              "gevd-music": gevd_music_map}
LOCALISER_TITLES = {"whitened-srp-phat": "whitened SRP-PHAT", "srp-phat": "SRP-PHAT", "gevd-music": "GEVD-MUSIC"}


def localisation_map(stft: jax.Array, mask: jax.Array, weights: SrpWeights, alpha: float = 0.1,
                     localiser: str = "whitened-srp-phat") -> jax.Array:
    """The named localiser's map ``[T, G]`` (`LOCALISERS`): ``[C, F, T], [F, T] -> [T, G]``.

    >>> import jax.numpy as jnp, numpy as np
    >>> from armear_jax.synthetic import example_recording
    >>> mics, ring, y = example_recording()  # [16, 3] m; [36, 3], 10° apart; [16, 257, 33] from ring[9] = 90°
    >>> weights = srp_weights(mics, ring)
    >>> sorted(LOCALISERS)
    ['gevd-music', 'srp-phat', 'whitened-srp-phat']
    >>> power = localisation_map(y, jnp.ones(y.shape[1:], jnp.float32), weights, localiser="srp-phat")
    >>> power.shape, bool(jnp.all(power == srp_phat_map(y, weights)))
    ((33, 36), True)
    """
    if localiser not in LOCALISERS:
        raise ValueError(f"`localiser` must be one of {tuple(LOCALISERS)}; got {localiser!r}.")
    return LOCALISERS[localiser](stft, mask, weights, alpha)


def peak_directions(power_map: jax.Array, directions: jax.Array) -> jax.Array:
    """Grid direction of the maximum of each frame: ``[T, G], [G, 3] -> [T, 3]``.

    >>> import jax.numpy as jnp
    >>> from armear_jax.grids import azimuth_ring
    >>> ring = azimuth_ring(4)  # [G, 3]: 0°, 90°, 180°, 270°
    >>> power = jnp.asarray([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])  # [T, G]: 2 frames
    >>> peaks = peak_directions(power, ring)
    >>> peaks.shape, bool(jnp.all(peaks == ring[jnp.asarray([1, 3])]))  # 90° and 270°
    ((2, 3), True)
    """
    _checks.check_rank(power_map, 2, "power_map", "[T, G]")
    _checks.check_axis(power_map, 1, directions.shape[0], "power_map", "[T, G]", "directions in the grid")
    return directions[jnp.argmax(power_map, axis=-1)]


def median_azimuth(azimuths: jax.Array, weights: jax.Array | None = None) -> jax.Array:
    """Circular median in radians of per-frame azimuths ``[T]`` (optionally weighted ``[T]``).

    The frame estimate that minimises the (weighted) sum of wrapped distances to all others;
    with weights 0/1 it is the median over the selected frames (e.g. speech frames).

    >>> import jax.numpy as jnp
    >>> degrees = jnp.asarray([350.0, 10.0, 20.0])  # across 0°: not 20 (the linear median) nor 127 (the mean)
    >>> round(float(jnp.rad2deg(median_azimuth(jnp.deg2rad(degrees)))), 1)
    10.0
    """
    _checks.check_rank(azimuths, 1, "azimuths", "[T]")
    weights = jnp.ones_like(azimuths) if weights is None else jnp.asarray(weights, azimuths.dtype)
    distance = jnp.abs(wrap_angle(azimuths[:, None] - azimuths[None, :]))  # [T, T]
    cost = distance @ weights
    cost = jnp.where(weights > 0, cost, jnp.inf)
    return azimuths[jnp.argmin(cost)]


def success_rate(errors_rad: jax.Array, tolerance_deg: float = 15.0) -> jax.Array:
    """Share of errors within ``±tolerance`` (the paper's ER₁₅ for 15°), in [0, 1].

    >>> import jax.numpy as jnp
    >>> float(success_rate(jnp.deg2rad(jnp.asarray([2.0, 10.0, 14.0, 30.0]))))
    0.75
    """
    return jnp.mean((errors_rad <= jnp.deg2rad(tolerance_deg)).astype(jnp.float32))


def local_grid(center: jax.Array, radius_deg: float = 3.0, num: int = 25) -> jax.Array:
    """``num x num`` directions ``[G, 3]`` on the tangent plane around a unit `center` (refinement).

    >>> import jax.numpy as jnp
    >>> grid = local_grid(jnp.asarray([1.0, 0.0, 0.0]), radius_deg=3.0, num=5)
    >>> grid.shape, bool(jnp.allclose(jnp.linalg.norm(grid, axis=-1), 1.0))
    ((25, 3), True)
    """
    center = center / jnp.linalg.norm(center)
    helper = jnp.where(jnp.abs(center[2]) < 0.9, jnp.array([0.0, 0.0, 1.0], center.dtype),
                       jnp.array([1.0, 0.0, 0.0], center.dtype))
    e1 = jnp.cross(center, helper)
    e1 = e1 / jnp.linalg.norm(e1)
    e2 = jnp.cross(center, e1)
    offsets = jnp.tan(jnp.deg2rad(jnp.linspace(-radius_deg, radius_deg, num, dtype=center.dtype)))
    a, b = jnp.meshgrid(offsets, offsets, indexing="ij")
    points = center[None, :] + a.reshape(-1, 1) * e1[None, :] + b.reshape(-1, 1) * e2[None, :]
    return points / jnp.linalg.norm(points, axis=-1, keepdims=True)


def frame_azimuths(power_map: jax.Array, directions: jax.Array) -> jax.Array:
    """Azimuth in radians of each frame's peak: ``[T, G] -> [T]``.

    >>> import jax.numpy as jnp
    >>> from armear_jax.grids import azimuth_ring
    >>> power = jnp.asarray([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])  # [T, G]: 2 frames, 4 directions
    >>> [round(float(a), 1) for a in jnp.rad2deg(frame_azimuths(power, azimuth_ring(4)))]
    [90.0, 270.0]
    """
    return azimuth(peak_directions(power_map, directions))
