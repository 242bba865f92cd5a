"""`room.realism.converter`: the converter (`quantise`) and the whole chain for one device (`capture`)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armear_jax.room import realism as R
from tests.realism_helpers import FS, P_REF, key as _key


def test_quantise_steps_error_and_clipping():
    config = R.Realism(adc_bits=8)
    peak = P_REF * 10 ** (113 / 20) * np.sqrt(2)
    assert R.full_scale_peak(config) == pytest.approx(peak, rel=1e-12)
    step = peak / 2**7
    n = 100_000
    x = jnp.asarray(np.random.default_rng(4).standard_normal((2, n)) * 0.2 * peak)
    recorded = np.asarray(R.quantise(config, x))
    codes = recorded / step
    np.testing.assert_allclose(codes, np.round(codes), atol=1e-9)
    assert np.min(np.diff(np.unique(codes))) == pytest.approx(1.0)
    error = recorded - np.asarray(x)
    assert np.max(np.abs(error)) <= step / 2 * (1 + 1e-9)
    # uniform error: E[e²] = Δ²/12 with the estimator's spread Δ² sqrt(1/180 / N) per channel
    np.testing.assert_allclose(np.mean(error**2, axis=1), step**2 / 12, atol=4 * step**2 * np.sqrt(1 / 180 / n))
    loud = np.asarray(R.quantise(config, 10 * x))
    assert np.max(loud) == pytest.approx((2**7 - 1) * step) and np.min(loud) == pytest.approx(-peak)


def test_quantise_converter_noise_and_aop():
    config = R.Realism(adc_dynamic_range_db=60.0)
    peak = R.full_scale_peak(config)
    n = 100_000
    x = jnp.zeros((1, n))
    noise = np.asarray(R.quantise(config, x, _key(2)))
    sigma = peak / np.sqrt(2) * 1e-3
    assert noise.var() == pytest.approx(sigma**2, rel=4 * np.sqrt(2 / n))
    with pytest.raises(ValueError, match="key"):
        R.quantise(config, x)
    aop = R.Realism(mic_aop_db_spl=100.0)
    clipped = np.asarray(R.quantise(aop, jnp.full((1, 4), 1e3)))
    np.testing.assert_allclose(clipped, P_REF * 10**5 * np.sqrt(2))
    with pytest.raises(ValueError, match=r"\[C, N\]"):
        R.quantise(config, jnp.zeros(10), _key(0))


# --- the chain ---------------------------------------------------------------------------------------

def _images(c=3, n=4000, seed=0):
    rng = np.random.default_rng(seed)
    mics = rng.uniform(0, 1, (c, 3))
    return jnp.asarray(rng.standard_normal((c, n)) * 0.02), jnp.asarray(rng.standard_normal((c, n)) * 0.01), mics


def test_ideal_capture_returns_its_inputs_exactly():
    speech, noise, mics = _images()
    unit = R.draw_unit(R.IDEAL, 3)
    for shotgun in (False, True):
        s, v = R.capture(R.IDEAL, unit, _key(0), speech, noise, mics, FS, shotgun=shotgun)
        np.testing.assert_array_equal(np.asarray(s), np.asarray(speech))
        np.testing.assert_array_equal(np.asarray(v), np.asarray(noise))


def test_capture_filters_speech_and_adds_floors_to_noise():
    speech, noise, mics = _images()
    unit = R.draw_unit(R.LAB, 3)
    s, v = R.capture(R.with_only("mic_mismatch"), unit, _key(0), speech, noise, mics, FS)
    np.testing.assert_allclose(np.asarray(s), np.asarray(R.apply_response(unit, speech, FS)), atol=1e-15)
    np.testing.assert_allclose(np.asarray(v), np.asarray(R.apply_response(unit, noise, FS)), atol=1e-15)
    # self-noise goes to the noise only, at its PSD; the 24-bit converter's error is ~1e-6 of it
    config = dataclasses.replace(R.with_only("self_noise"), mic_aop_db_spl=0.0)
    n = 200_000
    zeros = jnp.zeros((2, n))
    s, v = R.capture(config, R.draw_unit(config, 2), _key(1), zeros, zeros, mics[:2], FS)
    np.testing.assert_array_equal(np.asarray(s), 0.0)
    np.testing.assert_allclose(np.var(np.asarray(v), axis=1), 6.8e-11 * FS / 2, rtol=4 * np.sqrt(2 / n) + 0.01)
    _, v = R.capture(config, R.draw_unit(config, 1), _key(1), zeros[:1], zeros[:1], mics[:1], FS, shotgun=True)
    np.testing.assert_allclose(np.var(np.asarray(v)), R.dba_to_white_psd(20.0) * FS / 2, rtol=4 * np.sqrt(2 / n) + 0.01)
    # the converter's error is on the sum and lands in the noise: the recording is on the grid
    lab = jax.jit(lambda k, a, b: R.capture(R.LAB, unit, k, a, b, jnp.asarray(mics), FS))
    s, v = lab(_key(2), speech, noise)
    step = R.full_scale_peak(R.LAB) / 2**23
    codes = np.asarray(s + v) / step
    np.testing.assert_allclose(codes, np.round(codes), atol=1e-6)


def test_capture_rejects_mismatched_inputs():
    speech, noise, mics = _images()
    unit = R.draw_unit(R.LAB, 3)
    with pytest.raises(ValueError, match="same shape"):
        R.capture(R.LAB, unit, _key(0), speech, noise[:, :10], mics)
    with pytest.raises(ValueError, match="mics_true"):
        R.capture(R.LAB, unit, _key(0), speech, noise, mics[:2])
    with pytest.raises(ValueError, match="one channel per mic"):
        R.capture(R.LAB, R.draw_unit(R.LAB, 4), _key(0), speech, noise, mics)
    with pytest.raises(ValueError, match=r"position_error_m \[C, 3\]"):
        R.MicUnit([1.0, 1.0], [0.0, 0.0], [0.0, 0.0], np.zeros((2, 2)))
