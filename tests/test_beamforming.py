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


# ---------------------------------------------------------------------------------------- the other beamformers
# float32 on C = 5, F = 7 random SCMs (condition numbers up to about 1e3): solves and 40 power iterations keep
# about 1e-4 relative accuracy; a wrong normalisation, phase or eigenvector is off by O(1).

def _rank_one_plus(rng, f=7, c=5, floor=0.05):
    d = rng.standard_normal((f, c)) + 1j * rng.standard_normal((f, c))
    return np.einsum("fc,fd->fcd", d, d.conj()) + floor * _random_psd(rng, f, c), d


@pytest.mark.parametrize("ref", [0, 3])
def test_gev_ban_matches_the_scipy_loop_reference(rng, ref):
    phi_xx, _ = _rank_one_plus(rng)
    phi_bb = _random_psd(rng)
    got = aj.beamformer_weights(jnp.asarray(phi_xx, jnp.complex64), jnp.asarray(phi_bb, jnp.complex64), ref, "gev")
    want = reference.gev_ban(phi_xx, phi_bb, ref, aj.LOADING)
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-4 * np.abs(want).max())


def test_gev_reaches_the_largest_output_snr_and_beats_the_mvdr_per_bin(rng):
    phi_xx, phi_bb = _random_psd(rng, rank=3), _random_psd(rng)  # full-rank speech: the MVDR is not SNR-optimal
    xx, bb = jnp.asarray(phi_xx), jnp.asarray(phi_bb)
    per_bin = lambda w: np.real(np.einsum("fc,fcd,fd->f", w.conj(), phi_xx, w) /  # noqa: E731
                                np.einsum("fc,fcd,fd->f", w.conj(), phi_bb, w))
    gev, mvdr = (np.asarray(aj.beamformer_weights(xx, bb, 2, name, loading=0.0)) for name in ("gev", "mvdr"))
    largest = np.array([scipy_eigvalsh(phi_xx[i], phi_bb[i])[-1] for i in range(len(phi_xx))])
    np.testing.assert_allclose(per_bin(gev), largest, rtol=1e-9)
    assert np.all(per_bin(gev) >= per_bin(mvdr) * (1 - 1e-9)) and np.any(per_bin(gev) > 1.05 * per_bin(mvdr))


def scipy_eigvalsh(a, b):
    import scipy.linalg

    return scipy.linalg.eigh(a, b, eigvals_only=True)


def test_gev_phase_follows_the_reference_and_the_weights_do_not_depend_on_the_level(rng):
    phi_xx, _ = _rank_one_plus(rng)
    phi_bb = _random_psd(rng)
    every = np.asarray(aj.gev_weights_per_reference(jnp.asarray(phi_xx), jnp.asarray(phi_bb)))  # [R, F, C]
    cross = np.einsum("rfc,fcr->rf", every.conj(), phi_xx)  # wᵣᴴ Φ_XX uᵣ
    np.testing.assert_allclose(cross.imag, 0.0, atol=1e-9 * np.abs(cross).max())
    assert np.all(cross.real > 0)
    np.testing.assert_allclose(np.abs(every), np.abs(every[:1]).repeat(5, 0), rtol=1e-9)  # only the phase differs
    base = aj.beamformer_weights(jnp.asarray(phi_xx, jnp.complex64), jnp.asarray(phi_bb, jnp.complex64), 1, "gev")
    for scale in (1e-8, 1e8):
        scaled = aj.beamformer_weights(jnp.asarray(scale * phi_xx, jnp.complex64),
                                       jnp.asarray(scale * phi_bb, jnp.complex64), 1, "gev")
        np.testing.assert_allclose(scaled, base, atol=1e-4 * np.abs(base).max())


def test_mwf_matches_the_loop_reference_and_is_the_mmse_filter(rng):
    phi_xx, phi_bb = _random_psd(rng, rank=3), _random_psd(rng)
    for ref in (0, 4):
        got = aj.beamformer_weights(jnp.asarray(phi_xx), jnp.asarray(phi_bb), ref, "mwf")
        np.testing.assert_allclose(got, reference.mwf(phi_xx, phi_bb, ref, aj.LOADING), atol=1e-10)
    w = np.asarray(aj.beamformer_weights(jnp.asarray(phi_xx), jnp.asarray(phi_bb), 1, "mwf", loading=0.0))

    def mse(v):  # E|vᴴ y - x_1|² per bin with y = x + b, speech and noise uncorrelated
        e = v.copy()
        e[:, 1] -= 1.0
        return np.real(np.einsum("fc,fcd,fd->f", e.conj(), phi_xx, e) + np.einsum("fc,fcd,fd->f", v.conj(), phi_bb, v))

    for _ in range(5):
        step = 1e-3 * (rng.standard_normal(w.shape) + 1j * rng.standard_normal(w.shape))
        assert np.all(mse(w + step) > mse(w))
    mvdr = np.asarray(aj.beamformer_weights(jnp.asarray(phi_xx), jnp.asarray(phi_bb), 1, "mvdr", loading=0.0))
    assert np.all(mse(w) <= mse(mvdr))


def test_mwf_is_the_mvdr_times_the_single_channel_wiener_gain_on_rank_one_speech(rng):
    phi_xx, _ = _rank_one_plus(rng, floor=0.0)
    phi_bb = _random_psd(rng)
    xx, bb = jnp.asarray(phi_xx), jnp.asarray(phi_bb)
    mvdr, mwf = (np.asarray(aj.beamformer_weights(xx, bb, 2, name, loading=0.0)) for name in ("mvdr", "mwf"))
    snr = np.real(np.trace(np.linalg.solve(phi_bb, phi_xx), axis1=1, axis2=2))  # λ = tr(Φ_BB⁻¹ Φ_XX)
    np.testing.assert_allclose(mwf, mvdr * (snr / (1 + snr))[:, None], atol=1e-9 * np.abs(mvdr).max())


@pytest.mark.parametrize("name", ["gev", "mwf"])
def test_other_beamformers_are_finite_on_an_empty_mask_and_differentiable(rng, name):
    phi_bb = jnp.asarray(_random_psd(rng), jnp.complex64)
    zero = jnp.zeros_like(phi_bb)
    w = aj.beamformer_weights(zero, phi_bb, 0, name)
    assert np.all(np.asarray(w) == 0)
    phi_xx = jnp.asarray(_random_psd(rng, rank=2), jnp.complex64)
    grad = jax.grad(lambda s: aj.output_snr(aj.beamformer_weights(s.astype(phi_xx.dtype) * phi_xx, phi_bb, 0, name),
                                            phi_xx, phi_bb))(jnp.float32(1.0))
    assert np.isfinite(float(grad))


def test_the_registry_names_its_beamformers_and_the_mvdr_entry_is_the_paper_s(rng):
    phi_xx, phi_bb = jnp.asarray(_random_psd(rng)), jnp.asarray(_random_psd(rng))
    assert tuple(aj.BEAMFORMERS) == ("mvdr", "gev", "mwf")
    np.testing.assert_array_equal(aj.beamformer_weights(phi_xx, phi_bb, 3, "mvdr"), aj.mvdr_weights(phi_xx, phi_bb, 3))
    for name, every in aj.BEAMFORMERS.items():
        np.testing.assert_allclose(every(phi_xx, phi_bb, aj.LOADING)[3], aj.beamformer_weights(phi_xx, phi_bb, 3, name),
                                   atol=1e-12)
    with pytest.raises(ValueError, match=r"`beamformer` must be one of \('mvdr', 'gev', 'mwf'\); got 'lcmv'"):
        aj.beamformer_weights(phi_xx, phi_bb, 3, "lcmv")
