import jax
import jax.numpy as jnp
import numpy as np
import pytest

import armear_jax as aj
from tests import reference
from tests.conftest import random_stft


def test_irm_matches_loop_reference(rng):
    x, b = random_stft(rng), random_stft(rng)
    x[0, 0, 0] = b[0, 0, 0] = 0  # a silent bin gets 0
    got = np.asarray(aj.ideal_ratio_mask(jnp.asarray(x), jnp.asarray(b)))
    np.testing.assert_allclose(got, reference.irm(x, b), atol=1e-12)
    assert got[0, 0, 0] == 0 and got.min() >= 0 and got.max() <= 1


def test_pool_and_floor(rng):
    m = rng.uniform(size=(4, 5, 6))
    np.testing.assert_array_equal(aj.pool_masks(jnp.asarray(m)), m.max(0))
    floored = aj.floor_mask(jnp.asarray(m), 0.01)
    assert float(floored.min()) >= 0.01 and float(floored.max()) <= 0.99
    with pytest.raises(ValueError, match="floor"):
        aj.floor_mask(jnp.asarray(m), 0.7)


@pytest.mark.parametrize("dtype", [np.complex64, np.complex128])
def test_masked_scms_match_reference_and_are_hermitian_psd(rng, dtype):
    y = random_stft(rng, dtype=dtype)
    m = rng.uniform(size=y.shape).astype(np.float32 if dtype == np.complex64 else np.float64)
    phi_xx, phi_bb = aj.masked_scms(jnp.asarray(y), jnp.asarray(m))
    ref_xx, ref_bb = reference.masked_scms(y.astype(complex), m.astype(float))
    tol = 1e-4 if dtype == np.complex64 else 1e-10
    np.testing.assert_allclose(phi_xx, ref_xx, rtol=tol, atol=tol * np.abs(ref_xx).max())
    np.testing.assert_allclose(phi_bb, ref_bb, rtol=tol, atol=tol * np.abs(ref_bb).max())
    for phi in (np.asarray(phi_xx), np.asarray(phi_bb)):
        np.testing.assert_array_equal(phi, np.conj(np.swapaxes(phi, -1, -2)))
        assert np.linalg.eigvalsh(phi).min() >= -tol * np.abs(phi).max()


def test_online_scms_match_reference_and_scan_update(rng):
    y = random_stft(rng, c=3, f=9, t=12)
    m = rng.uniform(size=(9, 12))
    phi_xx, phi_bb = aj.online_scms(jnp.asarray(y), jnp.asarray(m), alpha=0.1)
    ref_xx, ref_bb = reference.online_scms(y, m, 0.1)
    np.testing.assert_allclose(phi_xx, ref_xx, atol=1e-12)
    np.testing.assert_allclose(phi_bb, ref_bb, atol=1e-12)
    state = aj.online_scm_init(9, 3, jnp.complex128)
    for t in range(12):
        state = aj.online_scm_update(state, jnp.asarray(y[:, :, t]), jnp.asarray(m[:, t]), 0.1)
    np.testing.assert_allclose(state.phi_xx, ref_xx[-1], atol=1e-12)
    assert np.linalg.eigvalsh(np.asarray(phi_bb)).min() >= -1e-10


def test_vmap_jit_and_grad_on_empty_masks(rng):
    y = jnp.asarray(np.stack([random_stft(rng), random_stft(rng)]))
    m = jnp.asarray(rng.uniform(size=y.shape))
    batched = jax.vmap(aj.masked_scms)(y, m)
    looped = [aj.masked_scms(y[i], m[i]) for i in range(2)]
    np.testing.assert_allclose(batched[0][1], looped[1][0], atol=1e-12)
    np.testing.assert_allclose(jax.jit(aj.masked_scms)(y[0], m[0])[1], looped[0][1], atol=1e-12)

    def loss(masks):
        phi_xx, phi_bb = aj.masked_scms(y[0], masks)
        return jnp.sum(aj.safe_abs(aj.mvdr_weights(phi_xx, phi_bb, 0)))

    grad = jax.grad(loss)(jnp.zeros(y.shape[1:]))
    assert np.all(np.isfinite(grad))


def test_bad_shapes_name_what_came(rng):
    y = jnp.asarray(random_stft(rng, c=4))
    with pytest.raises(ValueError, match=r"matching `stft` \(4, 33, 20\).*got \(3, 33, 20\)"):
        aj.masked_scms(y, jnp.ones((3, 33, 20)))
    with pytest.raises(ValueError, match=r"\[C, F, T\].*got shape \(33, 4\)"):
        aj.masked_scms(jnp.ones((33, 4), jnp.complex64), jnp.ones((33, 4)))
    with pytest.raises(ValueError, match="complex"):
        aj.masked_scms(jnp.ones((4, 33, 20)), jnp.ones((4, 33, 20)))
    with pytest.raises(ValueError, match=r"\[F, T\]"):
        aj.online_scms(y, jnp.ones((4, 33, 20)))
    with pytest.raises(ValueError, match="alpha"):
        aj.online_scms(y, jnp.ones((33, 20)), alpha=1.5)
