"""The links' scattering model (`room.scattering`) against the exact rigid-sphere series and physics.

The oracle is tests/scattering_reference.py (SciPy's spherical Bessel functions, adaptive truncation,
float64), written independently of the JAX recursions. The issue's bound is 1 dB and 10° up to 4 kHz in the
lit and the shadow zone; the float32 bound is tighter: the series has at most ~25 terms of size O(1), each
with a few ulps of rounding, so 1e-3 relative (about 0.01 dB, 0.06°) covers it with a wide margin.
"""

import numpy as np
import jax
import jax.numpy as jnp
import pytest

from armear_jax import arm as A
from armear_jax import room as R
from armear_jax.room.scattering import Scatterers, scattering_factor, series_terms, sphere_scattering
from tests import scattering_reference as oracle

A_SPHERE = 0.05
FREQS = np.array([31.25, 125.0, 250.0, 500.0, 1000.0, 1500.0, 2000.0, 3000.0, 4000.0])
GAMMA_LIT = np.deg2rad([0.0, 30.0, 60.0])
GAMMA_SHADOW = np.deg2rad([120.0, 150.0, 180.0])
SOURCE = np.array([1.2, 0.0, 0.0])


def _ring(radius, gamma, tilt=0.4):
    """Points at `radius` from the origin, at angles `gamma` from +x (the source side), off the xy plane."""
    return radius * np.stack([np.cos(gamma), np.sin(gamma) * np.cos(tilt), np.sin(gamma) * np.sin(tilt)], -1)


def _oracle_ratio(freqs, mics, source=SOURCE, a=A_SPHERE):
    return np.stack([oracle.rigid_sphere_point_source(k, a, source, mics) / oracle.free_field_point_source(
        k, source, mics) for k in oracle.wavenumber(np.asarray(freqs))])


def _model_ratio(freqs, mics, source=SOURCE, a=A_SPHERE):
    k = jnp.asarray(2 * np.pi * np.asarray(freqs) / oracle.SPEED_OF_SOUND, jnp.float32)
    return np.asarray(sphere_scattering(k, jnp.float32(a), jnp.asarray(mics, jnp.float32),
                                        jnp.asarray(source, jnp.float32), jnp.zeros(3, jnp.float32),
                                        series_terms(float(np.max(freqs)), a)))


@pytest.mark.parametrize("zone", ["lit", "shadow"])
@pytest.mark.parametrize("stand_off", [1.0, 1.3])  # on the surface (a flush mic) and 1.5 cm off it
def test_sphere_matches_the_exact_series_up_to_4_khz(zone, stand_off):
    mics = _ring(A_SPHERE * stand_off, GAMMA_LIT if zone == "lit" else GAMMA_SHADOW)
    model, exact = _model_ratio(FREQS, mics), _oracle_ratio(FREQS, mics)
    error_db = np.abs(20 * np.log10(np.abs(model) / np.abs(exact)))
    error_deg = np.abs(np.rad2deg(np.angle(model / exact)))
    assert error_db.max() < 1.0 and error_deg.max() < 10.0  # the bound
    np.testing.assert_allclose(model, exact, rtol=1e-3)  # the float32 bound
    # and the effect is real: the body changes the field by decibels at 4 kHz (so the check is not vacuous)
    assert np.abs(20 * np.log10(np.abs(exact[-1]))).max() > 1.0


def test_sphere_is_accurate_at_8_khz_at_zeros_of_the_bessel_functions_and_near_dc():
    # k a = π is a zero of j_0, 4.4934 one of j_1: the continued fraction's guarded division must not lose them
    special = np.array([np.pi, 4.493409, 7.725252]) / A_SPHERE * oracle.SPEED_OF_SOUND / (2 * np.pi)
    freqs = np.concatenate([[0.5, 8000.0], special])
    mics = _ring(A_SPHERE, np.deg2rad([0.0, 90.0, 180.0]))
    model, exact = _model_ratio(freqs, mics), _oracle_ratio(freqs, mics)
    assert np.all(np.isfinite(model))
    np.testing.assert_allclose(model, exact, rtol=2e-3)
    np.testing.assert_allclose(_model_ratio([0.0], mics)[0], exact[0], rtol=1e-3)  # f = 0: the static limit


def test_lit_side_doubles_pressure_and_long_waves_pass():
    mics = _ring(A_SPHERE, np.deg2rad([0.0, 180.0]))
    model = _model_ratio([50.0, 8000.0], mics, source=np.array([30.0, 0.0, 0.0]))
    assert abs(model[0]).max() < 1.01 and abs(model[0]).min() > 0.99  # ka = 0.05: the sphere is invisible
    assert 5.0 < 20 * np.log10(abs(model[1, 0])) < 6.1  # ka = 7.3, facing the source: towards +6 dB


def test_reciprocity():
    mics = _ring(A_SPHERE * 1.2, np.deg2rad([20.0, 100.0, 170.0]))
    source = np.array([0.3, -0.2, 0.1])
    forward = _model_ratio(FREQS, mics, source=source)
    backward = np.stack([_model_ratio(FREQS, source[None], source=m)[:, 0] for m in mics], -1)
    np.testing.assert_allclose(forward, backward, rtol=1e-4)


def test_scattering_factor_is_one_far_from_every_link_and_sphere_on_a_point_link():
    centre = np.array([0.2, -0.1, 0.4])
    point = Scatterers(jnp.asarray([centre], jnp.float32), jnp.asarray([centre], jnp.float32),
                       jnp.asarray([A_SPHERE], jnp.float32))
    mics = centre + _ring(1.1 * A_SPHERE, np.deg2rad([0.0, 90.0, 180.0]))  # 5 mm clear: the radius stays
    source = centre + SOURCE
    factor = np.asarray(scattering_factor(point, jnp.asarray(mics, jnp.float32),
                                          jnp.asarray(source[None], jnp.float32), FREQS))[:, :, 0]
    np.testing.assert_allclose(factor, _oracle_ratio(FREQS, mics - centre), rtol=1e-3)
    far = np.asarray(scattering_factor(point, jnp.asarray(mics + 40.0, jnp.float32),
                                       jnp.asarray(source[None] + 41.0, jnp.float32), FREQS))
    np.testing.assert_allclose(far, 1.0, atol=3e-3)  # a 5 cm body 40 m away: below a/(2 r) ~ 1e-3


def test_a_link_between_source_and_mic_shadows_and_a_mic_on_a_link_is_outside_it():
    # a 40 cm link of radius 5 cm across the line of sight, 10 cm in front of mic 0 and 4 cm off its axis (right
    # behind a sphere's centre is its bright spot); mic 1 off to the side; mic 2 inside the capsule
    src = np.array([1.5, 0.0, 0.0])
    mics = np.array([[0.0, 0.04, 0.0], [0.0, 0.6, 0.0], [0.1 + 0.03, 0.0, 0.0]])
    link = Scatterers(jnp.asarray([[0.1, 0.0, -0.2]], jnp.float32), jnp.asarray([[0.1, 0.0, 0.2]], jnp.float32),
                      jnp.asarray([0.05], jnp.float32))
    factor = np.asarray(scattering_factor(link, jnp.asarray(mics, jnp.float32), jnp.asarray(src[None], jnp.float32),
                                          np.array([100.0, 4000.0, 6000.0])))[:, :, 0]
    level = 20 * np.log10(np.abs(factor))
    assert abs(level[0, 0]) < 0.5 and level[1:, 0].mean() < -3.0  # long waves pass, short ones are shadowed
    assert np.abs(level[:, 1]).max() < 1.0  # the clear path: barely touched
    assert np.all(np.isfinite(factor[:, 2]))  # the radius shrank under the mic that sits on the link


@pytest.fixture(scope="module")
def arm_stat_1():
    model = A.build_arm()
    q = jnp.asarray(A.named_pose("stat_1"), jnp.float32)
    return model, q


def test_transfer_function_and_rir_scatter_the_same_way(arm_stat_1):
    model, q = arm_stat_1
    frames = A.forward_kinematics(model, q)
    links = R.arm_scatterers(model, frames, order=1)
    room = R.shoebox((5.0, 5.0, 2.75), rt60=0.3)
    src = jnp.asarray(R.position_from_doa(170.0, 1.5, 0.8), jnp.float32)
    mics = frames.mic_positions
    freqs = np.fft.rfftfreq(512, 1 / 16000)
    h_free = np.asarray(R.transfer_function(room, src, mics, freqs, 3))
    h_scat = np.asarray(R.transfer_function(room, src, mics, freqs, 3, scattering=links))
    # order 0 against order 1: the scattered correction of a first-order image changes the result
    h_direct_only = np.asarray(R.transfer_function(room, src, mics, freqs, 3,
                                                   scattering=R.arm_scatterers(model, frames, order=0)))
    assert np.abs(h_scat - h_direct_only).max() > 1e-3 * np.abs(h_free).max()
    n = 8000
    rir_free = np.asarray(R.room_impulse_response(room, src, mics, n, 3))
    rir_scat = np.asarray(R.room_impulse_response(room, src, mics, n, 3, scattering=links))
    grid = np.fft.rfft(np.pad(rir_scat - rir_free, ((0, 0), (0, 32768 - n))), axis=-1)[:, ::64][:, :257].T
    exact = h_scat - h_free  # the scattered part only: independent of the RIR's own fractional delays
    band = slice(3, 240)  # 94 Hz - 7.5 kHz, clear of the high-pass and of the band edge
    scale = np.abs(h_free[band]).mean()
    assert np.abs(exact[band]).mean() > 0.05 * scale  # the arm does change these transfer functions
    assert np.abs(grid[band] - exact[band]).mean() < 0.05 * np.abs(exact[band]).mean()


def test_scattering_is_differentiable_in_the_joint_angles(arm_stat_1):
    model, q = arm_stat_1
    room = R.shoebox((5.0, 5.0, 2.75), rt60=0.3)
    src = jnp.asarray(R.position_from_doa(170.0, 1.5, 0.8), jnp.float32)
    freqs = np.linspace(200.0, 4000.0, 20)

    def energy(q):
        frames = A.forward_kinematics(model, q)
        h = R.transfer_function(room, src, frames.mic_positions, freqs, 1,
                                scattering=R.arm_scatterers(model, frames, order=1))
        return jnp.sum(jnp.abs(h) ** 2)

    grad = np.asarray(jax.jit(jax.grad(energy))(q))
    assert np.all(np.isfinite(grad))
    direction = jnp.asarray([0.0, 0.3, 0.0, -0.2, 0.0, 0.4, 0.0], jnp.float32)
    # central difference in float32: truncation O(step²) (the sliding sphere centres curve the energy: 1e-2 rad is
    # 35 % off, 1e-3 rad 1 %), rounding O(eps E / step) ~ 1e-4 relative
    step = 1e-3
    energy = jax.jit(energy)
    fd = (float(energy(q + step * direction)) - float(energy(q - step * direction))) / (2 * step)
    np.testing.assert_allclose(float(np.dot(grad, np.asarray(direction))), fd, rtol=0.03)
