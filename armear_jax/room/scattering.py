"""Scattering and diffraction by rigid bodies (the arm's links), per sound path and frequency.

Each link is a rigid sphere of the link's radius that slides along the link's axis: for a path from a
(image) source s to a mic m, its centre is the point of the link's axis segment closest to the segment
m-s, where the path passes the link. The sphere's exact point-source solution (docs/realism.md §6, (S1))
gives the total field at the mic relative to the free field, with ``e^{+jωt}`` and outgoing
``h_n = j_n - j y_n``:

    S = 1 + j k R e^{jkR} Σ_n (2n+1) c_n (h_n(k r_s) / h_n(ka)) (h_n(k r) / h_n(ka)) P_n(cos γ),
    c_n = j_n'(ka) h_n(ka)² / h_n'(ka),

R = |m - s|, r = |m - o|, r_s = |s - o|, γ the angle at the centre o. The factors of the links multiply
(single scattering by each body). A mic sits outside every body: where a link's radius would reach a mic
(its own mount), the radius shrinks to 2 mm under the mic.

Numerics: everything is computed from bounded ratios, in the working dtype, jit- and grad-safe at any
frequency: ``R_n(y) = h_n(y) / h_{n-1}(y)`` by the (stable) upward recursion of the Hankel functions,
``ρ_n(x) = j_n(x) / j_{n-1}(x)`` by the downward continued fraction (Miller), ``j_n h_n`` as a product
of ``ρ_m R_m`` (each about (2m-1)/(2m+1)), and the series' large phases combined before the exponential.

Shapes: mics ``[C, 3]``, sources ``[E, 3]``, links ``[K]``, frequencies ``[F]``; factors ``[F, C, E]``.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from armear_jax.numerics import safe_norm, segment_closest_parameters, segment_distance
from armear_jax.steering import SPEED_OF_SOUND

__all__ = ["Scatterers", "sphere_scattering", "scattering_factor", "series_terms", "SHRINK_UNDER_MIC_M"]

SHRINK_UNDER_MIC_M = 0.002  # a body's radius stops this far under a mic that rides on it
_EXTRA_TERMS = 12  # series terms beyond k a: the tail decays like (ka)^n / (2n-1)!!
_MILLER_START = 30  # Miller's downward recursion starts this many orders above the last term


class Scatterers(eqx.Module):
    """Rigid links as spheres sliding along their axes: axis segments `start`, `end` ``[K, 3]`` (m) and
    `radius` ``[K]`` (m); images up to reflection `order` are scattered (the direct path is order 0).
    `max_radius` (m, static) bounds the radii for the series length when they are traced (default 0.1 m)."""

    start: jax.Array
    end: jax.Array
    radius: jax.Array
    order: int = eqx.field(static=True, default=1)
    max_radius: float | None = eqx.field(static=True, default=None)


def series_terms(max_frequency: float, max_radius: float, speed_of_sound: float = SPEED_OF_SOUND) -> int:
    """Terms of the sphere series that reach 1e-4 of the leading one up to `max_frequency` Hz for spheres of
    `max_radius` m: ``ceil(k a) + 12``."""
    return int(math.ceil(2.0 * math.pi * max_frequency / speed_of_sound * max_radius)) + _EXTRA_TERMS


def _rigid_coefficients(x: jax.Array, terms: int) -> jax.Array:
    """``c_n = j_n'(x) h_n(x)² / h_n'(x)`` ``[terms, ...]`` (complex) for n = 0 .. terms - 1, x = k a > 0.

    With ``s_n = x^n / (2n+1)!!`` (the small-x size of j_n), the scaled ``ĵ_n = j_n / s_n`` and
    ``ŷ_n = y_n s_n`` stay O(1) to O(1/x): ĵ by Miller's downward recursion
    ``ĵ_{n-1} = ĵ_n - x² ĵ_{n+1} / ((2n+1)(2n+3))``, normalised by ``Σ (2n+1) j_n² = 1`` (no division by a
    j_n that may vanish), ŷ by the stable upward ``ŷ_{n+1} = ((2n+1) ŷ_n - x² ŷ_{n-1} / (2n+1)) / (2n+3)``.
    Then ``c_n = J' (σ ĵ - j ŷ)² / (σ J' - j Y')`` with ``σ = s_n²`` (it may underflow to 0), ``J' = x j_n' / s_n
    = (2n+1) ĵ_{n-1} - (n+1) ĵ_n`` and ``Y' = x s_n y_n' = x² ŷ_{n-1} / (2n+1) - (n+1) ŷ_n``.
    """
    top = terms + _MILLER_START

    def down(carry, n):  # carry (ĵ_{n+1}, ĵ_n) -> ĵ_{n-1}
        upper, current = carry
        lower = current - x * x * upper / ((2.0 * n + 1.0) * (2.0 * n + 3.0))
        return (current, lower), lower

    start = (jnp.zeros_like(x), jnp.ones_like(x))  # ĵ_{top+1}, ĵ_top
    _, lowers = jax.lax.scan(down, start, jnp.arange(top, 0, -1, dtype=x.dtype))  # ĵ_{top-1} .. ĵ_0
    full = jnp.concatenate([lowers[::-1], start[1][None]])  # [top + 1, ...] n = 0 .. top, unnormalised

    def size(s_prev, n):  # s_n = s_{n-1} x / (2n+1)
        s_n = s_prev * x / (2.0 * n + 1.0)
        return s_n, s_n

    _, sizes = jax.lax.scan(size, jnp.ones_like(x), jnp.arange(1, top + 1, dtype=x.dtype))
    sizes = jnp.concatenate([jnp.ones_like(x)[None], sizes])  # [top + 1, ...] n = 0 .. top
    orders_all = jnp.arange(top + 1, dtype=x.dtype).reshape((-1,) + (1,) * x.ndim)
    norm = jnp.sqrt(jnp.sum((2.0 * orders_all + 1.0) * (sizes * full) ** 2, axis=0))[None]
    j0, j1_hat = jnp.sin(x) / x, 3.0 * (jnp.sin(x) / (x * x) - jnp.cos(x) / x) / x
    sign = jnp.where(full[0] * j0 + full[1] * j1_hat * sizes[1] ** 2 >= 0.0, 1.0, -1.0)[None]
    j_hat = full[: terms + 1] * (sign / norm)

    y0_hat = -jnp.cos(x) / x
    y1_hat = (-jnp.cos(x) / (x * x) - jnp.sin(x) / x) * x / 3.0

    def up(carry, n):  # carry (ŷ_{n-1}, ŷ_n) -> ŷ_{n+1}
        previous, current = carry
        following = ((2.0 * n + 1.0) * current - x * x * previous / (2.0 * n + 1.0)) / (2.0 * n + 3.0)
        return (current, following), following

    _, uppers = jax.lax.scan(up, (y0_hat, y1_hat), jnp.arange(1, terms - 1, dtype=x.dtype))
    y_hat = jnp.concatenate([y0_hat[None], y1_hat[None], uppers])[:terms]  # [terms, ...]

    n = jnp.arange(terms, dtype=x.dtype).reshape((-1,) + (1,) * x.ndim)
    x = x[None]
    y1_hat = y1_hat[None]
    sigma = sizes[:terms] ** 2
    jh, jm = j_hat[:terms], j_hat[1 : terms + 1]
    jl = jnp.concatenate([jnp.zeros_like(x), j_hat[: terms - 1]])  # ĵ_{n-1} (unused at n = 0)
    yl = jnp.concatenate([jnp.zeros_like(x), y_hat[: terms - 1]])
    j_prime = jnp.where(n < 0.5, -x * x * jm / 3.0, (2.0 * n + 1.0) * jl - (n + 1.0) * jh)
    y_prime = jnp.where(n < 0.5, -3.0 * y1_hat, x * x * yl / (2.0 * n + 1.0) - (n + 1.0) * y_hat)
    cplx = jax.lax.complex
    zero = jnp.zeros_like(sigma)
    hankel = cplx(sigma * jh, -y_hat)  # s_n h_n
    return cplx(j_prime, zero) * hankel * hankel / cplx(sigma * j_prime, -y_prime)


def sphere_scattering(k: jax.Array, radius: jax.Array, mic: jax.Array, source: jax.Array, centre: jax.Array,
                      terms: int) -> jax.Array:
    """Total over free-field pressure ``[F, ...]`` at `mic` from a point `source` beside a rigid sphere.

    `k` ``[F]`` wavenumbers (rad/m); `radius` ``[...]``; `mic`, `source`, `centre` ``[..., 3]`` broadcast
    together; `terms` the number of series terms (`series_terms`). Mic and source distances from the centre
    are held at least at the radius.
    """
    shape = jnp.broadcast_shapes(mic.shape[:-1], source.shape[:-1], centre.shape[:-1], jnp.shape(radius))
    mic, source, centre = (jnp.broadcast_to(v, shape + (3,)) for v in (mic, source, centre))
    k = jnp.maximum(k, jnp.asarray(1e-3, k.dtype))  # f = 0 is taken at 0.05 Hz: the static limit
    k = k.reshape(k.shape + (1,) * len(shape))  # [F, 1, ...]
    # the coefficients depend on k a only: computed at the radius' own shape, then broadcast
    radius = jnp.reshape(radius, (1,) * (len(shape) - jnp.ndim(radius)) + jnp.shape(radius))
    coefficients = _rigid_coefficients(k * radius[None], terms)  # [N, F, ...radius dims]
    coefficients = jnp.broadcast_to(coefficients, coefficients.shape[:2] + shape)
    radius = jnp.broadcast_to(radius, shape)
    to_mic, to_source = mic - centre, source - centre
    r = jnp.maximum(safe_norm(to_mic, axis=-1), radius)
    r_s = jnp.maximum(safe_norm(to_source, axis=-1), radius)
    distance = safe_norm(mic - source, axis=-1)
    cos_gamma = jnp.clip(jnp.sum(to_mic * to_source, axis=-1) / (r * r_s), -1.0, 1.0)[None]
    distance, r, r_s, radius = distance[None], r[None], r_s[None], radius[None]
    x, y_mic, y_source = k * radius, k * r, k * r_s  # [F, ...]

    cplx = jax.lax.complex
    zero = jnp.zeros_like(x)
    as_complex = (lambda v: cplx(v, zero))  # noqa: E731  (strict promotion: explicit casts)
    inv_x, inv_mic, inv_source = as_complex(1.0 / x), as_complex(1.0 / y_mic), as_complex(1.0 / y_source)
    cos_gamma = jnp.broadcast_to(cos_gamma, x.shape)

    def step(carry, inputs):  # adds term n >= 1; R_n(y) = h_n(y) / h_{n-1}(y) = (2n-1)/y - 1/R_{n-1}(y)
        total, rx, rm, rs, prod_m, prod_s, p_prev, p_curr = carry
        n, c = inputs
        odd = as_complex(jnp.full_like(x, 2 * n - 1))
        rx, rm, rs = (odd * inv - 1.0 / ratio for inv, ratio in ((inv_x, rx), (inv_mic, rm), (inv_source, rs)))
        prod_m, prod_s = prod_m * (rm / rx), prod_s * (rs / rx)  # h_n(y) / h_n(x) over h_0(y) / h_0(x)
        p_next = jnp.where(n < 1.5, cos_gamma, ((2 * n - 1) * cos_gamma * p_curr - (n - 1) * p_prev) / n)
        total = total + as_complex((2 * n + 1) * p_next) * c * prod_m * prod_s
        return (total, rx, rm, rs, prod_m, prod_s, p_curr, p_next), None

    ones = cplx(jnp.ones_like(x), zero)
    p0 = jnp.ones_like(x)
    r0 = cplx(zero, jnp.ones_like(x))  # R_0 = j makes the recursion give R_1 = 1/y + j at n = 1
    carry = (coefficients[0], r0, r0, r0, ones, ones, p0, p0)  # the n = 0 term: P_0 = 1, products 1
    orders = jnp.arange(1, terms, dtype=x.dtype)
    (total, *_), _ = jax.lax.scan(step, carry, (orders, coefficients[1:]))
    # j k R e^{jkR} h_0(k r_s) h_0(k r) / h_0(ka)²: the phases combined, k (R - r - r_s + 2a) <= 2 k a
    phase = k * (distance - r - r_s + 2.0 * radius)
    prefactor = k * distance * (x / y_mic) * (x / y_source)
    return 1.0 + cplx(-prefactor * jnp.sin(phase), prefactor * jnp.cos(phase)) * total


def scattering_factor(scatterers: Scatterers, mics: jax.Array, sources: jax.Array, freqs,
                      speed_of_sound: float = SPEED_OF_SOUND) -> jax.Array:
    """Complex factors ``[F, C, E]`` by which the links change each free-field path from `sources` ``[E, 3]``
    (e.g. the early images) to `mics` ``[C, 3]`` at `freqs` ``[F]`` Hz: the product over links of
    `sphere_scattering`; differentiable in the mic, source and link positions (so in the joint angles)."""
    freqs_np = None if isinstance(freqs, jax.core.Tracer) else np.asarray(freqs)
    f_max = float(np.max(freqs_np)) if freqs_np is not None else 8000.0
    radius_np = None if isinstance(scatterers.radius, jax.core.Tracer) else np.asarray(scatterers.radius)
    if scatterers.max_radius is not None:
        a_max = scatterers.max_radius
    else:
        a_max = float(np.max(radius_np)) if radius_np is not None else 0.1
    terms = series_terms(f_max, a_max, speed_of_sound)
    k = 2.0 * jnp.pi * jnp.asarray(freqs, mics.dtype) / speed_of_sound  # [F]
    start, end = scatterers.start.astype(mics.dtype), scatterers.end.astype(mics.dtype)
    m = mics[:, None, None, :]  # [C, 1, 1, 3]
    s = sources[None, :, None, :]  # [1, E, 1, 3]
    _, along = segment_closest_parameters(m, s, start[None, None], end[None, None])  # [C, E, K]
    centre = start[None, None] + along[..., None] * (end - start)[None, None]  # where each path passes each link
    clearance = segment_distance(mics[:, None, :], mics[:, None, :], start[None], end[None])  # [C, K]
    radius = jnp.minimum(scatterers.radius.astype(mics.dtype)[None, :], clearance - SHRINK_UNDER_MIC_M)
    # the bodies' sizes are constants: no gradient through the series coefficients (a mic's clearance from its
    # own link does not change with the joint angles)
    radius = jax.lax.stop_gradient(jnp.maximum(radius, 1e-3))[:, None, :]  # [C, 1, K]
    factor = sphere_scattering(k, radius, m, s, centre, terms)  # [F, C, E, K]
    return jnp.prod(factor, axis=-1)
