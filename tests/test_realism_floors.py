"""`room.realism.floors`: the self-noise, the diffuse room tone and the arm's ego-noise, at their levels and
spectra."""

import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal

from armear_jax.room import realism as R
from tests.realism_helpers import FS, P_REF, key as _key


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
