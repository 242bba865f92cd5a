import jax
import jax.numpy as jnp
import numpy as np
import pytest

import armear_jax as aj
from tests import reference
from tests.conftest import random_stft


def _random_psd(rng, f=7, c=5, rank=None):
    rank = c + 2 if rank is None else rank
    a = rng.standard_normal((f, c, rank)) + 1j * rng.standard_normal((f, c, rank))
    return a @ np.conj(np.swapaxes(a, -1, -2))


def test_mvdr_matches_loop_reference(rng):
    phi_xx, phi_bb = _random_psd(rng), _random_psd(rng)
    for ref in (0, 3):
        got = aj.mvdr_weights(jnp.asarray(phi_xx), jnp.asarray(phi_bb), ref, loading=1e-4)
        np.testing.assert_allclose(got, reference.mvdr(phi_xx, phi_bb, ref, 1e-4), atol=1e-10)


@pytest.mark.parametrize("dtype", [np.complex64, np.complex128])
def test_mvdr_is_distortionless_on_rank_one_speech(rng, dtype):
    d = rng.standard_normal((9, 6)) + 1j * rng.standard_normal((9, 6))
    phi_xx = (3.0 * np.einsum("fc,fd->fcd", d, d.conj())).astype(dtype)
    phi_bb = _random_psd(rng, f=9, c=6).astype(dtype)
    w = aj.mvdr_weights(jnp.asarray(phi_xx), jnp.asarray(phi_bb), reference=2, loading=0.0)
    response = np.einsum("fc,fc->f", np.conj(np.asarray(w)), d)
    np.testing.assert_allclose(response, d[:, 2], rtol=2e-3 if dtype == np.complex64 else 1e-9)


def test_output_sinr_beats_every_single_mic():
    mics = aj.example_array(jnp.float64)
    n = 16000
    rng = np.random.default_rng(7)
    speech = aj.point_source(jnp.asarray(rng.standard_normal(n)), mics, jnp.array([1.2, 0.8, 1.1]))
    interferer = aj.point_source(jnp.asarray(rng.standard_normal(n)), mics, jnp.array([-1.5, -1.0, 0.7]))
    noise = 3.0 * interferer + 0.01 * jnp.asarray(rng.standard_normal((16, n)))
    spec_x, spec_b = aj.stft(speech), aj.stft(noise)
    phi_xx = jnp.einsum("cft,dft->fcd", spec_x, jnp.conj(spec_x))
    phi_bb = jnp.einsum("cft,dft->fcd", spec_b, jnp.conj(spec_b))
    w = aj.mvdr_weights(phi_xx, phi_bb)
    per_bin_out = jnp.real(jnp.einsum("fc,fcd,fd->f", jnp.conj(w), phi_xx, w)) / jnp.real(
        jnp.einsum("fc,fcd,fd->f", jnp.conj(w), phi_bb, w))
    per_bin_mics = jnp.real(jnp.diagonal(phi_xx, axis1=1, axis2=2)) / jnp.real(jnp.diagonal(phi_bb, axis1=1, axis2=2))
    assert np.all(np.asarray(per_bin_out)[1:] >= np.asarray(per_bin_mics).max(axis=1)[1:] * (1 - 1e-6))
    broadband_mics = np.asarray(jnp.sum(jnp.real(jnp.diagonal(phi_xx, axis1=1, axis2=2)), 0) / jnp.sum(
        jnp.real(jnp.diagonal(phi_bb, axis1=1, axis2=2)), 0))
    assert float(aj.output_snr(w, phi_xx, phi_bb)) > 10 * broadband_mics.max()


def test_sdr_reference_selection_matches_loop_reference_and_names_bad_criteria(rng):
    phi_xx, phi_bb = _random_psd(rng, rank=3), _random_psd(rng)  # full-rank speech: distortion tells mics apart
    sdrs = [reference.output_sdr(reference.mvdr(phi_xx, phi_bb, r, aj.LOADING), phi_xx, phi_bb, r) for r in range(5)]
    assert int(aj.select_reference(jnp.asarray(phi_xx), jnp.asarray(phi_bb), criterion="sdr")) == int(np.argmax(sdrs))
    target, distortion, noise = aj.predicted_distortion(jnp.asarray(phi_xx), jnp.asarray(phi_bb), 2)
    assert float(jnp.sum(target) / jnp.sum(distortion + noise)) == pytest.approx(sdrs[2], rel=1e-6)
    with pytest.raises(ValueError, match="`criterion` must be one of .*got 'si-sdr'"):
        aj.select_reference(jnp.asarray(phi_xx), jnp.asarray(phi_bb), criterion="si-sdr")


def test_sdr_reference_selection_prefers_the_mic_whose_image_the_mvdr_reproduces():
    """Two mics hear the talker directly, the other two only through a diffuse field that no single filter can
    reproduce: the SDR criterion picks a direct mic, even the quieter one is far ahead of the diffuse ones."""
    f, c = 4, 4
    d = np.array([1.0, 0.5, 0.0, 0.0], complex)
    diffuse = np.diag([0.0, 0.0, 1.0, 1.0]).astype(complex)
    phi_xx = np.stack([np.outer(d, d.conj()) + 0.5 * diffuse] * f)
    phi_bb = np.stack([np.eye(c, dtype=complex) * 0.1] * f)
    chosen = int(aj.select_reference(jnp.asarray(phi_xx), jnp.asarray(phi_bb), criterion="sdr"))
    sdrs = [reference.output_sdr(reference.mvdr(phi_xx, phi_bb, r, aj.LOADING), phi_xx, phi_bb, r) for r in range(c)]
    assert chosen in (0, 1) and chosen == int(np.argmax(sdrs)) and min(sdrs[:2]) > 2 * max(sdrs[2:])


def test_reference_selection_matches_loop_reference(rng):
    phi_xx, phi_bb = _random_psd(rng, rank=2), _random_psd(rng)
    snrs = [reference.output_snr(reference.mvdr(phi_xx, phi_bb, r, aj.LOADING), phi_xx, phi_bb) for r in range(5)]
    assert int(aj.select_reference(jnp.asarray(phi_xx), jnp.asarray(phi_bb))) == int(np.argmax(snrs))
    w = aj.mvdr_weights(jnp.asarray(phi_xx), jnp.asarray(phi_bb), 1)
    assert float(aj.output_snr(w, jnp.asarray(phi_xx), jnp.asarray(phi_bb))) == pytest.approx(snrs[1], rel=1e-8)


def test_weights_for_every_reference_match_the_loop_reference_per_reference(rng):
    phi_xx, phi_bb = _random_psd(rng, rank=2), _random_psd(rng)
    every = aj.mvdr_weights_per_reference(jnp.asarray(phi_xx), jnp.asarray(phi_bb), loading=1e-4)
    assert every.shape == (5, 7, 5)
    for r in range(5):
        np.testing.assert_allclose(every[r], reference.mvdr(phi_xx, phi_bb, r, 1e-4), atol=1e-10)
    with pytest.raises(ValueError, match=r"\[F, C, C\]"):
        aj.mvdr_weights_per_reference(jnp.asarray(phi_xx[0]), jnp.asarray(phi_bb[0]))


def test_float32_weights_match_float64_on_an_ill_conditioned_noise_scm(rng):
    """A noise SCM whose eigenvalues span 18 decades (a strong low-frequency noise): at the default loading
    the jitted float32 weights stay within 2 % of the float64 loop reference (at 1e-6 they were 21 % off)."""
    c, f = 16, 6
    u, _ = np.linalg.qr(rng.standard_normal((f, c, c)) + 1j * rng.standard_normal((f, c, c)))
    phi_bb = np.einsum("fck,k,fdk->fcd", u, np.logspace(6, -12, c), u.conj())
    d = rng.standard_normal((f, c)) + 1j * rng.standard_normal((f, c))
    phi_xx = 0.1 * np.einsum("fc,fd->fcd", d, d.conj())
    w = jax.jit(aj.mvdr_weights)(jnp.asarray(phi_xx, jnp.complex64), jnp.asarray(phi_bb, jnp.complex64))
    expected = reference.mvdr(phi_xx, phi_bb, aj.REFERENCE_MIC, aj.LOADING)
    assert np.abs(np.asarray(w) - expected).max() < 0.02 * np.abs(expected).max()


def test_empty_mask_and_singular_scms_give_finite_weights(rng):
    y = jnp.asarray(random_stft(rng, c=4))
    phi_xx, phi_bb = aj.masked_scms(y, jnp.zeros(y.shape))  # empty speech mask
    w = aj.mvdr_weights(phi_xx, phi_bb, 0)
    assert np.all(np.asarray(w) == 0)
    phi_xx, phi_bb = aj.masked_scms(y, jnp.ones(y.shape))  # zero noise SCM
    assert np.all(np.isfinite(np.asarray(aj.mvdr_weights(phi_xx, phi_bb, 0))))
    zeros = jnp.zeros((5, 3, 3), jnp.complex64)
    assert np.all(np.asarray(aj.mvdr_weights(zeros, zeros, 0)) == 0)


def test_apply_jit_vmap_and_grad(rng):
    y = jnp.asarray(np.stack([random_stft(rng, c=4) for _ in range(3)]))
    m = jnp.asarray(rng.uniform(size=y.shape))

    def enhance(spec, masks):
        phi_xx, phi_bb = aj.masked_scms(spec, masks)
        return aj.apply_weights(aj.mvdr_weights(phi_xx, phi_bb, 3), spec)

    batched = jax.vmap(enhance)(y, m)
    np.testing.assert_allclose(batched[1], enhance(y[1], m[1]), atol=1e-10)
    np.testing.assert_allclose(jax.jit(enhance)(y[0], m[0]), enhance(y[0], m[0]), atol=1e-10)
    loss = lambda spec, masks: jnp.sum(aj.safe_abs(enhance(spec, masks)))  # noqa: E731
    for spec, masks in [(jnp.zeros_like(y[0]), m[0]), (y[0], jnp.zeros_like(m[0])), (y[0], jnp.ones_like(m[0]))]:
        grads = jax.grad(loss, argnums=(0, 1))(spec, masks)
        assert all(np.all(np.isfinite(g)) for g in grads)


def test_bad_input(rng):
    phi = jnp.asarray(_random_psd(rng))
    with pytest.raises(ValueError, match=r"0-based channel index in 0..4.*got 16"):
        aj.mvdr_weights(phi, phi, 16)
    with pytest.raises(ValueError, match=r"\[F, C, C\].*got shape \(5, 5\)"):
        aj.mvdr_weights(phi[0], phi[0])
    with pytest.raises(ValueError, match="same shape"):
        aj.mvdr_weights(phi, phi[:, :4, :4])
    with pytest.raises(ValueError, match=r"\[F, C\] = \(33, 4\).*got \(4, 33\)"):
        aj.apply_weights(jnp.ones((4, 33), jnp.complex64), jnp.asarray(random_stft(rng, c=4)))


def test_ssl_and_mvdr_compose_in_one_jitted_program():
    """Regression: two batched complex LAPACK solves in one jit could deadlock on jax 0.10 CPU."""
    import subprocess
    import sys

    code = """
import jax, jax.numpy as jnp, numpy as np, armear_jax as aj
rng = np.random.default_rng(0)
y = jnp.asarray(rng.standard_normal((16, 8000)), jnp.float32)
m = jnp.asarray(rng.uniform(size=(16, 257, aj.num_frames(8000))), jnp.float32)
weights = aj.srp_weights(aj.example_array()[:8], aj.azimuth_ring(36))
def both(y, m, w):
    spec = aj.stft(y)
    power = aj.whitened_srp_phat_map(spec[:8], aj.pool_masks(m[:8]), w)
    return power, aj.mvdr_weights(*aj.masked_scms(spec, m))
for _ in range(3):
    jax.block_until_ready(jax.jit(both)(y, m, weights))
print("ok")
"""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=240)
    assert result.returncode == 0 and "ok" in result.stdout, result.stderr
