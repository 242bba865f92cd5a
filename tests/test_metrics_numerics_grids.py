import jax
import jax.numpy as jnp
import numpy as np
import pytest

import armear_jax as aj
from tests import reference


def test_si_sdr_matches_reference_and_is_scale_invariant(rng):
    s = rng.standard_normal(4000)
    e = s + 0.3 * rng.standard_normal(4000)
    assert float(aj.si_sdr(jnp.asarray(e), jnp.asarray(s))) == pytest.approx(reference.si_sdr(e, s), abs=1e-9)
    assert float(aj.si_sdr(jnp.asarray(5 * e), jnp.asarray(s))) == pytest.approx(reference.si_sdr(e, s), abs=1e-9)
    mix = s + rng.standard_normal(4000)
    improvement = aj.si_sdr_improvement(jnp.asarray(e), jnp.asarray(mix), jnp.asarray(s))
    assert float(improvement) == pytest.approx(reference.si_sdr(e, s) - reference.si_sdr(mix, s), abs=1e-9)
    batched = jax.vmap(aj.si_sdr)(jnp.stack([jnp.asarray(e), jnp.asarray(mix)]), jnp.stack([jnp.asarray(s)] * 2))
    assert float(batched[1]) == pytest.approx(reference.si_sdr(mix, s), abs=1e-9)


def test_si_sdr_is_finite_on_silence():
    zeros = jnp.zeros(1000)
    assert np.isfinite(float(aj.si_sdr(zeros, zeros)))
    grad = jax.grad(aj.si_sdr, argnums=(0, 1))(zeros, zeros)
    assert all(np.all(np.isfinite(g)) for g in grad)


def test_word_error_rate_normalises_clips_and_weights():
    per, mean = aj.word_error_rate(["Hello, World!", "move the arm left"], ["hello world", "move the arm right"])
    np.testing.assert_allclose(per, [0.0, 0.25])
    assert mean == pytest.approx(1 / 6)
    per, mean = aj.word_error_rate("stop", "please do not stop now at all")
    assert per[0] == 1.0 and mean == 1.0  # 6 insertions clip at 100 %
    assert aj.normalise_text("It's  the ROBOT's arm.") == "it's the robot's arm"
    with pytest.raises(ValueError, match="2 references but 1 hypotheses"):
        aj.word_error_rate(["a", "b"], ["a"])
    with pytest.raises(ValueError, match="no words"):
        aj.word_error_rate(["..."], ["a"])
    assert aj.weighted_mean([10.0, 20.0], [1.0, 3.0]) == 17.5
    with pytest.raises(ValueError, match="positive sum"):
        aj.weighted_mean([1.0], [0.0])


@pytest.mark.parametrize("fn", [aj.safe_abs, aj.safe_norm, aj.phase_normalise, lambda x: aj.safe_divide(x, x)])
def test_grad_safe_numerics_have_finite_gradients_at_zero(fn):
    for x in (jnp.zeros(3), jnp.zeros(3, jnp.complex128)):
        g = jax.grad(lambda v: jnp.sum(jnp.real(fn(v))))(x)
        assert np.all(np.isfinite(g)), fn


def test_numerics_values(rng):
    x = rng.standard_normal(5) + 1j * rng.standard_normal(5)
    np.testing.assert_allclose(aj.safe_abs(jnp.asarray(x)), np.abs(x))
    np.testing.assert_allclose(aj.phase_normalise(jnp.asarray(x)), x / np.abs(x))
    assert float(aj.safe_norm(jnp.array([3.0, 4.0]))) == 5.0
    a = rng.standard_normal((2, 4, 4)) + 1j * rng.standard_normal((2, 4, 4))
    h = np.asarray(aj.hermitian_part(jnp.asarray(a)))
    np.testing.assert_allclose(h, np.conj(np.swapaxes(h, -1, -2)))
    loaded = np.asarray(aj.diagonal_load(jnp.zeros((3, 3), jnp.complex128)))
    assert np.linalg.eigvalsh(loaded).min() > 0


def test_icosphere_is_near_uniform_unit_grid():
    grid = np.asarray(aj.icosphere(4, jnp.float64))
    assert grid.shape == (2562, 3)
    np.testing.assert_allclose(np.linalg.norm(grid, axis=1), 1.0)
    cosines = grid @ grid.T
    np.fill_diagonal(cosines, -1)
    nearest = np.rad2deg(np.arccos(cosines.max(axis=1)))
    assert 3.0 < nearest.min() and nearest.max() / nearest.min() < 1.5
    assert len(np.unique(np.round(grid, 9), axis=0)) == 2562


def test_angles():
    ring = aj.azimuth_ring(4, dtype=jnp.float64)
    np.testing.assert_allclose(np.rad2deg(aj.azimuth(ring)), [0, 90, 180, 270], atol=1e-12)
    v = aj.unit_vector(jnp.deg2rad(30.0), jnp.deg2rad(20.0))
    assert float(np.rad2deg(aj.elevation(v))) == pytest.approx(20.0)
    assert float(np.rad2deg(aj.azimuth_error(jnp.deg2rad(355.0), jnp.deg2rad(5.0)))) == pytest.approx(10.0)
    assert float(np.rad2deg(aj.angular_error(jnp.array([1.0, 0, 0]), jnp.array([0, 2.0, 0])))) == pytest.approx(90)
    with pytest.raises(ValueError, match=r"\[\.\.\., 3\]"):
        aj.azimuth(jnp.ones((4, 2)))
    from armear_jax.grids import azimuth_error_deg, wrap_degrees, wrap_radians

    np.testing.assert_allclose(wrap_radians(np.array([np.pi, -np.pi, 3 * np.pi / 2, 0.1])), [-np.pi, -np.pi, -np.pi / 2, 0.1])
    np.testing.assert_allclose(wrap_degrees(np.array([180.0, 540.0, -190.0, 179.0])), [-180.0, -180.0, 170.0, 179.0])
    np.testing.assert_allclose(azimuth_error_deg(np.array([355.0, 10.0, 90.0]), 5.0), [10.0, 5.0, 85.0])
    assert azimuth_error_deg(np.float32(359.0), 1.0).dtype == np.float32  # the study CSVs keep their precision


@pytest.mark.parametrize("dtype", [np.complex64, np.complex128])
def test_solve_hermitian_pd_matches_numpy(rng, dtype):
    a = rng.standard_normal((50, 6, 6)) + 1j * rng.standard_normal((50, 6, 6))
    a = a @ np.conj(np.swapaxes(a, 1, 2)) + 0.1 * np.eye(6)
    b = rng.standard_normal((50, 6, 3)) + 1j * rng.standard_normal((50, 6, 3))
    got = np.asarray(aj.solve_hermitian_pd(jnp.asarray(a.astype(dtype)), jnp.asarray(b.astype(dtype))))
    np.testing.assert_allclose(got, np.linalg.solve(a, b), rtol=0, atol=(2e-3 if dtype == np.complex64 else 1e-10)
                               * np.abs(np.linalg.solve(a, b)).max())
    with pytest.raises(ValueError, match=r"A \[\.\.\., C, C\]"):
        aj.solve_hermitian_pd(jnp.asarray(a), jnp.asarray(b[:10]))


def test_solve_hermitian_pd_gradient_matches_finite_differences(rng):
    """The implicit reverse mode (one extra solve) against central differences of NumPy's solve."""
    x = rng.standard_normal((4, 5, 7)) + 1j * rng.standard_normal((4, 5, 7))
    base = x @ np.conj(np.swapaxes(x, 1, 2)) / 7 + 0.2 * np.eye(5)
    tilt = rng.standard_normal((4, 5, 5)) + 1j * rng.standard_normal((4, 5, 5))
    tilt = tilt + np.conj(np.swapaxes(tilt, 1, 2))  # Hermitian direction: A(t) stays HPD near t = 0
    b0, b1 = (rng.standard_normal((4, 5, 2)) + 1j * rng.standard_normal((4, 5, 2)) for _ in range(2))
    target = rng.standard_normal((4, 5, 2)) + 1j * rng.standard_normal((4, 5, 2))

    def loss(t, solve, to_complex):
        a, b = base + to_complex(0.1 * t[0]) * tilt, b0 + to_complex(t[1]) * b1
        error = solve(a, b) - target
        return (error.real**2 + error.imag**2).sum()

    t = np.array([0.3, -0.4])
    jax_loss = lambda t: loss(t, aj.solve_hermitian_pd, lambda x: x.astype(jnp.complex128))  # noqa: E731
    grad = np.asarray(jax.jit(jax.grad(jax_loss))(jnp.asarray(t)))
    fd = [(loss(t + e, np.linalg.solve, complex) - loss(t - e, np.linalg.solve, complex)) / 2e-6
          for e in np.eye(2) * 1e-6]
    np.testing.assert_allclose(grad, fd, rtol=1e-6)
    assert np.all(np.abs(grad) > 1e-3)


def test_principal_generalised_eigenvector_matches_scipy_and_is_level_free(rng):
    import scipy.linalg

    x = rng.standard_normal((30, 6, 1)) + 1j * rng.standard_normal((30, 6, 1))
    a = x @ np.conj(np.swapaxes(x, 1, 2)) + 0.05 * np.eye(6)  # a dominant direction: λ₂/λ₁ well below 1
    y = rng.standard_normal((30, 6, 9)) + 1j * rng.standard_normal((30, 6, 9))
    b = y @ np.conj(np.swapaxes(y, 1, 2)) / 9 + 0.1 * np.eye(6)
    e, value = (np.asarray(v) for v in aj.principal_generalised_eigenvector(jnp.asarray(a), jnp.asarray(b)))
    for i in range(30):
        values, vectors = scipy.linalg.eigh(a[i], b[i])
        assert value[i] == pytest.approx(values[-1], rel=1e-9)
        np.testing.assert_allclose(np.conj(e[i]) @ b[i] @ e[i], 1.0, atol=1e-9)  # B-normalised
        assert abs(np.conj(vectors[:, -1]) @ b[i] @ e[i]) == pytest.approx(1.0, abs=1e-9)  # the same direction
    scaled, _ = aj.principal_generalised_eigenvector(jnp.asarray(1e-12 * a), jnp.asarray(1e-12 * b))
    np.testing.assert_allclose(np.abs(np.asarray(scaled)) * 1e-6, np.abs(e), rtol=1e-9)  # e scales as B^-1/2
    zero, none = aj.principal_generalised_eigenvector(jnp.zeros_like(jnp.asarray(a)), jnp.asarray(b))
    assert np.all(np.asarray(zero) == 0) and np.all(np.asarray(none) == 0)
    with pytest.raises(ValueError, match="need A and B"):
        aj.principal_generalised_eigenvector(jnp.asarray(a), jnp.asarray(b[:, :5, :5]))
