"""SRP-PHAT localisation: plain (per frame or integrated) and noise-whitened (the paper's SSL).

The paper's SSL (eqs. for P, E and W): online SCMs Φ̂_XX(t), Φ̂_BB(t) from the pooled mask,
whitened ``P(t, f) = Φ̂_BB(t, f)^-1 Φ̂_XX(t, f)``, PHAT on its entries ``φ_uv``, then

    E(t, θ) = Σ_{u≠v} Σ_f Re[ W_uv(f, θ) φ̃_uv(t, f) ],   W_uv = exp(-j 2π f (r_u - r_v)·θ / c)

(the sign for a forward transform in e^{-jωt}; see `armear_jax.steering`). The u = v terms do
not depend on θ and are left out. Since ``W_vu = conj(W_uv)``, both orders of a pair fold into
one term over the P = C (C - 1) / 2 pairs ``u < v``: ``ψ_p = φ̃_uv + conj(φ̃_vu)``. The map is one
matrix product ``[T, 2 P F] @ [2 P F, G]``, normalised so a perfectly coherent source peaks at 1.
The whole map ``[T, G]`` is returned; peak picking and the median over frames are separate.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import _checks
from armear_jax.covariance import online_scms
from armear_jax.grids import azimuth, wrap_angle
from armear_jax.numerics import diagonal_load, phase_normalise
from armear_jax.stft import DEFAULT, SAMPLE_RATE, StftConfig, bin_frequencies
from armear_jax.steering import SPEED_OF_SOUND, far_field_delays, mic_pairs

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
    """Pair weights of one array geometry over one direction grid.

    Attributes:
      cos: ``[P * F', G]`` cos of the pair phase 2π f (r_u - r_v)·θ / c (pair-major, then bins).
      sin: ``[P * F', G]`` its sine.
      num_channels: C (static).
      bins: ``(lo, hi)`` the STFT bins ``lo..hi-1`` used (static).
    """

    cos: jax.Array
    sin: jax.Array
    num_channels: int = eqx.field(static=True)
    bins: tuple[int, int] = eqx.field(static=True)

    @property
    def num_directions(self) -> int:
        return self.cos.shape[-1]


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
    """Precompute SRP pair weights for a geometry and a grid (differentiable in both).

    Args:
      mic_positions: ``[C, 3]`` metres.
      directions: ``[G, 3]`` unit vectors (`azimuth_ring`, `icosphere`, `local_grid`).
      sample_rate: Hz.
      config: the STFT the maps will be fed with.
      frequency_range: ``(lo, hi)`` Hz; default every bin but DC (the paper sums all f).
      speed_of_sound: m/s.

    Returns:
      `SrpWeights`; memory is ``8 P F' G`` bytes in float32.
    """
    lo, hi = _bin_range(frequency_range, sample_rate, config)
    delays = far_field_delays(mic_positions, directions, speed_of_sound)  # [G, C]
    u, v = mic_pairs(mic_positions.shape[0])
    pair_delays = delays[:, u] - delays[:, v]  # [G, P]
    freqs = jnp.asarray(bin_frequencies(sample_rate, config)[lo:hi], pair_delays.dtype)
    phase = 2.0 * jnp.pi * pair_delays.T[:, None, :] * freqs[None, :, None]  # [P, F', G]
    phase = phase.reshape(-1, directions.shape[0])
    return SrpWeights(jnp.cos(phase), jnp.sin(phase), int(mic_positions.shape[0]), (lo, hi))


def srp_map(pair_spectra: jax.Array, weights: SrpWeights) -> jax.Array:
    """SRP map from folded pair spectra: ``[T, P, F'] -> [T, G]`` (normalised, peak 1).

    Args:
      pair_spectra: ``[T, P, F']`` complex ``ψ_p(t, f)`` on the weights' bins ``lo..hi-1``,
        pairs ``u < v`` in `mic_pairs` order, PHAT already applied.
      weights: `SrpWeights` for the same C.
    """
    lo, hi = weights.bins
    if pair_spectra.shape[1:] != (weights.cos.shape[0] // (hi - lo), hi - lo):
        raise ValueError(
            f"`pair_spectra` must be [T, P, F'] = [T, {weights.cos.shape[0] // (hi - lo)}, {hi - lo}] for "
            f"these SrpWeights; got {tuple(pair_spectra.shape)}."
        )
    spectra = pair_spectra.reshape(pair_spectra.shape[0], -1)  # [T, P F']
    real_dtype = weights.cos.dtype
    power = jnp.real(spectra).astype(real_dtype) @ weights.cos + jnp.imag(spectra).astype(real_dtype) @ weights.sin
    return power / (2.0 * spectra.shape[-1])


def _check_weights(stft: jax.Array, weights: SrpWeights):
    _checks.check_rank(stft, 3, "stft", "[C, F, T]")
    _checks.check_complex(stft, "stft")
    _checks.check_axis(stft, 0, weights.num_channels, "stft", "[C, F, T]", "channels of the SrpWeights")
    if stft.shape[1] < weights.bins[1]:
        raise ValueError(f"`stft` has {stft.shape[1]} bins; the SrpWeights use bins up to {weights.bins[1]}.")


def _plain_pair_spectra(stft: jax.Array) -> jax.Array:
    u, v = mic_pairs(stft.shape[0])
    cross = phase_normalise(stft[u] * jnp.conj(stft[v]))  # [P, F, T]
    return 2.0 * jnp.moveaxis(cross, -1, 0)  # [T, P, F]


def srp_phat_map(stft: jax.Array, weights: SrpWeights) -> jax.Array:
    """Plain SRP-PHAT per frame (the baseline): ``[C, F, T] -> [T, G]``.

    Uses the instantaneous cross-spectra ``Y_u Y_v^*`` with PHAT, no mask and no whitening.
    """
    _check_weights(stft, weights)
    lo, hi = weights.bins
    return srp_map(_plain_pair_spectra(stft[:, lo:hi]), weights)


def srp_phat_integrated(stft: jax.Array, weights: SrpWeights) -> jax.Array:
    """Plain SRP-PHAT summed over frames (as pyroomacoustics' SRP): ``[C, F, T] -> [G]``."""
    _check_weights(stft, weights)
    lo, hi = weights.bins
    pair_spectra = _plain_pair_spectra(stft[:, lo:hi])
    return srp_map(jnp.mean(pair_spectra, axis=0, keepdims=True), weights)[0]


def whitened_scm(phi_xx: jax.Array, phi_bb: jax.Array, loading: float = 1e-3) -> jax.Array:
    """Noise-whitened SCM ``P = (Φ_BB + δ tr(Φ_BB)/C I)^-1 Φ_XX`` on ``[..., C, C]`` matrices.

    Diagonal loading (relative `loading`, plus the dtype's tiny absolute floor) keeps P finite
    when Φ_BB is singular or zero.
    """
    _checks.check_same_shape(phi_xx, phi_bb, "phi_xx", "phi_bb")
    return jnp.linalg.solve(diagonal_load(phi_bb, loading), phi_xx)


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
    return srp_map(jnp.swapaxes(folded, 1, 2), weights)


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
