"""`room.realism.units`: drawn mic units, the mic and loudspeaker responses and their filters."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.fft

from armear_jax.room import realism as R
from tests.realism_helpers import FS


def test_draw_unit_is_deterministic_and_ideal_is_identity():
    a, b = R.draw_unit(R.LAB, 16), R.draw_unit(R.LAB, 16)
    for name in ("gain", "phase_rad", "highpass_hz", "position_error_m"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    for other in (R.draw_unit(R.LAB, 16, salt=1), R.draw_unit(dataclasses.replace(R.LAB, unit_seed=1), 16)):
        for name in ("gain", "phase_rad", "highpass_hz", "position_error_m"):
            assert not np.any(getattr(a, name) == getattr(other, name)), name
    ideal = R.draw_unit(R.IDEAL, 5)
    np.testing.assert_array_equal(ideal.gain, 1.0)
    np.testing.assert_array_equal(ideal.phase_rad, 0.0)
    np.testing.assert_array_equal(ideal.highpass_hz, 0.0)
    np.testing.assert_array_equal(ideal.position_error_m, 0.0)
    assert ideal.identity and not a.identity
    with pytest.raises(ValueError):
        a.gain[0] = 2.0  # read-only
    with pytest.raises(ValueError, match="salt"):
        R.draw_unit(R.LAB, 4, salt=-1)


def test_draw_unit_statistics_match_the_sigmas():
    n = 20000
    unit = R.draw_unit(R.LAB, n, salt=7)

    def check(samples, sigma, mean=0.0):
        samples = np.ravel(samples)
        m = samples.size
        # mean within 4 standard errors; variance within 4 sigma of the chi-square (m - 1) spread
        assert abs(samples.mean() - mean) < 4 * sigma / np.sqrt(m)
        assert abs(samples.var(ddof=1) / sigma**2 - 1) < 4 * np.sqrt(2 / (m - 1))

    check(20 * np.log10(unit.gain), 1.0)
    check(np.rad2deg(unit.phase_rad), 1.0)
    check(unit.highpass_hz / 100.0 - 1.0, 0.10)
    check(unit.position_error_m, 0.002)


def test_mic_response_leads_by_atan_and_is_minus_3_db_at_the_corner():
    unit = R.MicUnit(gain=[1.0, 2.0], phase_rad=[0.0, 0.3], highpass_hz=[100.0, 0.0], position_error_m=np.zeros((2, 3)))
    freqs = np.array([50.0, 100.0, 200.0, 1000.0, 4000.0])
    h = R.mic_response(unit, freqs)
    assert h.shape == (5, 2)
    np.testing.assert_allclose(np.angle(h[:, 0]), np.arctan(100.0 / freqs), atol=1e-12)
    assert np.rad2deg(np.angle(h[2, 0])) == pytest.approx(26.565, abs=1e-3)  # the doc's 26.6° at 200 Hz
    assert 20 * np.log10(abs(h[1, 0])) == pytest.approx(-10 * np.log10(2), abs=1e-9)
    np.testing.assert_allclose(h[:, 1], 2.0 * np.exp(0.3j), atol=1e-12)


def _numpy_filter(x, response_of_channel, fs):
    """Independent per-channel FFT filter: zero-pad to next_fast_len(2N), multiply, cut to N."""
    c, n = x.shape
    n_fft = scipy.fft.next_fast_len(2 * n, real=True)
    freqs = np.fft.rfftfreq(n_fft, 1 / fs)
    out = np.empty_like(x)
    for ch in range(c):
        out[ch] = np.fft.irfft(np.fft.rfft(x[ch], n_fft) * response_of_channel(ch, freqs), n_fft)[:n]
    return out


def test_apply_response_equals_a_numpy_filter_and_is_causal():
    unit = R.draw_unit(R.LAB, 3, salt=2)
    x = np.random.default_rng(1).standard_normal((3, 1000))

    def response(ch, f):
        s = 1j * f / unit.highpass_hz[ch]
        return unit.gain[ch] * np.exp(1j * unit.phase_rad[ch]) * s / (1 + s)

    ours = jax.jit(lambda s: R.apply_response(unit, s, FS))(jnp.asarray(x))
    np.testing.assert_allclose(np.asarray(ours), _numpy_filter(x, response, FS), atol=1e-12)
    # Without the constant phase, the high-pass is causal in e^{+jωt}: a step at sample 500 leaves
    # nothing before it, and jumps by the gain (h = g (δ - ωc e^{-ωc t})).
    causal = dataclasses.replace(unit, phase_rad=np.zeros(3))
    step = np.zeros((3, 1000))
    step[:, 500:] = 1.0
    y = np.asarray(R.apply_response(causal, jnp.asarray(step), FS))
    assert np.max(np.abs(y[:, :490])) < 1e-3 * np.max(np.abs(y))
    np.testing.assert_allclose(y[:, 500], unit.gain, rtol=0.05)
    with pytest.raises(ValueError, match="one channel per mic"):
        R.apply_response(unit, jnp.zeros((2, 100)), FS)


def test_speaker_response_is_a_butterworth_high_pass():
    freqs = np.array([5.6, 56.0, 5600.0])
    for order in (1, 2, 4):
        h = R.speaker_response(56.0, order, freqs)
        assert 20 * np.log10(abs(h[1])) == pytest.approx(-10 * np.log10(2), abs=1e-9)
        x = freqs / 56.0
        np.testing.assert_allclose(np.abs(h), np.sqrt(x ** (2 * order) / (1 + x ** (2 * order))), rtol=1e-12)
        # far above fc the lead is (fc/f)·Σ(-Re p_k) = (fc/f) / sin(π/2n)
        assert np.angle(h[2]) == pytest.approx(0.01 / np.sin(np.pi / (2 * order)), rel=0.01)
    unit = R.MicUnit([1.0], [0.0], [56.0], np.zeros((1, 3)))
    np.testing.assert_allclose(R.speaker_response(56.0, 1, freqs), R.mic_response(unit, freqs)[:, 0], atol=1e-12)
    x = jnp.asarray(np.random.default_rng(2).standard_normal((2, 300)))
    assert R.apply_speaker(x, 0.0, 4) is x
    two = R.MicUnit([1.0, 1.0], [0.0, 0.0], [56.0, 56.0], np.zeros((2, 3)))
    np.testing.assert_allclose(np.asarray(R.apply_speaker(x, 56.0, 1, FS)), np.asarray(R.apply_response(two, x, FS)),
                               atol=1e-12)
