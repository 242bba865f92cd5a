"""The rigid sphere / cylinder scattering oracle against identities, limits and physics it must obey.

Over 350 lines because it checks one module, `tests/scattering_reference.py`, identity by identity with the
sphere's and the cylinder's checks side by side; splitting by shape would part each pair.

Every check is computed independently of the series code where it can be: closed-form free fields, the
Wronskian surface formulas, potential flow and Rayleigh scattering at low ka, the static Neumann Green's
function of a sphere, finite differences for the boundary condition, far-field quadrature for the optical
theorem. Conventions: e^{+jωt}, outgoing e^{-jkr}; see tests/scattering_reference.py.
"""

import numpy as np
import pytest
from scipy import special

from tests import scattering_reference as S

D = np.array([1.0, 2.0, -2.0]) / 3.0  # propagation direction of the sphere's plane wave (deliberately oblique)
ALPHA = 0.7  # propagation angle of the cylinder's plane wave (rad)


def _basis(d):
    """Two unit vectors orthogonal to d and each other."""
    e1 = np.cross(d, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(d, e1)


def sphere_points(r, theta, phi=0.3, d=D):
    """Points at radius r and polar angle theta from d (azimuth phi about d)."""
    e1, e2 = _basis(d)
    theta = np.asarray(theta, float)
    r = np.asarray(r, float)[..., None]
    u = (np.cos(theta)[..., None] * d + np.sin(theta)[..., None] * (np.cos(phi) * e1 + np.sin(phi) * e2))
    return r * u


def circle_points(r, phi):
    """Points at radius r, polar angle phi measured from the cylinder's incidence direction ALPHA."""
    phi = np.asarray(phi, float) + ALPHA
    r = np.asarray(r, float)
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=-1)


def rel(x, y):
    return np.max(np.abs(x - y)) / np.max(np.abs(y))


# ------------------------------------------------------------------------------------- expansions of free fields


@pytest.mark.parametrize("ka", [0.3, 2.0, 8.0])
def test_point_source_expansion_is_the_free_field(ka):
    a = 0.04
    k = ka / a
    source = sphere_points(3.0 * a, 2.0)  # any direction
    theta = np.linspace(0.0, np.pi, 9)
    for r in (a, 1.7 * a, 5.0 * a):  # inside and outside the source radius
        recv = sphere_points(np.full(theta.shape, r), theta, phi=1.1)
        series = S.rigid_sphere_point_source(k, a, source, recv, component="incident_series")
        exact = np.exp(-1j * k * np.linalg.norm(recv - source, axis=-1)) / (
            4 * np.pi * np.linalg.norm(recv - source, axis=-1))
        assert rel(series, exact) < 1e-10


@pytest.mark.parametrize("ka", [0.3, 2.0, 8.0])
def test_plane_wave_expansions_are_the_plane_wave(ka):
    theta = np.linspace(0.0, np.pi, 9)
    recv = sphere_points(np.full(theta.shape, 2.5), theta)
    assert rel(S.rigid_sphere_plane_wave(ka, 1.0, D, recv, component="incident_series"),
               np.exp(-1j * ka * recv @ D)) < 1e-10
    xy = circle_points(np.full(theta.shape, 2.5), 2 * theta)
    d2 = np.array([np.cos(ALPHA), np.sin(ALPHA)])
    assert rel(S.rigid_cylinder_plane_wave(ka, 1.0, xy, ALPHA, component="incident_series"),
               np.exp(-1j * ka * xy @ d2)) < 1e-10
    src = circle_points(3.0, 2.0)
    for r in (1.0, 1.8, 5.0):
        xy = circle_points(np.full(theta.shape, r), 2 * theta)
        series = S.rigid_cylinder_line_source(ka, 1.0, src, xy, component="incident_series")
        exact = -0.25j * special.hankel2(0, ka * np.linalg.norm(xy - src, axis=-1))
        assert rel(series, exact) < 1e-10


# ------------------------------------------------------------------------------------- rigid boundary condition


def _radial_derivative_at_surface(field, a, h):
    """4th-order one-sided difference of field(r) at r = a (field takes radii [5])."""
    f = field(a + h * np.arange(5.0))
    return (-25 * f[0] + 48 * f[1] - 36 * f[2] + 16 * f[3] - 3 * f[4]) / (12 * h)


@pytest.mark.parametrize("ka", [0.2, 1.5, 6.0])
def test_sphere_normal_velocity_vanishes(ka):
    a = 0.04
    k = ka / a
    h = 1e-3 * min(1 / k, a)  # the field varies over 1/k or, in the near field, over a
    source = sphere_points(2.5 * a, 2.2)
    cases = [lambda r, c, t: S.rigid_sphere_plane_wave(k, a, D, sphere_points(r, np.full(5, t)), component=c),
             lambda r, c, t: S.rigid_sphere_point_source(k, a, source, sphere_points(r, np.full(5, t), 0.9),
                                                         component=c)]
    for field in cases:
        dp, dp_inc = [], []
        for theta in np.linspace(0.0, np.pi, 7):
            dp.append(_radial_derivative_at_surface(lambda r: field(r, "total", theta), a, h))
            dp_inc.append(_radial_derivative_at_surface(lambda r: field(r, "incident", theta), a, h))
        assert np.max(np.abs(dp)) < 1e-9 * np.max(np.abs(dp_inc))


@pytest.mark.parametrize("ka", [0.2, 1.5, 6.0])
def test_cylinder_normal_velocity_vanishes(ka):
    a = 0.04
    k = ka / a
    h = 1e-3 * min(1 / k, a)
    src = circle_points(2.5 * a, 2.2)
    cases = [lambda r, c, p: S.rigid_cylinder_plane_wave(k, a, circle_points(r, np.full(5, p)), ALPHA, component=c),
             lambda r, c, p: S.rigid_cylinder_line_source(k, a, src, circle_points(r, np.full(5, p)), component=c)]
    for field in cases:
        dp, dp_inc = [], []
        for phi in np.linspace(0.0, 2 * np.pi, 9):
            dp.append(_radial_derivative_at_surface(lambda r: field(r, "total", phi), a, h))
            dp_inc.append(_radial_derivative_at_surface(lambda r: field(r, "incident", phi), a, h))
        assert np.max(np.abs(dp)) < 1e-9 * np.max(np.abs(dp_inc))


# ------------------------------------------------------------------------------------- surface closed forms


@pytest.mark.parametrize("ka", [0.5, 3.0, 12.0])
def test_surface_pressure_matches_wronskian_forms(ka):
    """On r = a the total collapses (Wronskian) to Duda & Martens' form: an independent route to the surface."""
    n = np.arange(int(ka) + 60)[:, None]
    theta = np.linspace(0.0, np.pi, 13)
    hp = S.spherical_hankel2(n, ka, derivative=True)
    expected = (-1j / ka**2) * np.sum((2 * n + 1) * (-1j) ** n * special.eval_legendre(n, np.cos(theta)) / hp, 0)
    assert rel(S.rigid_sphere_plane_wave(ka, 1.0, D, sphere_points(np.ones(13), theta)), expected) < 1e-10

    k, a, r_s = ka / 0.04, 0.04, 0.1  # a source 6 cm from a Gen3-sized link's surface
    source = r_s * D
    hs = S.spherical_hankel2(n, k * r_s)
    expected = -1 / (4 * np.pi * k * a**2) * np.sum((2 * n + 1) * hs / S.spherical_hankel2(n, k * a, True)
                                                    * special.eval_legendre(n, np.cos(theta)), 0)
    got = S.rigid_sphere_point_source(k, a, source, sphere_points(np.full(13, a), theta))
    assert rel(got, expected) < 1e-10

    m = np.arange(-int(ka) - 40, int(ka) + 41)[:, None]
    phi = np.linspace(0.0, 2 * np.pi, 13)
    expected = (-2j / (np.pi * ka)) * np.sum((-1j) ** m * np.exp(1j * m * phi) / special.h2vp(m, ka), 0)
    assert rel(S.rigid_cylinder_plane_wave(ka, 1.0, circle_points(np.ones(13), phi), ALPHA), expected) < 1e-10


# ------------------------------------------------------------------------------------- reciprocity, far field


@pytest.mark.parametrize("ka", [0.4, 2.5, 7.0])
def test_reciprocity(ka):
    a = 0.04
    k = ka / a
    points = [sphere_points(1.5 * a, 0.4, 0.2), sphere_points(3.0 * a, 2.1, 1.3), sphere_points(1.1 * a, 3.0, 4.0)]
    for x, y in [(points[0], points[1]), (points[1], points[2]), (points[0], points[2])]:
        pxy = S.rigid_sphere_point_source(k, a, x, y)
        pyx = S.rigid_sphere_point_source(k, a, y, x)
        assert abs(pxy - pyx) < 1e-10 * abs(pxy)
        assert abs(pxy - S.free_field_point_source(k, x, y)) > 1e-3 * abs(pxy)  # the sphere matters here
    u, v = circle_points(1.5 * a, 0.4), circle_points(3.0 * a, 2.5)
    assert abs(S.rigid_cylinder_line_source(k, a, u, v) - S.rigid_cylinder_line_source(k, a, v, u)) < 1e-10 * abs(
        S.rigid_cylinder_line_source(k, a, u, v))


@pytest.mark.parametrize("ka", [0.5, 2.0, 5.0])
def test_distant_point_source_is_the_plane_wave(ka):
    a = 0.04
    k = ka / a
    theta = np.linspace(0.0, np.pi, 13)
    recv = np.concatenate([sphere_points(np.full(13, a), theta), sphere_points(np.full(13, 2 * a), theta, 2.0)])
    plane = S.rigid_sphere_plane_wave(k, a, D, recv)
    # the spherical wave's curvature (k r²/2R) and spreading (r/R) over receivers out to r = 2a bound the error
    bound = lambda distance: k * (2 * a) ** 2 / (2 * distance) + 2 * a / distance  # noqa: E731
    errors = []
    for distance in (1e3 * a, 1e4 * a):
        source = -distance * D
        p = S.rigid_sphere_point_source(k, a, source, recv) / S.free_field_point_source(k, source, np.zeros(3))
        errors.append(rel(p, plane))
        assert errors[-1] < bound(distance)
    assert errors[1] < 0.15 * errors[0]

    xy = np.concatenate([circle_points(np.full(13, a), 2 * theta), circle_points(np.full(13, 2 * a), 2 * theta)])
    plane = S.rigid_cylinder_plane_wave(k, a, xy, ALPHA)
    errors = []
    for distance in (1e3 * a, 1e4 * a):
        src = -distance * np.array([np.cos(ALPHA), np.sin(ALPHA)])
        p = S.rigid_cylinder_line_source(k, a, src, xy) / S.free_field_line_source(k, src, np.zeros(2))
        errors.append(rel(p, plane))
        assert errors[-1] < bound(distance)
    assert errors[1] < 0.15 * errors[0]


@pytest.mark.parametrize("ka", [0.5, 5.0])
def test_scattered_waves_are_outgoing(ka):
    """Far away the scattered field is e^{-jkr}/r (sphere), e^{-jkρ}/√ρ (cylinder): a quarter wave later, -j."""
    k = ka
    r, dr = 1e4 / k, 0.5 * np.pi / k
    theta = np.linspace(0.0, np.pi, 7)
    near = S.rigid_sphere_plane_wave(k, 1.0, D, sphere_points(np.full(7, r), theta), component="scattered")
    far = S.rigid_sphere_plane_wave(k, 1.0, D, sphere_points(np.full(7, r + dr), theta), component="scattered")
    assert rel(far * (r + dr) / r, -1j * near) < 1e-5
    near = S.rigid_cylinder_plane_wave(k, 1.0, circle_points(np.full(7, r), 2 * theta), ALPHA, component="scattered")
    far = S.rigid_cylinder_plane_wave(k, 1.0, circle_points(np.full(7, r + dr), 2 * theta), ALPHA,
                                      component="scattered")
    assert rel(far * np.sqrt((r + dr) / r), -1j * near) < 1e-5


# ------------------------------------------------------------------------------------- low ka


def test_sphere_low_ka_limits():
    theta = np.linspace(0.0, np.pi, 13)
    for ka in (1e-2, 1e-3):
        # Surface: potential flow round a sphere, p = 1 - (3/2) j ka cos θ (the incident 1 - j ka cos θ plus the
        # dipole's near field): the scattered part is O(ka) on the surface, so the bound is O(ka²) about it.
        p = S.rigid_sphere_plane_wave(ka, 1.0, D, sphere_points(np.ones(13), theta))
        assert np.max(np.abs(p - (1 - 1.5j * ka * np.cos(theta)))) < 1.1 * ka**2
        assert np.max(np.abs(p - np.exp(-1j * ka * np.cos(theta)))) < 0.5 * ka + 1.1 * ka**2
        # Far field: Rayleigh scattering, p_s = -(k²a³/3r)(1 - (3/2) cos θ) e^{-jkr}, relative error O((ka)²)
        r = 1e4 / ka
        ps = S.rigid_sphere_plane_wave(ka, 1.0, D, sphere_points(np.full(13, r), theta), component="scattered")
        rayleigh = -(ka**2 / (3 * r)) * (1 - 1.5 * np.cos(theta)) * np.exp(-1j * ka * r)
        assert rel(ps, rayleigh) < 1e-3


def test_sphere_point_source_static_limit():
    """k → 0: the scattered field of a point source tends to the static Neumann image series, in closed form

    (1/4πa) Σ_{n≥1} n/(n+1) t^{n+1} P_n(μ) = (1/4πa) [t/√(1-2tμ+t²) - ln((t - μ + √(1-2tμ+t²))/(1-μ))],
    t = a²/(r r_s): it does not vanish (a point source's near field is not a plane wave).
    """
    a, ka = 0.04, 1e-3
    k = ka / a
    source = 2.0 * a * D
    theta = np.linspace(0.3, np.pi, 9)  # away from μ = 1, where the closed form is 0/0
    for r in (a, 1.5 * a, 4 * a):
        recv = sphere_points(np.full(9, r), theta, phi=0.5)
        mu = np.cos(theta)
        t = a**2 / (r * np.linalg.norm(source))
        root = np.sqrt(1 - 2 * t * mu + t**2)
        static = (t / root - np.log((t - mu + root) / (1 - mu))) / (4 * np.pi * a)
        ps = S.rigid_sphere_point_source(k, a, source, recv, component="scattered")
        assert rel(ps, static) < 1e-4


def test_cylinder_low_ka_limits():
    phi = np.linspace(0.0, 2 * np.pi, 13)
    for ka in (1e-2, 1e-3):
        # surface: potential flow round a cylinder, p = 1 - 2j ka cos φ; next order is (ka)² ln(ka)
        p = S.rigid_cylinder_plane_wave(ka, 1.0, circle_points(np.ones(13), phi), ALPHA)
        assert np.max(np.abs(p - (1 - 2j * ka * np.cos(phi)))) < (1 + np.log(1 / ka)) * ka**2
        # far field: Rayleigh, √(2/πkρ) e^{-j(kρ-π/4)} (jπ(ka)²/4)(1 - 2 cos φ)
        r = 1e4 / ka
        ps = S.rigid_cylinder_plane_wave(ka, 1.0, circle_points(np.full(13, r), phi), ALPHA, component="scattered")
        rayleigh = (np.sqrt(2 / (np.pi * ka * r)) * np.exp(-1j * (ka * r - np.pi / 4)) * (1j * np.pi * ka**2 / 4)
                    * (1 - 2 * np.cos(phi)))
        assert rel(ps, rayleigh) < 5 * ka**2 * np.log(1 / ka) + 2e-4


# ------------------------------------------------------------------------------------- high ka, energy


def _sphere_far_field(ka, mu):
    """f(θ) with p_s ≈ f e^{-jkr}/r (a = 1), read off the scattered field far away."""
    r = 1e7 / ka
    ps = S.rigid_sphere_plane_wave(ka, 1.0, D, sphere_points(np.full(mu.shape, r), np.arccos(mu)),
                                   component="scattered")
    return ps * r * np.exp(1j * ka * r)


def test_sphere_optical_theorem_and_extinction_paradox():
    x, w = np.polynomial.legendre.leggauss(160)
    extinction = []
    for ka in (1.0, 10.0, 50.0):
        scattering = 2 * np.pi * np.sum(w * np.abs(_sphere_far_field(ka, x)) ** 2)
        ext = -(4 * np.pi / ka) * _sphere_far_field(ka, np.array([1.0]))[0].imag  # σ = -(4π/k) Im f(0), e^{+jωt}
        assert ext > 0 and abs(scattering - ext) < 1e-4 * ext
        extinction.append(ext / np.pi)
    # extinction paradox: σ → 2πa² as ka → ∞ (slowly, ~ (ka)^{-2/3})
    assert extinction[0] < extinction[1] < extinction[2] < 2.0 and extinction[2] > 1.8
    # Rayleigh: σ = 2π∫|k²a³(1 - 1.5μ)/3|² dμ = 7π(ka)⁴a²/9 (here from |f|², as Im f(0) = O(k⁵) is swamped by
    # the O(1/kr) near-field remainder at any distance that keeps the phase exact)
    ka = 0.01
    small = 2 * np.pi * np.sum(w * np.abs(_sphere_far_field(ka, x)) ** 2) / np.pi
    assert abs(small / (7 * ka**4 / 9) - 1) < 1e-3


def test_cylinder_optical_theorem_and_extinction_paradox():
    """p_s ≈ √(2/πkρ) e^{-j(kρ-π/4)} g(φ): width ∫|p_s|²ρ dφ = (2/πk)∫|g|² = -(4/k) Re g(0) → 4a at high ka."""
    phi = np.linspace(0.0, 2 * np.pi, 256, endpoint=False)
    widths = []
    for ka in (1.0, 10.0, 50.0):
        r = 1e7 / ka
        g = (S.rigid_cylinder_plane_wave(ka, 1.0, circle_points(np.full(phi.shape, r), phi), ALPHA,
                                         component="scattered")
             * np.sqrt(np.pi * ka * r / 2) * np.exp(1j * (ka * r - np.pi / 4)))
        scattering = (2 / (np.pi * ka)) * np.mean(np.abs(g) ** 2) * 2 * np.pi
        ext = -(4 / ka) * g[0].real
        assert ext > 0 and abs(scattering - ext) < 1e-4 * ext
        widths.append(ext)
    assert abs(widths[2] / 4 - 1) < 0.05 and abs(widths[2] / 4 - 1) < abs(widths[1] / 4 - 1)


def test_sphere_lit_pole_doubles_the_pressure():
    lit = [abs(S.rigid_sphere_plane_wave(ka, 1.0, D, -D)) for ka in (1.0, 3.0, 10.0, 20.0, 50.0, 100.0)]
    gaps = np.abs(np.array(lit) - 2.0)
    assert np.all(np.diff(gaps) < 0) and gaps[-1] < 2e-3 and gaps[2] < 0.06
    lit = [abs(S.rigid_cylinder_plane_wave(ka, 1.0, circle_points(1.0, np.pi), ALPHA)) for ka in (10.0, 50.0, 100.0)]
    assert abs(lit[-1] - 2.0) < 0.02 and abs(lit[-1] - 2.0) < abs(lit[0] - 2.0)


@pytest.mark.parametrize("ka", [10.0, 20.0, 50.0])
def test_shadow_and_poisson_spot(ka):
    """Behind a large sphere (θ small, measured from the propagation direction) the surface lies in shadow,
    except for the Poisson/Arago spot right at the rear pole, where the creeping waves meet in phase."""
    theta = np.linspace(0.0, np.radians(30), 301)
    q = np.abs(S.rigid_sphere_plane_wave(ka, 1.0, D, sphere_points(np.ones(301), theta)))
    shadow = q[theta >= 3 / ka]
    assert shadow.max() < 0.7
    assert np.argmax(q) == 0 and q[0] > 1.5 * shadow.max()
    # cylinder: the two creeping waves meet in phase on the shadow line, a weaker (local) bright line
    c = np.abs(S.rigid_cylinder_plane_wave(ka, 1.0, circle_points(np.ones(301), theta), ALPHA))
    assert c.max() < 0.8 and np.argmax(c[theta <= 1 / ka]) == 0


# ------------------------------------------------------------------------------------- a Gen3-sized link


def test_gen3_link_shadow_deepens_and_lit_side_nears_6_db():
    a = 0.04
    k = S.wavenumber(np.array([125.0, 250.0, 500.0, 1000.0, 2000.0, 4000.0]))  # ka = 0.09 .. 2.93
    theta = np.linspace(0.0, np.pi, 181)  # from the propagation direction: θ < 90° is the shadow side
    shadow = theta < np.pi / 2
    for field in (lambda kk: S.rigid_sphere_plane_wave(kk, a, D, sphere_points(np.full(181, a), theta)),
                  lambda kk: S.rigid_cylinder_plane_wave(kk, a, circle_points(np.full(181, a), theta), ALPHA)):
        q = np.array([np.abs(field(kk)) for kk in k])
        mean_shadow_db = 10 * np.log10(np.mean(q[:, shadow] ** 2, axis=1))
        deepest_db = 20 * np.log10(q[:, shadow].min(axis=1))
        lit_db = 20 * np.log10(q[:, -1])
        assert np.all(np.diff(mean_shadow_db) < 0) and np.all(np.diff(deepest_db) < 0)
        assert mean_shadow_db[0] > -0.1 and mean_shadow_db[-1] < -0.5
        assert np.all(np.diff(lit_db) > 0) and 0 < lit_db[0] < 0.1
        doubling = 20 * np.log10(2.0)
        assert 4.5 < lit_db[-1] < doubling and doubling - lit_db[-1] < 0.3 * (doubling - lit_db[3])


# ------------------------------------------------------------------------------------- arguments


def test_rejects_points_inside_and_unknown_components():
    with pytest.raises(ValueError):
        S.rigid_sphere_point_source(10.0, 0.04, [0.0, 0.0, 0.03], [0.1, 0.0, 0.0])
    with pytest.raises(ValueError):
        S.rigid_sphere_plane_wave(10.0, 0.04, D, [0.0, 0.0, 0.03])
    with pytest.raises(ValueError):
        S.rigid_cylinder_plane_wave(10.0, 0.04, [0.0, 0.03], 0.0)
    with pytest.raises(ValueError):
        S.rigid_sphere_plane_wave(10.0, 0.04, D, [0.0, 0.0, 0.05], component="reflected")
    batch = sphere_points(np.full((2, 4), 0.05), np.linspace(0.0, 3.0, 8).reshape(2, 4))
    assert S.rigid_sphere_plane_wave(10.0, 0.04, D, batch).shape == (2, 4)
    assert S.rigid_sphere_point_source(10.0, 0.04, 0.2 * D, batch).shape == (2, 4)
    assert S.rigid_cylinder_plane_wave(10.0, 0.04, circle_points(np.full((2, 4), 0.05), batch[..., 0]),
                                       0.0).shape == (2, 4)
