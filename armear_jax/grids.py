"""Direction grids ``[G, 3]`` (unit vectors in the base frame) and angle helpers.

Azimuth is measured in the xy-plane from +x, counter-clockwise; radians inside the library,
degrees in [0, 360) at the user-facing edge.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import _checks
from armear_jax.numerics import safe_norm

__all__ = [
    "azimuth_ring",
    "icosphere",
    "unit_vector",
    "azimuth",
    "elevation",
    "wrap_angle",
    "wrap_radians",
    "wrap_degrees",
    "azimuth_error_deg",
    "angular_error",
    "azimuth_error",
]


def azimuth_ring(num: int = 360, elevation_deg: float = 0.0, dtype=jnp.float32) -> jax.Array:
    """``num`` directions evenly spaced in azimuth from 0 at a fixed elevation: ``[G, 3]``."""
    if num < 1:
        raise ValueError(f"`num` must be >= 1; got {num}.")
    az = 2.0 * np.pi * np.arange(num) / num
    el = np.deg2rad(elevation_deg)
    grid = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.full(num, np.sin(el))], -1)
    return jnp.asarray(grid, dtype)


def icosphere(subdivisions: int = 4, dtype=jnp.float32) -> jax.Array:
    """Near-uniform sphere: an icosahedron subdivided `subdivisions` times, ``[10 * 4**n + 2, 3]``.

    ``subdivisions=4`` gives 2,562 directions, about 4° apart.
    """
    if subdivisions < 0:
        raise ValueError(f"`subdivisions` must be >= 0; got {subdivisions}.")
    phi = (1.0 + 5.0**0.5) / 2.0
    vertices = [(-1, phi, 0), (1, phi, 0), (-1, -phi, 0), (1, -phi, 0), (0, -1, phi), (0, 1, phi),
                (0, -1, -phi), (0, 1, -phi), (phi, 0, -1), (phi, 0, 1), (-phi, 0, -1), (-phi, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
             (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
             (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    points = [np.asarray(v, float) / np.linalg.norm(v) for v in vertices]
    for _ in range(subdivisions):
        midpoint_index: dict[tuple[int, int], int] = {}

        def midpoint(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in midpoint_index:
                m = points[a] + points[b]
                points.append(m / np.linalg.norm(m))
                midpoint_index[key] = len(points) - 1
            return midpoint_index[key]

        new_faces = []
        for a, b, c in faces:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            new_faces += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new_faces
    return jnp.asarray(np.stack(points), dtype)


def unit_vector(azimuth_rad, elevation_rad=0.0) -> jax.Array:
    """Unit vector ``[..., 3]`` from azimuth and elevation in radians."""
    azimuth_rad, elevation_rad = jnp.broadcast_arrays(jnp.asarray(azimuth_rad), jnp.asarray(elevation_rad))
    ce = jnp.cos(elevation_rad)
    return jnp.stack([ce * jnp.cos(azimuth_rad), ce * jnp.sin(azimuth_rad), jnp.sin(elevation_rad)], -1)


def azimuth(vectors: jax.Array) -> jax.Array:
    """Azimuth in radians in [0, 2π) of ``[..., 3]`` vectors (0 for vectors on the z-axis)."""
    _checks.check_axis(vectors, -1, 3, "vectors", "[..., 3]", "x, y, z")
    return jnp.mod(jnp.arctan2(vectors[..., 1], vectors[..., 0]), 2.0 * jnp.pi)


def elevation(vectors: jax.Array) -> jax.Array:
    """Elevation in radians in [-π/2, π/2] of ``[..., 3]`` vectors."""
    _checks.check_axis(vectors, -1, 3, "vectors", "[..., 3]", "x, y, z")
    return jnp.arctan2(vectors[..., 2], safe_norm(vectors[..., :2]))


def wrap_angle(angle: jax.Array) -> jax.Array:
    """Wrap radians into [-π, π)."""
    return jnp.mod(angle + jnp.pi, 2.0 * jnp.pi) - jnp.pi


def wrap_radians(angle):
    """Host-side (NumPy) `wrap_angle`: radians of any shape into [-π, π), in the input's float dtype."""
    return np.mod(np.asarray(angle) + np.pi, 2 * np.pi) - np.pi


def wrap_degrees(angle):
    """Host-side (NumPy) degrees of any shape into [-180, 180), in the input's float dtype."""
    return np.mod(np.asarray(angle) + 180.0, 360.0) - 180.0


def azimuth_error_deg(estimate_deg, truth_deg):
    """Host-side (NumPy) absolute azimuth error in degrees, in [0, 180], wrapping around the circle; keeps the
    input's float dtype."""
    return np.abs((np.asarray(estimate_deg) - truth_deg + 180.0) % 360.0 - 180.0)


def azimuth_error(estimate_rad: jax.Array, truth_rad: jax.Array) -> jax.Array:
    """Absolute azimuth error in radians, in [0, π], wrapping around the circle."""
    return jnp.abs(wrap_angle(estimate_rad - truth_rad))


def angular_error(a: jax.Array, b: jax.Array) -> jax.Array:
    """Great-circle angle in radians between ``[..., 3]`` directions (any lengths)."""
    cross = safe_norm(jnp.cross(a, b))
    dot = jnp.sum(a * b, axis=-1)
    return jnp.arctan2(cross, dot)
