"""Directivity patterns of sources and microphones, as a gain per band and angle.

Each pattern maps ``cos θ`` (θ from the pattern's axis) and band centre frequencies
``[B]`` to amplitude gains ``[B, ...]``, 1 on axis. Patterns are static (hashable) settings;
the axes are arrays, so a pose can be differentiated through them.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from armear_jax.steering import SPEED_OF_SOUND

__all__ = ["Directivity", "OMNI", "CARDIOID", "SUPERCARDIOID", "LOUDSPEAKER", "SHOTGUN"]

_KINDS = ("omni", "first_order", "loudspeaker", "shotgun")


@dataclasses.dataclass(frozen=True)
class Directivity:
    """A rotationally symmetric pattern.

    Kinds:
      ``omni``: 1 everywhere.
      ``first_order``: ``a + (1 - a) cos θ`` (a = 0.5 cardioid, 0.37 supercardioid, 0.25 hypercardioid).
      ``loudspeaker``: a driver of radius `size` in a box: omni at low frequency, frontal at high,
        ``(1 - w) + w ((1 + cos θ) / 2)^2`` with ``w = (ka)^2 / (1 + (ka)^2)``.
      ``shotgun``: an interference tube of length `size` in front of a first-order capsule `a`:
        ``(a + (1 - a) cos θ) sinc(k L (1 - cos θ) / 2π)``, supercardioid at low frequency and a
        narrowing lobe above ``c / L``.
    """

    kind: str = "omni"
    a: float = 0.37
    size: float = 0.0

    def __post_init__(self):
        if self.kind not in _KINDS:
            raise ValueError(f"`kind` must be one of {_KINDS}; got {self.kind!r}.")
        if self.kind in ("loudspeaker", "shotgun") and self.size <= 0:
            raise ValueError(f"A {self.kind} pattern needs a positive `size` in metres; got {self.size}.")

    @property
    def frequency_dependent(self) -> bool:
        return self.kind in ("loudspeaker", "shotgun")

    def gain(self, cos_theta: jax.Array, freqs: jax.Array) -> jax.Array:
        """Amplitude gain ``[B, ...]`` for ``cos θ`` ``[...]`` at band frequencies ``[B]`` (Hz)."""
        ones = jnp.ones(freqs.shape + cos_theta.shape, cos_theta.dtype)
        cos_theta = jnp.broadcast_to(cos_theta[None], ones.shape)
        if self.kind == "omni":
            return ones
        first = self.a + (1.0 - self.a) * cos_theta
        if self.kind == "first_order":
            return first
        k = 2.0 * jnp.pi * freqs.astype(cos_theta.dtype) / SPEED_OF_SOUND
        k = k.reshape(freqs.shape + (1,) * (cos_theta.ndim - 1))
        if self.kind == "loudspeaker":
            w = (k * self.size) ** 2 / (1.0 + (k * self.size) ** 2)
            return (1.0 - w) + w * ((1.0 + cos_theta) / 2.0) ** 2
        tube = jnp.sinc(k * self.size * (1.0 - cos_theta) / (2.0 * jnp.pi))
        return first * tube

    def mean_square(self, freqs: jax.Array, num: int = 256) -> jax.Array:
        """Mean of ``gain²`` over the sphere per band ``[B]`` (the diffuse-field power factor)."""
        cos_theta = jnp.linspace(-1.0 + 1.0 / num, 1.0 - 1.0 / num, num, dtype=freqs.dtype)  # uniform in cos θ
        return jnp.mean(self.gain(cos_theta, freqs) ** 2, axis=-1)


OMNI = Directivity("omni")
CARDIOID = Directivity("first_order", a=0.5)
SUPERCARDIOID = Directivity("first_order", a=0.37)
LOUDSPEAKER = Directivity("loudspeaker", size=0.05)  # a 4-inch woofer, as a Genelec 8020D
SHOTGUN = Directivity("shotgun", a=0.37, size=0.10)  # a small shotgun mic, 10 cm tube
