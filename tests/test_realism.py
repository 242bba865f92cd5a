"""The realism chain against docs/realism.md and physics: presets, unit errors, responses, floors, converter."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.fft
import scipy.signal

from armear_jax.room import realism as R

FS = 16000
P_REF = 20e-6


def _key(seed=0):
    return jax.random.PRNGKey(seed)


# --- presets -------------------------------------------------------------------------------------------

def test_lab_preset_has_the_documented_values():
    expected = dict(scattering=True, mic_gain_sigma_db=1.0, mic_phase_sigma_deg=1.0, mic_highpass_hz=100.0,
                    mic_highpass_sigma=0.10, mic_position_sigma_m=0.002, mic_self_noise_psd=6.8e-11, adc_bits=24,
                    adc_dynamic_range_db=114.0, adc_full_scale_db_spl=113.0, mic_aop_db_spl=126.0,
                    shotgun_self_noise_dba=20.0, room_tone_rc=35.0, room_tone_f_min_hz=63.0, ego_noise=False,
                    ego_noise_hold_dba_1m=30.0, ego_noise_move_dba_1m=50.0, talker_speaker_f_low_hz=56.0,
                    noise_speaker_f_low_hz=100.0, noise_speaker_order=2, talker_level_dba_1m=60.0)
    for name, value in expected.items():
        assert getattr(R.LAB, name) == value, name
    assert R.IDEAL == R.Realism() and R.IDEAL.ideal and not R.LAB.ideal
    assert R.realism_preset("lab") is R.LAB and R.realism_preset("ideal") is R.IDEAL
    with pytest.raises(ValueError, match="'ideal', 'lab'"):
        R.realism_preset("paper")
    hash(R.LAB)  # usable as a static jit argument


def test_with_only_switches_exactly_one_group():
    names = [f.name for f in dataclasses.fields(R.Realism)]
    switched = set()
    for effect in R.EFFECTS:
        config = R.with_only(effect)
        assert not config.ideal, effect
        changed = {n for n in names if getattr(config, n) != getattr(R.IDEAL, n)}
        assert changed, effect
        for n in changed - {"ego_noise"}:
            assert getattr(config, n) == getattr(R.LAB, n), (effect, n)
        assert config.ego_noise == (effect == "ego_noise")  # on only here: LAB keeps it off (docs §4)
        switched |= changed - {"talker_level_dba_1m"}
        absolute = effect in ("self_noise", "room_tone", "ego_noise")
        assert (config.talker_level_dba_1m == 60.0) == absolute, effect
        # the other groups stay ideal
        for other in R.EFFECTS:
            if other != effect:
                assert not (changed & set(R._GROUPS[other])), (effect, other)
    # together the groups cover every lab setting that differs from ideal
    assert switched - {"ego_noise"} == {n for n in names if getattr(R.LAB, n) != getattr(R.IDEAL, n)} - {
        "talker_level_dba_1m"}
    assert set(R.EFFECTS) == {"scattering", "mic_mismatch", "self_noise", "room_tone", "ego_noise", "loudspeakers"}
    with pytest.raises(ValueError, match="mic_mismatch"):
        R.with_only("everything")


@pytest.mark.parametrize("field, value, message", [
    ("mic_gain_sigma_db", -1.0, "mic_gain_sigma_db"),
    ("mic_highpass_sigma", float("nan"), "mic_highpass_sigma"),
    ("mic_self_noise_psd", -1e-12, "mic_self_noise_psd"),
    ("adc_bits", -1, "adc_bits"),
    ("adc_bits", 1, "adc_bits"),
    ("adc_bits", 24.0, "adc_bits"),
    ("adc_dynamic_range_db", -3.0, "adc_dynamic_range_db"),
    ("room_tone_rc", float("inf"), "room_tone_rc"),
    ("room_tone_f_min_hz", 0.0, "room_tone_f_min_hz"),
    ("noise_speaker_order", 0, "noise_speaker_order"),
    ("scattering", 1, "scattering"),
    ("unit_seed", -2, "unit_seed"),
    ("talker_level_dba_1m", "60", "talker_level_dba_1m"),
])
def test_realism_rejects_bad_values(field, value, message):
    with pytest.raises(ValueError, match=message):
        R.Realism(**{field: value})


# --- A-weighting and levels --------------------------------------------------------------------------

# IEC 61672-1 Table 3, 0.1 dB, by band index n: the table is for the exact frequencies 1000·10^(n/10) Hz
# (31.5 Hz is 31.62 Hz, where the slope is 0.7 dB per 1 %), so the analytic form agrees within its rounding.
IEC_TABLE = {-15: -39.4, -12: -26.2, -10: -19.1, -9: -16.1, -6: -8.6, -3: -3.2, 0: 0.0, 3: 1.2, 6: 1.0, 9: -1.1,
             10: -2.5}


def test_a_weighting_matches_the_iec_table():
    freqs = 1000.0 * 10.0 ** (np.array(list(IEC_TABLE)) / 10)
    np.testing.assert_allclose(R.a_weighting_db(freqs), list(IEC_TABLE.values()), atol=0.05 + 1e-3)
    assert abs(R.a_weighting_db(1000.0)) < 0.01
    assert R.a_weighting_db(0.0) == -np.inf


def test_a_weighted_level_of_sines_and_calibration():
    t = np.arange(FS) / FS
    for f in (100.0, 1000.0, 4000.0):  # on-bin sines of 1 Pa RMS: the level is exact
        level = R.a_weighted_level_db(np.sqrt(2) * np.sin(2 * np.pi * f * t), FS)
        assert level == pytest.approx(20 * np.log10(1 / P_REF) + R.a_weighting_db(f), abs=1e-9)
    nyquist = np.tile([1.0, -1.0], 50)  # 1 Pa RMS in the Nyquist bin, which has no mirror image
    assert R.a_weighted_level_db(nyquist, FS) == pytest.approx(20 * np.log10(1 / P_REF) + R.a_weighting_db(FS / 2),
                                                               abs=1e-9)
    dry = np.random.default_rng(0).standard_normal(8000) * 1e-3
    calibrated = R.calibrate_speech(dry, 60.0, FS)
    assert R.a_weighted_level_db(calibrated, FS) == pytest.approx(60.0, abs=1e-9)
    np.testing.assert_allclose(calibrated / dry, calibrated[0] / dry[0])  # a pure gain
    assert R.a_weighted_level_db(np.zeros(64)) == -np.inf
    with pytest.raises(ValueError, match="no A-weighted energy"):
        R.calibrate_speech(np.zeros(64), 60.0)
    with pytest.raises(ValueError, match=r"\[N\]"):
        R.calibrate_speech(np.ones((2, 64)), 60.0)


def test_dba_to_white_psd_gives_the_documented_self_noise():
    psd = R.dba_to_white_psd(31.5)
    assert psd == pytest.approx(6.77e-11, rel=0.01)
    # White noise of that PSD at 16 kHz has 31.5 dB(A) (A-weighting below 20 Hz adds < 0.001 dB).
    # The level of N = 320k Gaussian samples has a sampling error of about 4.34 sqrt(2 / N_eff) ~ 0.02 dB.
    noise = np.asarray(R.self_noise(_key(3), psd, 1, 20 * FS, FS))[0]
    assert R.a_weighted_level_db(noise, FS) == pytest.approx(31.5, abs=0.05)
    with pytest.raises(ValueError, match="f_low < f_high"):
        R.dba_to_white_psd(30.0, 8000.0, 20.0)


# --- array units -------------------------------------------------------------------------------------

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


# --- floors ------------------------------------------------------------------------------------------

def test_self_noise_variance_is_psd_times_fs_over_two():
    psd, n = 6.8e-11, 200_000
    noise = np.asarray(R.self_noise(_key(1), psd, 2, n, FS))
    variance = psd * FS / 2
    # the variance estimator of N Gaussian samples has a standard deviation of variance * sqrt(2 / N)
    np.testing.assert_allclose(noise.var(axis=1), variance, rtol=4 * np.sqrt(2 / n))
    assert abs(np.corrcoef(noise)[0, 1]) < 4 / np.sqrt(n)  # spatially white
    with pytest.raises(ValueError, match="psd"):
        R.self_noise(_key(1), -1.0, 2, 10)


@pytest.fixture(scope="module")
def tone_pair():
    mics = np.array([[1.0, 2.0, 1.0], [1.1, 2.0, 1.0]])  # 0.1 m apart
    return mics, np.asarray(R.room_tone(_key(5), R.LAB, jnp.asarray(mics), 16 * FS, FS))


def test_room_tone_level_and_spectrum_follow_the_rc_curve(tone_pair):
    _, tone = tone_pair
    assert R.room_tone_psd(35.0, [1000.0])[0] == pytest.approx(1.8e-9, rel=0.01)
    np.testing.assert_allclose(R.room_tone_psd(45.0, [250.0, 2000.0]), 10 * R.room_tone_psd(35.0, [250.0, 2000.0]),
                               rtol=1e-9)  # 10 dB more rating, 10 dB more power at every frequency
    assert R.room_tone_psd(35.0, [0.0])[0] == 0.0
    np.testing.assert_allclose(R.room_tone_psd(35.0, [20.0, 40.0]), R.room_tone_psd(35.0, [63.0])[0])  # flat below
    for ch in range(2):
        assert R.a_weighted_level_db(tone[ch], FS) == pytest.approx(42.0, abs=1.0)  # docs §3: derived 42 dB(A)
    freqs, welch = scipy.signal.welch(tone, FS, nperseg=1024)  # about 500 averages: ~0.2 dB per bin
    band = (freqs >= 125) & (freqs <= 4000)
    error_db = 10 * np.log10(welch[:, band] / R.room_tone_psd(35.0, freqs[band]))
    assert np.max(np.abs(error_db)) < 1.0


def test_room_tone_coherence_is_the_diffuse_sinc(tone_pair):
    mics, tone = tone_pair
    nperseg = 512
    freqs, msc = scipy.signal.coherence(tone[0], tone[1], FS, nperseg=nperseg)
    _, cross = scipy.signal.csd(tone[0], tone[1], FS, nperseg=nperseg)
    _, auto0 = scipy.signal.welch(tone[0], FS, nperseg=nperseg)
    _, auto1 = scipy.signal.welch(tone[1], FS, nperseg=nperseg)
    d = np.linalg.norm(mics[0] - mics[1])
    gamma = np.sinc(2 * freqs * d / 343.0)
    band = (freqs >= 100) & (freqs <= 7000)
    # K independent segments: the MSC estimator's spread is about sqrt(2/K)·|γ|(1 - γ²) <= 0.385 sqrt(2/K),
    # its bias (1 - γ²)²/K; Welch's 50 % overlap gives more than K = N / nperseg averages, so this bound holds.
    k = tone.shape[1] // nperseg
    bound = 4 * 0.385 * np.sqrt(2 / k) + 1 / k
    assert np.max(np.abs(msc[band] - gamma[band] ** 2)) < bound
    real = (cross.real / np.sqrt(auto0 * auto1))[band]
    assert np.max(np.abs(real - gamma[band])) < bound  # the sign too: negative lobe past c / 2d = 1.7 kHz
    with pytest.raises(ValueError, match="room_tone_rc"):
        R.room_tone(_key(0), R.IDEAL, jnp.asarray(mics), 100)


def test_ego_noise_holding_level_and_tones():
    n = 4 * FS
    config = R.with_only("ego_noise")
    signals = np.asarray(R.ego_noise_signals(_key(9), config, n, FS))
    assert signals.shape == (8, n)
    # independent sources: their powers add to the hold level; the level's sampling error is ~0.02 dB
    assert R.a_weighted_level_db(signals.sum(axis=0), FS) == pytest.approx(30.0, abs=0.5)
    for s in range(8):
        assert R.a_weighted_level_db(signals[s], FS) == pytest.approx(30.0 - 10 * np.log10(8), abs=0.3)
    tones = np.asarray(R.ego_noise_tone_frequencies(_key(9), 8))
    assert np.all((tones >= 200) & (tones <= 4000)) and len(np.unique(tones)) == 8
    freqs, psd = scipy.signal.welch(signals, FS, nperseg=4096)
    for s, f in enumerate(tones):
        peak = np.argmax(psd[s] * ((freqs > 150) & (freqs < 4500)))
        assert abs(freqs[peak] - f) <= FS / 4096, s
        floor = np.median(psd[s][(freqs > 150) & (freqs < 7000)])
        assert psd[s][peak] > 4 * floor, s  # the tone stands out of the flat broadband
    np.testing.assert_array_equal(np.asarray(R.ego_noise_signals(_key(9), config, n, FS, joint_speed=np.zeros(7))),
                                  signals)
    with pytest.raises(ValueError, match=r"\[7\]"):
        R.ego_noise_signals(_key(9), config, n, FS, joint_speed=np.zeros(6))


def test_ego_noise_moving_joint_adds_its_share_with_harmonics():
    n = 4 * FS
    config = R.with_only("ego_noise")
    speed = np.zeros(7)
    speed[2] = R.GEN3_JOINT_SPEED_LIMITS[2]  # joint 3 at full speed: f0 = 500 Hz
    signals = np.asarray(R.ego_noise_signals(7, config, n, FS, joint_speed=speed))
    hold = P_REF**2 * 10 ** (3.0) / 8
    move = P_REF**2 * 10 ** (5.0) / 7
    assert R.a_weighted_level_db(signals[2], FS) == pytest.approx(10 * np.log10((hold + move) / P_REF**2), abs=0.3)
    assert R.a_weighted_level_db(signals[3], FS) == pytest.approx(10 * np.log10(hold / P_REF**2), abs=0.3)
    freqs, psd = scipy.signal.welch(signals[2], FS, nperseg=4096)
    floor = np.median(psd[(freqs > 150) & (freqs < 7000)])
    for k in (1, 2, 3):
        assert psd[np.argmin(np.abs(freqs - 500.0 * k))] > 10 * floor, k


# --- converter ---------------------------------------------------------------------------------------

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
