"""SRP-PHAT localisation: plain (per frame or integrated) and noise-whitened (the paper's SSL).

The paper's SSL (eqs. for P, E and W): online SCMs Φ̂_XX(t), Φ̂_BB(t) from the pooled mask,
whitened ``P(t, f) = Φ̂_BB(t, f)^-1 Φ̂_XX(t, f)``, PHAT on its entries ``φ_uv``, then

    E(t, θ) = Σ_{u≠v} Σ_f Re[ W_uv(f, θ) φ̃_uv(t, f) ],   W_uv = exp(-j 2π f (r_u - r_v)·θ / c)

(the sign for a forward transform in e^{-jωt}; see `armear_jax.steering`), i.e.
``W_uv = conj(d_u) d_v`` with the steering ``d``. The u = v terms do not depend on θ and are
left out. Since ``W_vu = conj(W_uv)``, both orders of a pair fold into one term over the
P = C (C - 1) / 2 pairs ``u < v``: ``ψ_p = φ̃_uv + conj(φ̃_vu)``. A per-frame map is one real
matrix product ``[T, F P] @ [F P, G]``; maps are normalised so a coherent source peaks at 1.
The whole map ``[T, G]`` is returned; peak picking and the median over frames are separate.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import _checks
from armear_jax.covariance import online_scms, spatial_covariance
from armear_jax.grids import azimuth, wrap_angle
from armear_jax.numerics import diagonal_load, phase_normalise, solve_hermitian_pd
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
    """
    _checks.check_same_shape(phi_xx, phi_bb, "phi_xx", "phi_bb")
    return solve_hermitian_pd(diagonal_load(phi_bb, loading), phi_xx)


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
    """
    _check_weights(stft, weights)
    _checks.check_rank(mask, 2, "mask", "[F, T] (pooled)")
    if mask.shape != stft.shape[1:]:
        raise ValueError(f"`mask` must be [F, T] = {tuple(stft.shape[1:])} to match `stft`; got {tuple(mask.shape)}.")
    lo, hi = weights.bins
    phi_xx, phi_bb = online_scms(stft[:, lo:hi], mask[lo:hi], alpha)  # [T, F', C, C]
    whitened = phase_normalise(whitened_scm(phi_xx, phi_bb, loading))
    u, v = mic_pairs(stft.shape[0])
    folded = whitened[..., u, v] + jnp.conj(whitened[..., v, u])  # [T, F', P]
    return srp_map(folded, weights)


def peak_directions(power_map: jax.Array, directions: jax.Array) -> jax.Array:
    """Grid direction of the maximum of each frame: ``[T, G], [G, 3] -> [T, 3]``."""
    _checks.check_rank(power_map, 2, "power_map", "[T, G]")
    _checks.check_axis(power_map, 1, directions.shape[0], "power_map", "[T, G]", "directions in the grid")
    return directions[jnp.argmax(power_map, axis=-1)]


def median_azimuth(azimuths: jax.Array, weights: jax.Array | None = None) -> jax.Array:
    """Circular median in radians of per-frame azimuths ``[T]`` (optionally weighted ``[T]``).

    The frame estimate that minimises the (weighted) sum of wrapped distances to all others;
    with weights 0/1 it is the median over the selected frames (e.g. speech frames).
    """
    _checks.check_rank(azimuths, 1, "azimuths", "[T]")
    weights = jnp.ones_like(azimuths) if weights is None else jnp.asarray(weights, azimuths.dtype)
    distance = jnp.abs(wrap_angle(azimuths[:, None] - azimuths[None, :]))  # [T, T]
    cost = distance @ weights
    cost = jnp.where(weights > 0, cost, jnp.inf)
    return azimuths[jnp.argmin(cost)]


def success_rate(errors_rad: jax.Array, tolerance_deg: float = 15.0) -> jax.Array:
    """Share of errors within ``±tolerance`` (the paper's ER₁₅ for 15°), in [0, 1]."""
    return jnp.mean((errors_rad <= jnp.deg2rad(tolerance_deg)).astype(jnp.float32))


def local_grid(center: jax.Array, radius_deg: float = 3.0, num: int = 25) -> jax.Array:
    """``num x num`` directions ``[G, 3]`` on the tangent plane around a unit `center` (refinement)."""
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
    """Azimuth in radians of each frame's peak: ``[T, G] -> [T]``."""
    return azimuth(peak_directions(power_map, directions))
