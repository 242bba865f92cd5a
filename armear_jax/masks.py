"""Time-frequency masks ``[C, F, T]`` (per channel) and ``[F, T]`` (pooled)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from armear_jax import _checks
from armear_jax.numerics import safe_abs, safe_divide

__all__ = ["ideal_ratio_mask", "pool_masks", "floor_mask"]


def ideal_ratio_mask(speech: jax.Array, noise: jax.Array) -> jax.Array:
    """Oracle IRM of the paper's eq. 1, per channel.

    ``M_k(t, f) = clip(|X_k| / (|X_k| + |B_k|), 0, 1)``; bins where both are silent get 0.

    Args:
      speech: ``[C, F, T]`` complex STFT of the speech image X.
      noise: ``[C, F, T]`` complex STFT of the noise image B.

    Returns:
      ``[C, F, T]`` real mask in [0, 1] (the real dtype of `speech`).

    >>> import jax.numpy as jnp, numpy as np
    >>> rng = np.random.default_rng(0)
    >>> speech, noise = jnp.asarray(rng.standard_normal((2, 4, 257, 10)) + 1j * rng.standard_normal((2, 4, 257, 10)))
    >>> mask = ideal_ratio_mask(speech, noise)
    >>> mask.shape
    (4, 257, 10)
    >>> bool(jnp.all((mask >= 0) & (mask <= 1))), float(ideal_ratio_mask(speech, 0 * noise).min())
    (True, 1.0)
    """
    _checks.check_rank(speech, 3, "speech", "[C, F, T]")
    _checks.check_same_shape(speech, noise, "speech", "noise")
    magnitude_x, magnitude_b = safe_abs(speech), safe_abs(noise)
    return jnp.clip(safe_divide(magnitude_x, magnitude_x + magnitude_b), 0.0, 1.0)


def pool_masks(masks: jax.Array) -> jax.Array:
    """Global mask for SSL: ``M(t, f) = max_k M_k(t, f)``: ``[C, F, T] -> [F, T]``.

    >>> import jax.numpy as jnp, numpy as np
    >>> masks = jnp.asarray(np.random.default_rng(0).uniform(size=(4, 257, 10)))
    >>> pooled = pool_masks(masks)
    >>> pooled.shape
    (257, 10)
    >>> bool(jnp.all(pooled >= masks[0]))
    True
    """
    _checks.check_rank(masks, 3, "masks", "[C, F, T]")
    return jnp.max(masks, axis=0)


def floor_mask(mask: jax.Array, floor: float = 1e-3) -> jax.Array:
    """Clip a mask of any shape into ``[floor, 1 - floor]`` so neither SCM is ever empty.

    >>> import jax.numpy as jnp
    >>> [round(float(m), 3) for m in floor_mask(jnp.asarray([0.0, 0.5, 1.0]), floor=0.1)]
    [0.1, 0.5, 0.9]
    """
    if not 0.0 <= floor < 0.5:
        raise ValueError(f"`floor` must be in [0, 0.5); got {floor}.")
    return jnp.clip(mask, floor, 1.0 - floor)
