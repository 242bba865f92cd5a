"""Shoebox rooms: geometry, wall absorption from RT60, and the image sources (Allen & Berkley 1979).

A `Room` is an axis-aligned box given in the robot base frame by its min corner and size,
with an energy absorption coefficient per wall, broadband ``[6]`` or per octave band
``[6, B]``. Walls are ordered (x-, x+, y-, y+, z-, z+), as pyroomacoustics' (west, east,
south, north, floor, ceiling). Reflection amplitude is ``beta = sqrt(1 - alpha)``.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from armear_jax.steering import SPEED_OF_SOUND

__all__ = [
    "Room",
    "shoebox",
    "absorption_from_rt60",
    "rt60_of",
    "OCTAVE_BANDS",
    "image_indices",
    "image_positions",
    "image_reflection_gains",
    "complete_radius",
]

OCTAVE_BANDS = (125.0, 250.0, 500.0, 1000.0, 2000.0, 4000.0, 8000.0)
_SABINE = float(24.0 * np.log(10.0) / SPEED_OF_SOUND)  # 0.1611 s/m: RT60 = _SABINE V / (S a)


class Room(eqx.Module):
    """An axis-aligned shoebox room in the base frame.

    Attributes:
      corner: ``[3]`` the room's min corner (m, base frame).
      size: ``[3]`` its extent along x, y, z (m).
      absorption: energy absorption per wall, ``[6]`` broadband or ``[6, B]`` per band.
      bands: the band centre frequencies (Hz) for ``[6, B]`` absorption, else ``()``.
    """

    corner: jax.Array
    size: jax.Array
    absorption: jax.Array
    bands: tuple[float, ...] = eqx.field(static=True, default=())

    @property
    def volume(self) -> jax.Array:
        return jnp.prod(self.size)

    @property
    def wall_areas(self) -> jax.Array:
        """``[6]`` wall areas in the (x-, x+, y-, y+, z-, z+) order."""
        lx, ly, lz = self.size[0], self.size[1], self.size[2]
        faces = jnp.stack([ly * lz, lx * lz, lx * ly])
        return jnp.repeat(faces, 2)

    def to_room(self, points: jax.Array) -> jax.Array:
        """Base-frame points ``[..., 3]`` to room coordinates (origin at the min corner)."""
        return points - self.corner


def fibonacci_sphere(num: int) -> np.ndarray:
    """``[num, 3]`` quasi-uniform unit vectors."""
    i = np.arange(num) + 0.5
    z = 1.0 - 2.0 * i / num
    phi = np.pi * (1.0 + 5**0.5) * i
    r = np.sqrt(1.0 - z**2)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], -1)


def _ism_decay_time(size: np.ndarray) -> float:
    """RT60 (s) of the image-source model with ``-ln(1 - a) = 1`` on every wall, read as a
    T30 (Schroeder curve fitted from -5 to -35 dB, extrapolated to -60) of its expected decay.

    A ray along u loses ``c t sum_a |u_a| / L_a`` nepers of energy, so the decay is a mean of
    exponentials (slower than Eyring's single one); times scale as ``1 / (-ln(1 - a))``.
    """
    rates = SPEED_OF_SOUND * (np.abs(fibonacci_sphere(1024)) / size[None, :]).sum(1)  # [U] per second
    t = np.linspace(0.0, 10.0 / rates.min(), 2000)
    remaining = (np.exp(-rates[:, None] * t[None, :]) / rates[:, None]).mean(0)  # Schroeder: ∫_t^∞ of the decay
    schroeder = 10 * np.log10(remaining / remaining[0])
    fit = (schroeder <= -5.0) & (schroeder >= -35.0)
    slope = np.polyfit(t[fit], schroeder[fit], 1)[0]
    return float(-60.0 / slope)


def absorption_from_rt60(size, rt60, method: str = "ism") -> jax.Array:
    """Uniform energy absorption that gives `rt60` (s) in a room of `size` ``[3]`` (m).

    ``ism`` (default): the RT60 that the image-source model itself decays with (T30 of its
    expected energy decay; see `_ism_decay_time`), so rendered responses meet the target.
    ``sabine``: ``RT60 = 0.161 V / (S a)``; ``eyring``: ``RT60 = 0.161 V / (-S ln(1 - a))``.
    Both are diffuse-field formulas; image-source responses of a shoebox decay slower.
    """
    if method == "ism":
        return jnp.asarray(1.0 - np.exp(-_ism_decay_time(np.asarray(size, float)) / rt60))
    size = jnp.asarray(size)
    volume = jnp.prod(size)
    area = 2.0 * (size[0] * size[1] + size[0] * size[2] + size[1] * size[2])
    sabine = _SABINE * volume / (area * rt60)
    if method == "sabine":
        return sabine
    if method == "eyring":
        return 1.0 - jnp.exp(-sabine)
    raise ValueError(f"`method` must be 'ism', 'sabine' or 'eyring'; got {method!r}.")


def shoebox(size, rt60: float | None = None, absorption=None, corner=None, method: str = "ism",
            bands: tuple[float, ...] = (), dtype=jnp.float32) -> Room:
    """Build a `Room` from its size and either an RT60 (s) or absorption coefficients.

    Args:
      size: ``[3]`` metres. corner: ``[3]`` min corner in the base frame (default: the base at
        the centre of the floor plan, 0.75 m above the floor, as `arm.Environment`).
      rt60: target reverberation time, turned into uniform absorption by `method` (see
        `absorption_from_rt60`).
      absorption: energy absorption, a scalar, ``[6]`` per wall, or ``[6, B]`` per wall and band
        (then `bands` names the B centre frequencies, e.g. `OCTAVE_BANDS`).
    """
    size_np = np.asarray(size, float)
    if size_np.shape != (3,) or np.any(size_np <= 0):
        raise ValueError(f"`size` must be three positive lengths in metres; got {size!r}.")
    if (rt60 is None) == (absorption is None):
        raise ValueError("Give exactly one of `rt60` (seconds) and `absorption` (energy coefficients).")
    if rt60 is not None:
        if not np.isfinite(rt60) or rt60 <= 0:
            raise ValueError(f"`rt60` must be a positive number of seconds; got {rt60!r}.")
        alpha = np.full(6, float(absorption_from_rt60(size_np, rt60, method)))
        if alpha[0] >= 1.0:
            raise ValueError(f"RT60 {rt60} s is too short for a {size_np.tolist()} m room (absorption >= 1).")
    else:
        alpha = np.asarray(absorption, float)
        alpha = np.full(6, float(alpha)) if alpha.ndim == 0 else alpha
        if alpha.shape[0] != 6 or alpha.ndim > 2 or (alpha.ndim == 2 and alpha.shape[1] != len(bands)):
            raise ValueError(f"`absorption` must be a scalar, [6] or [6, B] with B = len(bands) = {len(bands)}; "
                             f"got shape {alpha.shape}.")
        if np.any(alpha < 0) or np.any(alpha >= 1):
            raise ValueError(f"`absorption` must lie in [0, 1); got values from {alpha.min()} to {alpha.max()}.")
    if alpha.ndim == 1 and bands:
        raise ValueError("`bands` applies only to [6, B] absorption.")
    corner_np = np.array([-size_np[0] / 2, -size_np[1] / 2, -0.75]) if corner is None else np.asarray(corner, float)
    return Room(jnp.asarray(corner_np, dtype), jnp.asarray(size_np, dtype), jnp.asarray(alpha, dtype), tuple(bands))


def rt60_of(room: Room, method: str = "eyring") -> jax.Array:
    """RT60 (s) of `room` by Sabine or Eyring from its area-weighted mean absorption: ``[]`` or ``[B]``."""
    areas = room.wall_areas
    alpha = room.absorption if room.absorption.ndim == 2 else room.absorption[:, None]
    mean = jnp.einsum("w,wb->b", areas, alpha) / jnp.sum(areas)
    if method == "sabine":
        equivalent = mean
    elif method == "eyring":
        equivalent = -jnp.log1p(-mean)
    else:
        raise ValueError(f"`method` must be 'sabine' or 'eyring'; got {method!r}.")
    rt = _SABINE * room.volume / (jnp.sum(areas) * equivalent)
    return rt if room.absorption.ndim == 2 else rt[0]


@functools.lru_cache(maxsize=64)
def image_indices(order: int) -> np.ndarray:
    """Image indices ``[I, 3]`` (one signed integer per axis) with ``sum |m| <= order``, direct path first.

    On an axis of length L, index m puts the image at ``m L + x`` (m even) or ``(m + 1) L - x``
    (m odd); it has ``|m|`` reflections on that axis.
    """
    if order < 0:
        raise ValueError(f"`order` must be >= 0; got {order}.")
    m = np.arange(-order, order + 1)
    grid = np.stack(np.meshgrid(m, m, m, indexing="ij"), -1).reshape(-1, 3)
    grid = grid[np.abs(grid).sum(1) <= order]
    return grid[np.lexsort((grid[:, 2], grid[:, 1], grid[:, 0], np.abs(grid).sum(1)))]


def _wall_hits(indices: np.ndarray) -> np.ndarray:
    """Reflections per wall ``[I, 6]`` (x-, x+, y-, y+, z-, z+) of image `indices` ``[I, 3]``."""
    up = np.where(indices > 0, (indices + 1) // 2, (-indices) // 2)
    low = np.abs(indices) - up
    return np.stack([low, up], -1).reshape(len(indices), 6)


def image_positions(room: Room, source: jax.Array, indices: np.ndarray) -> jax.Array:
    """Base-frame positions ``[I, 3]`` of the images of `source` ``[3]``."""
    x = room.to_room(source)
    even = (indices % 2 == 0)
    m = jnp.asarray(indices, source.dtype)
    relative = jnp.where(even, m * room.size[None, :] + x[None, :], (m + 1.0) * room.size[None, :] - x[None, :])
    return relative + room.corner[None, :]


def image_mirrors(indices: np.ndarray) -> np.ndarray:
    """Per-axis sign ``[I, 3]`` of each image (+1 even, -1 odd reflections): unfolds directions."""
    return np.where(indices % 2 == 0, 1.0, -1.0)


def image_reflection_gains(room: Room, indices: np.ndarray) -> jax.Array:
    """Product of wall reflection amplitudes per image: ``[B, I]`` (B = 1 for broadband)."""
    alpha = room.absorption if room.absorption.ndim == 2 else room.absorption[:, None]  # [6, B]
    log_beta = 0.5 * jnp.log1p(-alpha)
    return jnp.exp(jnp.einsum("iw,wb->bi", jnp.asarray(_wall_hits(indices), alpha.dtype), log_beta))


def complete_radius(room: Room, order: int) -> jax.Array:
    """Distance within which every image is of order <= `order` (m): a lower bound on the
    distance of any image of order `order` + 1, for a source and mic inside the room."""
    indices = image_indices(order + 1)
    shell = indices[np.abs(indices).sum(1) == order + 1]
    spans = jnp.maximum(jnp.asarray(np.abs(shell), room.size.dtype) - 1.0, 0.0) * room.size[None, :]
    return jnp.sqrt(jnp.min(jnp.sum(spans**2, axis=-1)))


def check_inside(room: Room, points, name: str, layout: str = "[C, 3]") -> None:
    """Eagerly refuse concrete `points` ``[..., 3]`` outside `room` (no-op on tracers)."""
    if isinstance(points, jax.core.Tracer) or isinstance(room.size, jax.core.Tracer):
        return
    p = np.asarray(points, float).reshape(-1, 3) - np.asarray(room.corner, float)
    size = np.asarray(room.size, float)
    outside = np.flatnonzero(np.any((p <= 0) | (p >= size), axis=1))
    if outside.size:
        lo = np.asarray(room.corner, float)
        raise ValueError(f"`{name}` {layout}: entries {outside.tolist()} lie outside the room "
                         f"(x, y, z from {lo.round(3).tolist()} to {(lo + size).round(3).tolist()} m), "
                         f"e.g. {(p[outside[0]] + lo).round(3).tolist()}.")
