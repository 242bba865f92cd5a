"""Small grad-safe numerics shared by every module.

All functions are elementwise or act on the trailing matrix axes, so they work for any
leading batch shape and under `jax.jit`, `jax.vmap` and `jax.grad`. They never produce a
NaN gradient at zero, where the naive `jnp.abs`, `jnp.linalg.norm` or `a / b` would.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "abs_sq",
    "safe_sqrt",
    "safe_abs",
    "safe_norm",
    "safe_divide",
    "segment_closest_parameters",
    "segment_distance",
    "phase_normalise",
    "hermitian_part",
    "diagonal_load",
    "solve_hermitian_pd",
    "principal_generalised_eigenvector",
]

# Power iterations of `principal_generalised_eigenvector`: the direction error falls as (λ₂/λ₁)^k, so 40 steps
# reach float32 resolution for an eigenvalue gap of 1.6 or more (0.62⁴⁰ ≈ 5e-9).
POWER_ITERATIONS = 40


def _real_dtype(dtype):
    return jnp.real(jnp.zeros((), dtype)).dtype


def negligible(dtype) -> float:
    """Magnitude below which a value counts as zero: ``finfo(dtype).tiny ** (1/4)`` (3.3e-10 in float32,
    1.2e-77 in float64). Absolute, but far below any sample a converter delivers at any sensible gain, and
    chosen so that ``1 / x²`` and ``x^-3`` (the derivatives of a division and of ``rsqrt(x²)``) stay finite."""
    return float(np.finfo(_real_dtype(dtype)).tiny) ** 0.25


def tiny(dtype) -> float:
    """Smallest *relative* magnitude worth keeping for `dtype` (real or complex): ``100 * eps``.

    Relative: multiply it by the quantity's own scale before comparing (never compare a signal with it).
    """
    return 100.0 * float(jnp.finfo(_real_dtype(dtype)).eps)


def abs_sq(x: jax.Array) -> jax.Array:
    """``|x|**2`` for real or complex `x`, computed as ``(conj(x) * x).real`` (smooth everywhere)."""
    return jnp.real(jnp.conj(x) * x)


def safe_sqrt(x: jax.Array) -> jax.Array:
    """``sqrt(x)`` for ``x >= 0`` with a zero (not infinite) gradient at 0."""
    positive = x > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, x, jnp.ones_like(x))), jnp.zeros_like(x))


def safe_abs(x: jax.Array) -> jax.Array:
    """``|x|`` for real or complex `x`, exact, with a zero (not NaN) gradient at 0."""
    return safe_sqrt(abs_sq(x))


def safe_norm(x: jax.Array, axis: int = -1, keepdims: bool = False) -> jax.Array:
    """Euclidean norm along `axis`; 0 with a zero gradient at the origin (as `mjx.math.norm`)."""
    return safe_sqrt(jnp.sum(abs_sq(x), axis=axis, keepdims=keepdims))


def safe_divide(num: jax.Array, den: jax.Array, eps: float | None = None) -> jax.Array:
    """``num / den`` where ``|den| > eps``, 0 where the denominator vanishes (finite gradients).

    `eps` defaults to `negligible` (3.3e-10 in float32), so the quotient is exact for any denominator a
    signal of any level produces and its gradient stays finite; pass a larger `eps` only for a quantity
    whose scale you know.
    """
    eps = negligible(den.dtype) if eps is None else eps
    ok = abs_sq(den) > eps * eps
    quotient = num / jnp.where(ok, den, jnp.ones_like(den))
    return jnp.where(ok, quotient, jnp.zeros_like(quotient))


def phase_normalise(x: jax.Array) -> jax.Array:
    """PHAT weighting ``x / |x|`` for complex `x`, 0 at ``x = 0``, with bounded gradients, at any level.

    ``x * rsqrt(max(|x|², ε²))`` with ``ε = tiny(dtype) · rms(x)``, the RMS magnitude over all of `x`
    (1.2e-5 of it in float32; held constant under differentiation), and at least `negligible`: exact above
    ε, shrinking linearly to 0 below it, so the gradient never exceeds ``1 / ε``. Because ε scales with `x`,
    ``phase_normalise(g x)`` equals ``phase_normalise(x)`` for every gain g. Batch with `jax.vmap` to take the RMS per example.
    """
    power = jax.lax.stop_gradient(jnp.mean(abs_sq(x))) if x.size else jnp.zeros((), _real_dtype(x.dtype))
    floor = jnp.maximum(tiny(x.dtype) ** 2 * power, negligible(x.dtype) ** 2)
    return x * jax.lax.rsqrt(jnp.maximum(abs_sq(x), floor)).astype(x.dtype)


def hermitian_part(a: jax.Array) -> jax.Array:
    """``(A + A^H) / 2`` on the trailing two axes ``[..., C, C]``."""
    return 0.5 * (a + jnp.conj(jnp.swapaxes(a, -1, -2)))


def diagonal_load(a: jax.Array, relative: float = 1e-6, absolute: float = 0.0) -> jax.Array:
    """``A + (relative * tr(A) / C + absolute) I`` on ``[..., C, C]`` matrices.

    The relative term scales with the mean eigenvalue, so the loading means the same at any signal level;
    `absolute` (default 0) is for matrices of a known scale only. A matrix with zero trace (all zero, when
    PSD) is loaded with the identity instead, so it stays invertible with no constant that could dominate
    a small but genuine matrix. Both keep a PSD matrix positive definite.
    """
    c = a.shape[-1]
    trace = jnp.real(jnp.trace(a, axis1=-2, axis2=-1))
    load = relative * trace / c + absolute
    load = jnp.where(trace > np.finfo(trace.dtype).tiny, load, 1.0).astype(a.dtype)
    eye = jnp.broadcast_to(jnp.eye(c, dtype=a.dtype), a.shape)
    return a + load[..., None, None] * eye


def solve_hermitian_pd(a: jax.Array, b: jax.Array) -> jax.Array:
    """``A^-1 B`` for Hermitian positive-definite ``A [..., C, C]`` and ``B [..., C, K]``.

    Jacobi-equilibrated Gauss-Jordan elimination: with ``D = diag(A)^-1/2`` it solves the unit-diagonal
    ``(D A D) Y = D B`` and returns ``X = D Y``. The equilibration makes the result independent of A's
    absolute scale (an SCM summed over a long, loud recording and one of a short, quiet one give the same
    weights) and, for an HPD matrix, brings the condition number within a factor C of the best diagonal
    scaling (van der Sluis). The elimination loops over the C pivots (`lax.fori_loop`: one compiled step, so
    programs that solve many systems compile in seconds) and is vectorised over the batch, in
    plain JAX operations: no LAPACK custom call, so it vmaps, differentiates and runs the same on every
    backend (jax 0.10's CPU runtime can deadlock when two batched complex LAPACK solves run in one jitted
    program). No pivoting is needed: every Schur complement of an HPD matrix is HPD, so each pivot is real
    and positive; load the matrix (`diagonal_load`) so this holds in finite precision. The forward error
    is of the order of ``C · cond(D A D) · eps`` (tests/test_invariance.py checks it against
    a float64 NumPy solve at scales 1e-8 to 1e8).

    Reverse mode is implicit (``B̄ = A^-T X̄``, ``Ā = -B̄ Xᵀ``: one more solve) rather than through
    the C elimination steps, which made a gradient about 70 times the cost of the solve.
    Forward mode (`jax.jvp`) is not defined.
    """
    if a.shape[-1] != a.shape[-2] or a.shape[:-1] != b.shape[:-1]:
        raise ValueError(f"need A [..., C, C] and B [..., C, K]; got {tuple(a.shape)} and {tuple(b.shape)}.")
    return _solve(a, b)


def _gauss_jordan(a: jax.Array, b: jax.Array) -> jax.Array:
    """Unpivoted Gauss-Jordan on ``[A | B]``: each row's update ``r_i - a_ik r_k / a_kk`` and the pivot
    row's ``r_k / a_kk`` are computed separately, so no entry is ever rounded against a constant of
    another scale."""
    c = a.shape[-1]
    rows = jnp.arange(c)[:, None]  # [C, 1]

    def eliminate(k, augmented):  # [..., C, C + K]
        pivot_row = jax.lax.dynamic_slice_in_dim(augmented, k, 1, axis=-2)  # [..., 1, C + K]
        pivot_row = pivot_row / jax.lax.dynamic_slice_in_dim(pivot_row, k, 1, axis=-1)
        off_pivot = rows != k  # [C, 1]
        column = jax.lax.dynamic_slice_in_dim(augmented, k, 1, axis=-1)  # [..., C, 1]
        factor = jnp.where(off_pivot, column, jnp.zeros((), a.dtype))
        return jnp.where(off_pivot, augmented - factor * pivot_row, pivot_row)

    augmented = jax.lax.fori_loop(0, c, eliminate, jnp.concatenate([a, b], axis=-1))
    return augmented[..., :, c:]


def _equilibrated_solve(a: jax.Array, b: jax.Array) -> jax.Array:
    diagonal = jnp.real(jnp.diagonal(a, axis1=-2, axis2=-1))  # [..., C]
    positive = diagonal > jnp.finfo(diagonal.dtype).tiny
    scale = jnp.where(positive, jax.lax.rsqrt(jnp.where(positive, diagonal, 1.0)), 1.0).astype(a.dtype)  # D
    y = _gauss_jordan(scale[..., :, None] * a * scale[..., None, :], scale[..., :, None] * b)
    return scale[..., :, None] * y


@jax.custom_vjp
def _solve(a: jax.Array, b: jax.Array) -> jax.Array:
    return _equilibrated_solve(a, b)


def _solve_forward(a, b):
    x = _equilibrated_solve(a, b)
    return x, (a, x)


def _solve_backward(residuals, x_bar):
    a, x = residuals  # X = A^-1 B, so dX = A^-1 (dB - dA X); JAX's cotangents transpose without conjugation
    b_bar = _equilibrated_solve(jnp.swapaxes(a, -1, -2), x_bar)  # Aᵀ = conj(A) is HPD too
    return -b_bar @ jnp.swapaxes(x, -1, -2), b_bar


_solve.defvjp(_solve_forward, _solve_backward)


def segment_closest_parameters(a0: jax.Array, a1: jax.Array, b0: jax.Array,
                               b1: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(s, t)`` ``[...]`` in [0, 1]: the points ``a0 + s (a1 - a0)`` and ``b0 + t (b1 - b0)`` where segments
    ``a0-a1`` and ``b0-b1`` (``[..., 3]`` each) come closest; grad-safe (parallel and zero-length segments too)."""
    u, v, w = a1 - a0, b1 - b0, a0 - b0
    a, b, c = jnp.sum(u * u, -1), jnp.sum(u * v, -1), jnp.sum(v * v, -1)
    d, e = jnp.sum(u * w, -1), jnp.sum(v * w, -1)
    den = a * c - b * b
    s = jnp.clip(jnp.where(den > 1e-12, (b * e - c * d) / jnp.where(den > 1e-12, den, 1.0), 0.0), 0.0, 1.0)
    t = jnp.clip((b * s + e) / jnp.maximum(c, 1e-12), 0.0, 1.0)
    s = jnp.clip((b * t - d) / jnp.maximum(a, 1e-12), 0.0, 1.0)
    return s, t


def segment_distance(a0: jax.Array, a1: jax.Array, b0: jax.Array, b1: jax.Array) -> jax.Array:
    """Shortest distance between segments ``a0-a1`` and ``b0-b1`` (``[..., 3]`` each), grad-safe."""
    s, t = segment_closest_parameters(a0, a1, b0, b1)
    return safe_norm((a0 - b0) + s[..., None] * (a1 - a0) - t[..., None] * (b1 - b0), axis=-1)


def principal_generalised_eigenvector(a: jax.Array, b: jax.Array,
                                      iterations: int = POWER_ITERATIONS) -> tuple[jax.Array, jax.Array]:
    """Principal eigenpair of the Hermitian-definite pencil ``A e = λ B e`` on ``[..., C, C]`` matrices.

    `a` Hermitian positive semi-definite, `b` Hermitian positive definite (load it, `diagonal_load`). Returns
    ``e [..., C]`` normalised to ``eᴴ B e = 1`` (the phase is arbitrary) and the largest eigenvalue ``λ [...]``.

    Power iteration on ``M = B⁻¹ A`` (similar to the Hermitian ``B^-1/2 A B^-1/2``, so its eigenvalues are real
    and ``>= 0``), started from the column of M of largest norm (never orthogonal to the principal
    eigenvector unless that is degenerate). Plain JAX operations, no LAPACK eigensolver: it vmaps, differentiates
    and runs the same on every backend (see `solve_hermitian_pd`). Where ``A = 0`` the result is ``e = 0``,
    ``λ = 0`` rather than a NaN. When the two largest eigenvalues are close, e is some unit vector of their span,
    whose Rayleigh quotient is still within ``(λ₂/λ₁)^(2k)`` of λ₁.
    """
    if a.shape != b.shape or a.shape[-1] != a.shape[-2]:
        raise ValueError(f"need A and B [..., C, C] of one shape; got {tuple(a.shape)} and {tuple(b.shape)}.")
    m = solve_hermitian_pd(b, a)  # [..., C, C]
    strongest = jnp.argmax(jnp.sum(abs_sq(m), axis=-2), axis=-1)  # [...]
    start = jnp.take_along_axis(m, strongest[..., None, None], axis=-1)[..., 0]  # [..., C]

    def unit(x):  # any scale: the eigenvalues are ratios of the two matrices, so no absolute floor applies
        norm = safe_norm(x)
        return x * jnp.where(norm > 0, 1.0 / jnp.where(norm > 0, norm, 1.0), 0.0)[..., None].astype(x.dtype)

    x = jax.lax.fori_loop(0, iterations, lambda _, v: unit(jnp.einsum("...cd,...d->...c", m, v)), unit(start))
    b_norm = jnp.real(jnp.einsum("...c,...cd,...d->...", jnp.conj(x), b, x))
    e = x * jnp.where(b_norm > 0, jax.lax.rsqrt(jnp.where(b_norm > 0, b_norm, 1.0)), 0.0)[..., None].astype(x.dtype)
    return e, jnp.real(jnp.einsum("...c,...cd,...d->...", jnp.conj(e), a, e))
