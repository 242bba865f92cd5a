"""Far-field steering from microphone positions.

Sign convention (forward STFT in e^{-jωt}, as NumPy and JAX): a plane wave from the unit
direction θ reaches mic u ahead of the origin by ``r_u·θ / c``, so its STFT is
``X_u(f) = S(f) exp(+j 2π f r_u·θ / c)``. The steering vector is that phase; the SRP pair
weight that aligns mics u and v is its conjugate ratio ``exp(-j 2π f (r_u - r_v)·θ / c)``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import _checks

__all__ = ["SPEED_OF_SOUND", "mic_pairs", "far_field_delays", "far_field_steering"]

SPEED_OF_SOUND = 343.0


def mic_pairs(num_channels: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(u, v)`` of the ``P = C (C - 1) / 2`` pairs with ``u < v``, each ``[P]``."""
    u, v = np.triu_indices(num_channels, k=1)
    return u, v


def _check_geometry(mic_positions: jax.Array, directions: jax.Array):
    _checks.check_rank(mic_positions, 2, "mic_positions", "[C, 3] (metres)")
    _checks.check_axis(mic_positions, 1, 3, "mic_positions", "[C, 3]", "x, y, z")
    _checks.check_rank(directions, 2, "directions", "[G, 3] (unit vectors)")
    _checks.check_axis(directions, 1, 3, "directions", "[G, 3]", "x, y, z")


def far_field_delays(
    mic_positions: jax.Array, directions: jax.Array, speed_of_sound: float = SPEED_OF_SOUND
) -> jax.Array:
    """Arrival advance ``r_c·θ_g / c`` in seconds of each mic for each direction: ``[G, C]``."""
    _check_geometry(mic_positions, directions)
    return jnp.einsum("gx,cx->gc", directions, mic_positions) / speed_of_sound


def far_field_steering(
    mic_positions: jax.Array,
    directions: jax.Array,
    frequencies: jax.Array,
    speed_of_sound: float = SPEED_OF_SOUND,
) -> jax.Array:
    """Plane-wave steering vectors ``exp(+j 2π f r_c·θ_g / c)``: ``[G, F, C]`` complex.

    Args:
      mic_positions: ``[C, 3]`` metres.
      directions: ``[G, 3]`` unit vectors toward the source.
      frequencies: ``[F]`` Hz (`bin_frequencies`).
      speed_of_sound: m/s.
    """
    delays = far_field_delays(mic_positions, directions, speed_of_sound)
    phase = 2.0 * jnp.pi * jnp.asarray(frequencies, delays.dtype)[None, :, None] * delays[:, None, :]
    return jax.lax.complex(jnp.cos(phase), jnp.sin(phase))
