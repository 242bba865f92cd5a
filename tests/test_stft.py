import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal

import armear_jax as aj


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_matches_scipy_stft(rng, dtype):
    x = rng.standard_normal((3, 4000)).astype(dtype)
    window = scipy.signal.get_window("hann", 512) ** 0.5
    _, _, expected = scipy.signal.stft(x, nperseg=512, noverlap=384, window=window)
    got = np.asarray(aj.stft(jnp.asarray(x)))
    tol = 1e-3 if dtype == np.float32 else 1e-9
    assert got.shape == expected.shape == (3, 257, aj.num_frames(4000))
    np.testing.assert_allclose(got, expected * window.sum(), atol=tol * np.abs(got).max())


@pytest.mark.parametrize("n", [512, 1000, 16000, 16001])
def test_perfect_reconstruction(rng, n):
    x = rng.standard_normal((2, n))
    np.testing.assert_allclose(np.asarray(aj.istft(aj.stft(jnp.asarray(x)), n)), x, atol=1e-10)


def test_perfect_reconstruction_other_window(rng):
    config = aj.StftConfig(n_fft=256, hop=128, window="hann")
    x = rng.standard_normal((1, 3000))
    np.testing.assert_allclose(np.asarray(aj.istft(aj.stft(jnp.asarray(x), config), 3000, config)), x, atol=1e-10)


def test_matches_scipy_istft(rng):
    x = rng.standard_normal((2, 2048))
    window = scipy.signal.get_window("hann", 512) ** 0.5
    spec = np.asarray(aj.stft(jnp.asarray(x)))
    _, expected = scipy.signal.istft(spec / window.sum(), nperseg=512, noverlap=384, window=window)
    np.testing.assert_allclose(np.asarray(aj.istft(jnp.asarray(spec), 2048)), expected[:, :2048], atol=1e-10)


def test_jit_vmap_and_grad(rng):
    x = jnp.asarray(rng.standard_normal((2, 3, 1000)))
    batched = jax.vmap(aj.stft)(x)
    np.testing.assert_allclose(batched[1], aj.stft(x[1]), atol=1e-12)
    np.testing.assert_allclose(jax.jit(aj.stft)(x[0]), aj.stft(x[0]), atol=1e-12)
    grad = jax.grad(lambda s: jnp.sum(aj.safe_abs(aj.stft(s))))(jnp.zeros((2, 1000)))
    assert np.all(np.isfinite(grad))


def test_bad_input():
    with pytest.raises(ValueError, match=r"\[C, N\].*got shape \(1000,\)"):
        aj.stft(jnp.zeros(1000))
    with pytest.raises(ValueError, match="real floating"):
        aj.stft(jnp.zeros((2, 1000), jnp.complex64))
    with pytest.raises(ValueError, match="NaN or Inf"):
        aj.stft(jnp.full((2, 1000), jnp.nan))
    with pytest.raises(Exception, match="NaN or Inf"):
        jax.block_until_ready(jax.jit(aj.stft)(jnp.full((2, 1000), jnp.inf)))
    with pytest.raises(ValueError, match=r"\[C, F, T\].*257 along axis 1"):
        aj.istft(jnp.zeros((2, 129, 10), jnp.complex64))
    with pytest.raises(ValueError, match="length"):
        aj.istft(jnp.zeros((2, 257, 10), jnp.complex64), length=10_000)
    with pytest.raises(ValueError, match="overlap-add"):
        aj.StftConfig(n_fft=512, hop=512, window=np.r_[np.ones(256), np.zeros(256)])


def test_stft_config_is_immutable_hashable_and_leaves_the_callers_window_alone():
    """Kills: a settable field (a jit-static config changed after its programs were cached), the window shared
    with the caller (made read-only under them, or changed by them afterwards), equality by identity."""
    import dataclasses

    import pytest

    from armear_jax.stft import sqrt_hann

    window = sqrt_hann(64)
    config = aj.StftConfig(n_fft=64, hop=16, window=window)
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.hop = 32
    with pytest.raises(ValueError):
        config.window[0] = 1.0
    window[0] = 0.5  # the caller's array stays theirs
    assert config.window[0] == 0.0
    assert config == aj.StftConfig(n_fft=64, hop=16) and hash(config) == hash(aj.StftConfig(n_fft=64, hop=16))
    assert config != aj.StftConfig(n_fft=64, hop=16, window="hann")
