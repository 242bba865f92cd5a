"""Exact scattering series for one rigid sphere and one infinite rigid cylinder (plain NumPy/SciPy oracle).

Over 350 lines because it is one self-contained oracle: the sphere and cylinder series share the conventions and
the truncation rule documented here, and stay in one file apart from the simulator they check.

Written for clarity and independence from the JAX simulator, never for speed: no JAX, explicit series.

Conventions
-----------
* Time dependence ``e^{+jωt}`` (engineering convention, as the rest of the toolkit: a delay ``τ`` is the
  factor ``e^{-jωτ}``).  Under it an *outgoing* wave is ``e^{-jkr}`` and

  - the free-field point source (``∇²G + k²G = -δ(x - s)``) is ``G = e^{-jkR} / (4πR)``, ``R = |x - s|``;
  - the free-field line source in 2-D is ``G₂ = -(j/4) H₀⁽²⁾(kR)``;
  - a plane wave travelling along the unit vector ``d`` is ``e^{-jk d·x}``;
  - the outgoing radial functions are the Hankel functions *of the second kind*:
    ``h_n(x) = h_n⁽²⁾(x) = j_n(x) - j y_n(x)`` (spherical) and ``H_m(x) = H_m⁽²⁾(x) = J_m(x) - j Y_m(x)``
    (cylindrical), with ``h_n⁽²⁾(x) ~ j^{n+1} e^{-jx}/x`` and ``H_m⁽²⁾(x) ~ √(2/(πx)) e^{-j(x - mπ/2 - π/4)}``.

  The ``e^{-iωt}`` literature (Bowman, Senior & Uslenghi; Morse & Feshbach) writes the complex conjugates:
  ``e^{+ikR}/(4πR)``, ``h_n⁽¹⁾``, ``H_m⁽¹⁾``.
* Lengths in metres, ``k = ω/c`` in rad/m (real, > 0); :func:`wavenumber` converts from hertz with the speed of
  sound as a parameter (default 343 m/s).
* The sphere (radius ``a``) is centred at the origin; the cylinder (radius ``a``) has its axis on the z axis.
  "Rigid" is the Neumann condition ``∂p/∂n = 0`` on the surface (zero normal particle velocity).
* Every function returns complex pressure and accepts a batch of receivers (last axis = coordinates). Each
  takes ``component``: ``"total"`` (default) = ``"incident"`` + ``"scattered"``; ``"incident"`` is the closed
  form of the incident field; ``"incident_series"`` is the same incident field summed as a partial-wave series
  by the same code as the scattered term (a check of the expansions, independent of the boundary condition).
  The total is the closed-form incident field plus the scattered series, so it stays accurate near the source.

Series truncation: orders are added in blocks until ``n ≥ x + 4 x^{1/3} + 10`` (``x`` the largest argument
whose functions still oscillate: ``ka``, or ``k min(r, r_s)`` for a regular expansion) *and* the bound
``(2n+1)|term_n|`` (``|P_n| ≤ 1``) of the last four orders is below ``tol`` times the field scale at every
receiver. A block with non-finite values (Hankel overflow at very high order, e.g. a source almost touching the
sphere at low ``ka``) or no convergence by ``max_order`` raises instead of returning a wrong number.

References: J. J. Bowman, T. B. A. Senior, P. L. E. Uslenghi, *Electromagnetic and Acoustic Scattering by
Simple Shapes* (1969), ch. 2 (cylinder) and ch. 10 (sphere); P. M. Morse & K. U. Ingard, *Theoretical
Acoustics* (1968), §8.1-8.2; R. O. Duda & W. L. Martens, "Range dependence of the response of a spherical head
model", JASA 104(5), 3048-3058 (1998).
"""

from __future__ import annotations

import numpy as np
from scipy import special

__all__ = [
    "SPEED_OF_SOUND",
    "wavenumber",
    "free_field_point_source",
    "free_field_line_source",
    "rigid_sphere_point_source",
    "rigid_sphere_plane_wave",
    "rigid_cylinder_plane_wave",
    "rigid_cylinder_line_source",
]

SPEED_OF_SOUND = 343.0
_COMPONENTS = ("total", "scattered", "incident", "incident_series")


def wavenumber(frequency, speed_of_sound: float = SPEED_OF_SOUND):
    """``k = 2πf / c`` in rad/m for `frequency` in Hz."""
    return 2.0 * np.pi * np.asarray(frequency, float) / speed_of_sound


# ---------------------------------------------------------------------------------------------- radial functions


def spherical_hankel2(n, x, derivative: bool = False):
    """Outgoing (for ``e^{+jωt}``) spherical Hankel function ``h_n⁽²⁾(x) = j_n(x) - j y_n(x)`` or its derivative."""
    return special.spherical_jn(n, x, derivative) - 1j * special.spherical_yn(n, x, derivative)


def _sphere_rigid_coefficient(n, ka):
    """``c_n = -j_n'(ka) / h_n⁽²⁾'(ka)``: scattered amplitude per unit regular amplitude (rigid sphere)."""
    return -special.spherical_jn(n, ka, True) / spherical_hankel2(n, ka, True)


def _cylinder_rigid_coefficient(m, ka):
    """``c_m = -J_m'(ka) / H_m⁽²⁾'(ka)``: scattered amplitude per unit regular amplitude (rigid cylinder)."""
    return -special.jvp(m, ka) / special.h2vp(m, ka)


# ---------------------------------------------------------------------------------------------- series engine


def _min_order(x) -> int:
    x = float(np.max(x))
    return int(np.ceil(x + 4.0 * np.cbrt(x) + 10.0))


def _sum_series(term_block, scale, n_min: int, tol: float, max_order: int, block: int = 32, orders=None):
    """Sum ``Σ_n term(n)`` over receivers with adaptive truncation.

    `term_block(n)` gets an integer array ``n[N]`` and returns ``(terms[N, P], bounds[N, P])`` with ``bounds``
    an upper bound of ``|term|`` independent of the angular factor. `orders` (default ``lambda s, e: range``)
    maps a block to its orders (the cylinder sums ``m = ±n`` together). Stops once ``n ≥ n_min`` and the last
    four bounds are below ``tol · (|sum| + scale)`` at every receiver.
    """
    total = np.zeros_like(scale, dtype=complex)
    start = 0
    while start <= max_order:
        n = np.arange(start, start + block)
        terms, bounds = term_block(n)
        if not (np.all(np.isfinite(terms)) and np.all(np.isfinite(bounds))):
            raise FloatingPointError(
                f"scattering series overflowed at orders {start}..{start + block - 1} before converging "
                "(source or receiver too close to the scatterer for double precision)"
            )
        total = total + terms.sum(axis=0)
        stop = start + block
        if stop >= n_min and np.all(bounds[-4:] <= tol * (np.abs(total) + scale)):
            return total
        start = stop
    raise RuntimeError(f"scattering series did not converge by order {max_order}")


def _as_points(x, dim: int, name: str):
    x = np.asarray(x, float)
    if x.shape[-1:] != (dim,):
        raise ValueError(f"{name} must have shape [..., {dim}], got {x.shape}")
    return x


def _check_component(component: str):
    if component not in _COMPONENTS:
        raise ValueError(f"component must be one of {_COMPONENTS}, got {component!r}")


def _check_outside(r, a, name: str):
    if np.any(r < a * (1.0 - 1e-12)):
        raise ValueError(f"{name} must lie on or outside the scatterer (|{name}| >= a = {a})")


def _source_and_receivers(source, receiver, a, dim: int, names: tuple[str, str]):
    """Validated ``(receiver [..., dim], source [dim], |receiver| [...], |source|)`` for a source outside the
    scatterer of radius `a` and receivers on or outside it."""
    source_name, receiver_name = names
    receiver = _as_points(receiver, dim, receiver_name)
    source = _as_points(source, dim, source_name)
    if source.shape != (dim,):
        raise ValueError(f"{source_name} must be one point [{dim}]")
    r, r_s = np.linalg.norm(receiver, axis=-1), float(np.linalg.norm(source))
    if not r_s > a:
        raise ValueError(f"the source must lie outside the scatterer (|{source_name}| > a)")
    _check_outside(r, a, receiver_name)
    return receiver, source, r, r_s


# ---------------------------------------------------------------------------------------------- free fields


def free_field_point_source(k, source, receiver):
    """``G = e^{-jkR} / (4πR)``, ``R = |receiver - source|`` (the unit point source for ``e^{+jωt}``)."""
    R = np.linalg.norm(_as_points(receiver, 3, "receiver") - _as_points(source, 3, "source"), axis=-1)
    return np.exp(-1j * k * R) / (4.0 * np.pi * R)


def free_field_line_source(k, source_xy, receiver_xy):
    """``G₂ = -(j/4) H₀⁽²⁾(kR)``, the unit line source along z for ``e^{+jωt}`` (``∇²G₂ + k²G₂ = -δ²``)."""
    R = np.linalg.norm(_as_points(receiver_xy, 2, "receiver_xy") - _as_points(source_xy, 2, "source_xy"), axis=-1)
    return -0.25j * special.hankel2(0, k * R)


# ---------------------------------------------------------------------------------------------- sphere


def rigid_sphere_point_source(k, a, source, receiver, *, component: str = "total", tol: float = 1e-12,
                              max_order: int = 2000):
    """Pressure at `receiver` [..., 3] from a unit point source at `source` [3] beside a rigid sphere.

    The sphere has radius `a`, centre at the origin; ``|source| > a`` and ``|receiver| ≥ a`` (on the surface
    allowed). The source alone radiates ``e^{-jkR}/(4πR)`` (``e^{+jωt}``).

    Derivation. With ``γ`` the angle between source and receiver seen from the centre, ``r = |receiver|``,
    ``r_s = |source|``, the addition theorem for the free field reads

        e^{-jkR} / (4πR) = (-jk / 4π) Σ_{n≥0} (2n+1) j_n(k r_<) h_n⁽²⁾(k r_>) P_n(cos γ),

    ``r_< = min(r, r_s)``, ``r_> = max(r, r_s)`` (n = 0 at r_< = 0 gives ``-jk · j e^{-jkr}/(kr) / 4π``, the
    source itself). Near the sphere (``r < r_s``) each order is a regular wave of amplitude
    ``(-jk/4π)(2n+1) h_n(k r_s) P_n`` times ``j_n(kr)``; the scatterer adds an outgoing wave ``c_n h_n(kr)`` per
    unit regular amplitude, and ``∂/∂r [j_n(kr) + c_n h_n(kr)] = 0`` at ``r = a`` gives
    ``c_n = -j_n'(ka) / h_n'(ka)``. Hence

        p_scat = (-jk / 4π) Σ_n (2n+1) c_n h_n⁽²⁾(k r_s) h_n⁽²⁾(k r) P_n(cos γ),   p = G + p_scat,

    valid for every ``r ≥ a`` (also beyond the source, by analytic continuation; symmetric in r and r_s, hence
    reciprocal). On the surface, the Wronskian ``j_n h_n⁽²⁾' - j_n' h_n⁽²⁾ = -j/x²`` collapses the total to

        p(r = a) = -1/(4π k a²) Σ_n (2n+1) h_n⁽²⁾(k r_s) / h_n⁽²⁾'(ka) P_n(cos γ),

    which, divided by the free field at the centre ``e^{-jk r_s}/(4π r_s)``, is Duda & Martens' (1998) head
    transfer function ``-(ρ/μ) e^{jμρ} Σ (2n+1) P_n h_n(μρ)/h_n'(μ)``, ``μ = ka``, ``ρ = r_s/a``, here written
    for ``e^{+jωt}`` (their printed form differs by this conjugation of convention).

    `component`: "total", "scattered", "incident" (closed-form ``G``) or "incident_series" (the addition
    theorem above, summed; converges like ``(r_</r_>)^n``, so only for points not close to the source).
    """
    _check_component(component)
    receiver, source, r, r_s = _source_and_receivers(source, receiver, a, 3, ("source", "receiver"))
    incident = free_field_point_source(k, source, receiver)
    if component == "incident":
        return incident

    shape = r.shape
    r = r.reshape(-1)
    mu = np.clip((receiver.reshape(-1, 3) @ source) / (r * r_s), -1.0, 1.0)
    scale = np.abs(incident).reshape(-1)
    series = component == "incident_series"
    r_lt, r_gt = np.minimum(r, r_s), np.maximum(r, r_s)

    def term_block(n):
        nn = n[:, None]
        if series:  # regular expansion of the free field
            radial = special.spherical_jn(nn, k * r_lt[None]) * spherical_hankel2(nn, k * r_gt[None])
        else:  # outgoing wave scattered by the rigid sphere
            radial = _sphere_rigid_coefficient(nn, k * a) * spherical_hankel2(nn, k * r_s) * spherical_hankel2(
                nn, k * r[None])
        amp = (-1j * k / (4.0 * np.pi)) * (2 * nn + 1) * radial
        return amp * special.eval_legendre(nn, mu[None]), np.abs(amp)

    n_min = _min_order(k * r_lt) if series else _min_order(k * a)
    scattered = _sum_series(term_block, scale, n_min, tol, max_order).reshape(shape)
    return scattered if series or component == "scattered" else incident + scattered


def rigid_sphere_plane_wave(k, a, direction, receiver, *, component: str = "total", tol: float = 1e-12,
                            max_order: int = 2000):
    """Pressure at `receiver` [..., 3] (``|receiver| ≥ a``) for the plane wave ``e^{-jk d·x}`` on a rigid sphere.

    `direction` [3] is the propagation direction ``d`` (normalised here): the wave travels *along* ``d``, so the
    lit pole is ``-a d`` and the shadow pole (where the Poisson/Arago spot forms) is ``+a d``. The incident wave
    has unit amplitude and zero phase at the centre. With ``θ`` the angle between ``d`` and the receiver,

        e^{-jk d·x} = Σ_n (2n+1) (-j)^n j_n(kr) P_n(cos θ),
        p_scat      = Σ_n (2n+1) (-j)^n c_n h_n⁽²⁾(kr) P_n(cos θ),   c_n = -j_n'(ka) / h_n⁽²⁾'(ka),

    and on the surface (Wronskian) ``p(a, θ) = -j/(ka)² Σ_n (2n+1) (-j)^n P_n(cos θ) / h_n⁽²⁾'(ka)``. This is the
    limit ``r_s → ∞`` of :func:`rigid_sphere_point_source` with the source at ``-r_s d``, divided by the free
    field at the centre (``h_n(k r_s) → j^{n+1} e^{-jk r_s}/(k r_s)`` and ``P_n(-μ) = (-1)^n P_n(μ)``).
    Low ``ka``: ``p(a, θ) ≈ 1 - (3/2) j ka cos θ`` (potential flow) and far away
    ``p_scat ≈ -(k²a³/3r)(1 - (3/2) cos θ) e^{-jkr}`` (Rayleigh).
    """
    _check_component(component)
    receiver = _as_points(receiver, 3, "receiver")
    d = np.asarray(direction, float)
    if d.shape != (3,) or not np.linalg.norm(d) > 0:
        raise ValueError("direction must be a non-zero vector [3]")
    d = d / np.linalg.norm(d)
    r = np.linalg.norm(receiver, axis=-1)
    _check_outside(r, a, "receiver")
    incident = np.exp(-1j * k * (receiver @ d))
    if component == "incident":
        return incident

    shape = r.shape
    r = r.reshape(-1)
    mu = np.clip((receiver.reshape(-1, 3) @ d) / r, -1.0, 1.0)
    series = component == "incident_series"

    def term_block(n):
        nn = n[:, None]
        if series:
            radial = special.spherical_jn(nn, k * r[None])
        else:
            radial = _sphere_rigid_coefficient(nn, k * a) * spherical_hankel2(nn, k * r[None])
        amp = (2 * nn + 1) * (-1j) ** nn * radial
        return amp * special.eval_legendre(nn, mu[None]), np.abs(amp)

    n_min = _min_order(k * r) if series else _min_order(k * a)
    scattered = _sum_series(term_block, np.ones_like(r), n_min, tol, max_order).reshape(shape)
    return scattered if series or component == "scattered" else incident + scattered


# ---------------------------------------------------------------------------------------------- cylinder


def _cylinder_series(k, a, r, phi, amplitude, series, r_lt, tol, max_order, scale):
    """``Σ_{m=-M}^{M} amplitude(m) · R_m(r) · e^{jmφ}`` with ``R_m = J_m(k r_<)`` (series) or ``c_m H_m(kr)``."""

    def term_block(n):
        m = np.concatenate([n, -n[n > 0]])[:, None]  # orders ±n of this block, m = 0 once
        if series:
            radial = special.jv(m, k * r_lt[None]) * amplitude(m, True)
        else:
            radial = _cylinder_rigid_coefficient(m, k * a) * special.hankel2(m, k * r[None]) * amplitude(m, False)
        terms = radial * np.exp(1j * m * phi[None])
        # fold -n onto +n so that the bound of order |m| covers both signs
        bound = np.abs(radial[: len(n)]).copy()
        bound[n > 0] += np.abs(radial[len(n):])
        folded = terms[: len(n)].copy()
        folded[n > 0] += terms[len(n):]
        return folded, bound

    n_min = _min_order(k * r_lt) if series else _min_order(k * a)
    return _sum_series(term_block, scale, n_min, tol, max_order)


def rigid_cylinder_plane_wave(k, a, receiver_xy, incidence_angle, *, component: str = "total",
                              tol: float = 1e-12, max_order: int = 2000):
    """Pressure at `receiver_xy` [..., 2] (``ρ ≥ a``) for a plane wave at normal incidence on a rigid cylinder.

    The infinite cylinder of radius `a` lies along z. `incidence_angle` ``α`` (radians, from +x towards +y) is
    the *propagation* direction ``d = (cos α, sin α)``: incident ``e^{-jk d·x} = e^{-jkρ cos(φ - α)}`` with unit
    amplitude and zero phase on the axis; lit line at ``φ = α + π``, shadow line at ``φ = α``. By Jacobi-Anger
    and the Neumann condition at ``ρ = a``,

        e^{-jkρ cos(φ-α)} = Σ_{m=-M}^{M} (-j)^m J_m(kρ) e^{jm(φ-α)},
        p_scat            = Σ_{m=-M}^{M} (-j)^m c_m H_m⁽²⁾(kρ) e^{jm(φ-α)},   c_m = -J_m'(ka) / H_m⁽²⁾'(ka),

    and on the surface (Wronskian ``J_m H_m⁽²⁾' - J_m' H_m⁽²⁾ = -2j/(πx)``)
    ``p(a, φ) = -2j/(π ka) Σ_m (-j)^m e^{jm(φ-α)} / H_m⁽²⁾'(ka)``. Low ``ka``: ``p(a, φ) ≈ 1 - 2j ka cos(φ-α)``
    (potential flow) and far away ``p_scat ≈ √(2/(πkρ)) e^{-j(kρ-π/4)} (jπ(ka)²/4)(1 - 2 cos(φ-α))``.
    """
    _check_component(component)
    receiver_xy = _as_points(receiver_xy, 2, "receiver_xy")
    d = np.array([np.cos(incidence_angle), np.sin(incidence_angle)])
    rho = np.linalg.norm(receiver_xy, axis=-1)
    _check_outside(rho, a, "receiver_xy")
    incident = np.exp(-1j * k * (receiver_xy @ d))
    if component == "incident":
        return incident
    shape = rho.shape
    rho = rho.reshape(-1)
    phi = np.arctan2(receiver_xy[..., 1], receiver_xy[..., 0]).reshape(-1) - incidence_angle
    series = component == "incident_series"
    out = _cylinder_series(k, a, rho, phi, lambda m, _: (-1j) ** m, series, rho, tol, max_order,
                           np.ones_like(rho)).reshape(shape)
    return out if series or component == "scattered" else incident + out


def rigid_cylinder_line_source(k, a, source_xy, receiver_xy, *, component: str = "total", tol: float = 1e-12,
                               max_order: int = 2000):
    """Pressure at `receiver_xy` [..., 2] from a unit line source at `source_xy` [2] parallel to a rigid cylinder.

    The 2-D analogue of :func:`rigid_sphere_point_source` (used to check the plane-wave limit). Graf's addition
    theorem ``H₀⁽²⁾(kR) = Σ_m J_m(kρ_<) H_m⁽²⁾(kρ_>) e^{jm(φ-φ_s)}`` and the Neumann condition give

        G₂ = -(j/4) H₀⁽²⁾(kR),   p_scat = -(j/4) Σ_{m=-M}^{M} c_m H_m⁽²⁾(kρ_s) H_m⁽²⁾(kρ) e^{jm(φ-φ_s)},

    ``c_m = -J_m'(ka)/H_m⁽²⁾'(ka)``; "incident_series" sums Graf's series (times ``-j/4``).
    """
    _check_component(component)
    receiver_xy, source_xy, rho, rho_s = _source_and_receivers(source_xy, receiver_xy, a, 2,
                                                               ("source_xy", "receiver_xy"))
    incident = free_field_line_source(k, source_xy, receiver_xy)
    if component == "incident":
        return incident
    shape = rho.shape
    rho = rho.reshape(-1)
    phi = (np.arctan2(receiver_xy[..., 1], receiver_xy[..., 0]).reshape(-1)
           - np.arctan2(source_xy[1], source_xy[0]))
    series = component == "incident_series"
    r_lt, r_gt = np.minimum(rho, rho_s), np.maximum(rho, rho_s)

    def amplitude(m, regular):
        # regular: J_m(kρ_<) is supplied by the engine, the outer Hankel here; scattered: H_m(kρ_s) here
        return -0.25j * special.hankel2(m, k * (r_gt[None] if regular else rho_s))

    out = _cylinder_series(k, a, rho, phi, amplitude, series, r_lt, tol, max_order,
                           np.abs(incident).reshape(-1)).reshape(shape)
    return out if series or component == "scattered" else incident + out
