"""`room.realism.levels` against IEC 61672 and physics: A-weighting, dB(A) levels, calibration and white PSDs."""

import numpy as np
import pytest

from armear_jax.room import realism as R
from tests.realism_helpers import FS, P_REF, key as _key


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
