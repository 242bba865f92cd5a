"""Noise fields: spherically isotropic (diffuse) noise with sinc coherence, and source placement.

A diffuse field has coherence ``Γ_uv(f) = sinc(2 f d_uv / c)`` between mics u and v at
distance ``d_uv`` (numpy's normalised sinc). `diffuse_noise` imposes it per frequency on
independent signals (Habets & Gannot 2007, the mixing-matrix method).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import _checks
from armear_jax.numerics import safe_norm
from armear_jax.stft import SAMPLE_RATE
from armear_jax.steering import SPEED_OF_SOUND

__all__ = ["diffuse_coherence", "diffuse_noise", "position_from_doa"]


def diffuse_coherence(mics: jax.Array, freqs: jax.Array, speed_of_sound: float = SPEED_OF_SOUND) -> jax.Array:
    """Spherically isotropic coherence ``[F, C, C]`` of `mics` ``[C, 3]`` at `freqs` ``[F]`` Hz; differentiable."""
    _checks.check_rank(mics, 2, "mics", "[C, 3]")
    distance = safe_norm(mics[:, None, :] - mics[None, :, :], axis=-1)  # [C, C]
    return jnp.sinc(2.0 * freqs[:, None, None] * distance[None] / speed_of_sound)


def _coherence_root(mics: jax.Array, freqs: jax.Array, speed_of_sound: float) -> jax.Array:
    """The symmetric square root ``Γ^½ = V sqrt(Λ) Vᵀ`` ``[F, C, C]``: unique (eigenvector signs and
    rotations within repeated eigenvalues cancel), so noise does not depend on how a call is batched."""
    eigenvalues, vectors = jnp.linalg.eigh(diffuse_coherence(mics, freqs, speed_of_sound))
    root = jnp.sqrt(jnp.maximum(eigenvalues, 0.0))
    return jnp.einsum("fce,fe,fde->fcd", vectors, root, vectors)


def diffuse_noise(key: jax.Array, mics: jax.Array, num_samples: int, sample_rate: float = SAMPLE_RATE,
                  speed_of_sound: float = SPEED_OF_SOUND, signals: jax.Array | None = None,
                  resolution_hz: float = 10.0) -> jax.Array:
    """Diffuse noise ``[C, N]`` at `mics` ``[C, 3]`` with the sinc coherence at every DFT bin.

    From C independent `signals` ``[C, N]`` (e.g. one industrial noise type at several seeds),
    or white Gaussian noise of unit variance when None. Per bin, ``X = Γ^½ Z``; each output
    keeps its input's power spectrum on average. ``Γ^½`` is computed every `resolution_hz` and
    interpolated linearly between (it is continuous in frequency; the sinc's period is
    ``c / 2d``, 86 Hz for mics 2 m apart).
    """
    c = mics.shape[0]
    if signals is None:
        signals = jax.random.normal(key, (c, num_samples), mics.dtype)
    _checks.check_axis(signals, 0, c, "signals", "[C, N]", "one independent signal per mic")
    freqs = np.fft.rfftfreq(num_samples, 1.0 / sample_rate)
    points = int(np.ceil(sample_rate / 2 / resolution_hz)) + 1
    if points >= len(freqs):
        mixing = _coherence_root(mics, jnp.asarray(freqs, mics.dtype), speed_of_sound)  # [F, C, C]
    else:
        grid = np.linspace(0.0, sample_rate / 2, points)
        roots = _coherence_root(mics, jnp.asarray(grid, mics.dtype), speed_of_sound)  # [K, C, C]
        position = freqs / grid[1]
        lower = np.minimum(np.floor(position).astype(int), points - 2)
        weight = jnp.asarray(position - lower, mics.dtype)[:, None, None]
        mixing = (1.0 - weight) * roots[lower] + weight * roots[lower + 1]
    spectrum = jnp.fft.rfft(signals, axis=-1)  # [C, F]
    real = jnp.einsum("fcd,df->cf", mixing, spectrum.real)
    imag = jnp.einsum("fcd,df->cf", mixing, spectrum.imag)
    return jnp.fft.irfft(jax.lax.complex(real, imag), n=num_samples, axis=-1)


def position_from_doa(azimuth_deg: float, distance: float, height: float, centre=(0.0, 0.0)) -> np.ndarray:
    """Base-frame position ``[3]`` at `azimuth_deg` (from +x, counter-clockwise) and horizontal
    `distance` (m) from `centre` ``(x, y)``, at `height` z (m)."""
    a = np.deg2rad(azimuth_deg)
    return np.array([centre[0] + distance * np.cos(a), centre[1] + distance * np.sin(a), height])
