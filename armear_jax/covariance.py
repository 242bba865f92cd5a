"""Spatial covariance matrices (SCMs) ``[F, C, C]``: batch (for MVDR) and online (for SSL).

Batch SCMs follow the paper's SE section: ``X̂_k = M_k Y_k``, ``B̂_k = (1 - M_k) Y_k`` and
``Φ_XX(f) = Σ_t X̂(t, f) X̂(t, f)^H`` (likewise Φ_BB). Online SCMs follow its SSL section:
``Φ(t) = (1 - α) Φ(t - 1) + α M(t) Y(t) Y(t)^H`` with one pooled mask M (and ``1 - M`` for the
noise), as an ``init``/``update`` pair that `jax.lax.scan` can carry.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from armear_jax import _checks

__all__ = [
    "spatial_covariance",
    "masked_scms",
    "OnlineScmState",
    "online_scm_init",
    "online_scm_update",
    "online_scms",
]


def _check_stft_and_mask(stft: jax.Array, mask: jax.Array, mask_layout: str, mask_rank: int):
    _checks.check_rank(stft, 3, "stft", "[C, F, T]")
    _checks.check_complex(stft, "stft")
    _checks.check_rank(mask, mask_rank, "mask", mask_layout)
    _checks.check_floating(mask, "mask")
    expected = stft.shape if mask_rank == 3 else stft.shape[1:]
    if mask.shape != expected:
        raise ValueError(
            f"`mask` must be {mask_layout} matching `stft` {tuple(stft.shape)} [C, F, T]: expected "
            f"{tuple(expected)}, got {tuple(mask.shape)}."
        )


def spatial_covariance(stft: jax.Array) -> jax.Array:
    """Unweighted SCM ``Σ_t Y(t, f) Y(t, f)^H``: ``[C, F, T] -> [F, C, C]``, exactly Hermitian PSD.

    >>> import jax.numpy as jnp, numpy as np
    >>> rng = np.random.default_rng(0)
    >>> y = jnp.asarray(rng.standard_normal((4, 257, 10)) + 1j * rng.standard_normal((4, 257, 10)))
    >>> phi = spatial_covariance(y)
    >>> phi.shape
    (257, 4, 4)
    >>> bool(jnp.all(phi == jnp.conj(jnp.swapaxes(phi, 1, 2))))  # Hermitian to the bit
    True
    >>> bool(jnp.linalg.eigvalsh(phi).min() > 0)  # 10 frames of 4 mics: positive definite
    True
    """
    _checks.check_rank(stft, 3, "stft", "[C, F, T]")
    _checks.check_complex(stft, "stft")
    return _outer_sum(jnp.swapaxes(jnp.concatenate([stft.real, stft.imag], axis=0), 0, 1))


def masked_scms(stft: jax.Array, masks: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Speech and noise SCMs from per-channel masks (the paper's Φ_XX and Φ_BB for SE).

    Args:
      stft: ``[C, F, T]`` complex noisy STFT Y.
      masks: ``[C, F, T]`` speech masks M_k in [0, 1] (per channel, as the paper's SE).

    Returns:
      ``(phi_xx, phi_bb)``, each ``[F, C, C]`` Hermitian PSD, summed (not averaged) over T.

    Raises:
      ValueError: wrong rank, non-complex `stft`, or masks not matching ``[C, F, T]``.

    >>> import jax.numpy as jnp, numpy as np
    >>> rng = np.random.default_rng(0)
    >>> y = jnp.asarray(rng.standard_normal((4, 257, 10)) + 1j * rng.standard_normal((4, 257, 10)))
    >>> phi_xx, phi_bb = masked_scms(y, jnp.asarray(rng.uniform(size=(4, 257, 10))))
    >>> phi_xx.shape, phi_bb.shape
    ((257, 4, 4), (257, 4, 4))
    >>> speech_only, no_noise = masked_scms(y, jnp.ones((4, 257, 10)))  # M = 1: all speech
    >>> bool(jnp.allclose(speech_only, spatial_covariance(y))), bool(jnp.all(no_noise == 0))
    (True, True)
    """
    _check_stft_and_mask(stft, masks, "[C, F, T]", 3)
    masks = jnp.swapaxes(masks.astype(stft.real.dtype), 0, 1)  # [F, C, T]
    real, imag = jnp.swapaxes(stft.real, 0, 1), jnp.swapaxes(stft.imag, 0, 1)
    speech = jnp.concatenate([masks * real, masks * imag], axis=1)  # [F, 2C, T]: [Re; Im] rows
    noise = jnp.concatenate([(1.0 - masks) * real, (1.0 - masks) * imag], axis=1)
    return _outer_sum(speech), _outer_sum(noise)


def _outer_sum(stacked: jax.Array) -> jax.Array:
    """``Σ_t x x^H`` per bin from stacked ``[Re; Im]`` rows ``[F, 2C, T]``: ``[F, C, C]``, exactly Hermitian.

    One real batched matrix product (faster than a complex one on CPU).
    """
    c = stacked.shape[1] // 2
    gram = stacked @ jnp.swapaxes(stacked, 1, 2)  # [F, 2C, 2C]
    rr, ri, ii = gram[:, :c, :c], gram[:, :c, c:], gram[:, c:, c:]
    return jax.lax.complex(rr + ii, jnp.swapaxes(ri, 1, 2) - ri)


class OnlineScmState(NamedTuple):
    """Recursive SCM estimates carried frame to frame."""

    phi_xx: jax.Array  # [F, C, C] complex, speech oSCM Φ̂_XX(t)
    phi_bb: jax.Array  # [F, C, C] complex, noise oSCM Φ̂_BB(t)


def online_scm_init(num_bins: int, num_channels: int, dtype=jnp.complex64) -> OnlineScmState:
    """Zero-initialised online SCMs ``[F, C, C]`` (the recursion's Φ̂(0)).

    >>> state = online_scm_init(257, 4)
    >>> state.phi_xx.shape, state.phi_bb.shape
    ((257, 4, 4), (257, 4, 4))
    """
    zeros = jnp.zeros((num_bins, num_channels, num_channels), dtype)
    return OnlineScmState(zeros, zeros)


def online_scm_update(
    state: OnlineScmState, frame: jax.Array, mask: jax.Array, alpha: float = 0.1
) -> OnlineScmState:
    """One step of the paper's oSCM recursion.

    ``Φ̂_XX(t) = (1 - α) Φ̂_XX(t - 1) + α M(t) Y(t) Y(t)^H`` and likewise Φ̂_BB with ``1 - M(t)``.

    Args:
      state: `OnlineScmState` with ``[F, C, C]`` matrices.
      frame: ``[C, F]`` complex STFT of one frame Y(t).
      mask: ``[F]`` pooled speech mask M(t) in [0, 1].
      alpha: adaptation rate α in [0, 1] (paper: 0.1).

    Returns:
      The updated `OnlineScmState`.

    >>> import jax.numpy as jnp, numpy as np
    >>> rng = np.random.default_rng(0)
    >>> frame = jnp.asarray(rng.standard_normal((4, 257)) + 1j * rng.standard_normal((4, 257)), jnp.complex64)
    >>> state = online_scm_update(online_scm_init(257, 4), frame, jnp.full(257, 0.8, jnp.float32))
    >>> state.phi_xx.shape
    (257, 4, 4)
    >>> bool(jnp.allclose(state.phi_xx, 4 * state.phi_bb))  # M = 0.8 to speech, 1 - M = 0.2 to noise
    True
    """
    outer = jnp.einsum("cf,df->fcd", frame, jnp.conj(frame))
    m = mask.astype(frame.dtype)[:, None, None]
    return OnlineScmState(
        phi_xx=(1.0 - alpha) * state.phi_xx + alpha * m * outer,
        phi_bb=(1.0 - alpha) * state.phi_bb + alpha * (1.0 - m) * outer,
    )


def online_scms(stft: jax.Array, mask: jax.Array, alpha: float = 0.1) -> tuple[jax.Array, jax.Array]:
    """Run `online_scm_update` over all frames with `jax.lax.scan`.

    Args:
      stft: ``[C, F, T]`` complex STFT.
      mask: ``[F, T]`` pooled speech mask (`pool_masks`).
      alpha: adaptation rate α in (0, 1].

    Returns:
      ``(phi_xx, phi_bb)``, each ``[T, F, C, C]``: the oSCMs after each frame.

    Raises:
      ValueError: wrong ranks, `mask` not ``[F, T]`` of `stft`, or α outside (0, 1].

    >>> import jax.numpy as jnp, numpy as np
    >>> rng = np.random.default_rng(0)
    >>> y = jnp.asarray(rng.standard_normal((4, 257, 10)) + 1j * rng.standard_normal((4, 257, 10)))
    >>> phi_xx, phi_bb = online_scms(y, jnp.full((257, 10), 0.5))
    >>> phi_xx.shape
    (10, 257, 4, 4)
    >>> bool(jnp.all(phi_xx == phi_bb))  # M = 1 - M = 0.5: the same recursion
    True
    """
    _check_stft_and_mask(stft, mask, "[F, T]", 2)
    if not isinstance(alpha, jax.core.Tracer) and not 0.0 < float(alpha) <= 1.0:
        raise ValueError(f"`alpha` must be in (0, 1]; got {alpha}.")
    c, f, _ = stft.shape

    def step(state, inputs):
        frame, frame_mask = inputs
        state = online_scm_update(state, frame, frame_mask, alpha)
        return state, state

    init = online_scm_init(f, c, stft.dtype)
    _, states = jax.lax.scan(step, init, (jnp.moveaxis(stft, -1, 0), jnp.moveaxis(mask, -1, 0)))
    return states.phi_xx, states.phi_bb
