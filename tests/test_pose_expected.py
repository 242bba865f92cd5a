"""The expected-SDR objective against the renderer it models, plain-loop references and physical properties."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armear_jax import arm as A
from armear_jax import pose_optimisation as O
from armear_jax import simulation as S
from armear_jax.room.propagation import room_impulse_response
from armear_jax.stft import StftConfig, stft


def test_window_coherence_is_the_windows_normalised_autocorrelation():
    w = np.asarray(StftConfig().window, float)
    lags = np.array([0, 1, 37, 128, 255, 256, 400, 511])
    loop = [sum(w[n] * w[n + d] for n in range(len(w) - d)) / sum(v * v for v in w) for d in lags]
    got = np.asarray(O.window_coherence(jnp.asarray(lags, jnp.float32)))
    np.testing.assert_allclose(got, loop, atol=1e-6)
    np.testing.assert_allclose(np.asarray(O.window_coherence(-jnp.asarray(lags, jnp.float32))), loop, atol=1e-6)
    assert float(O.window_coherence(jnp.asarray(512.0))) == 0.0 and float(O.window_coherence(jnp.asarray(9e3))) == 0.0
    # between integer lags it interpolates: monotone on the decreasing flank
    mid = float(O.window_coherence(jnp.asarray(37.5)))
    assert loop[2] > mid > float(O.window_coherence(jnp.asarray(38.0)))


@pytest.fixture(scope="module")
def world():
    return S.make_world(talker_doa=60.0, noise_doa=250.0, noise_kind="drill", snr_db=0.0, talker_distance=1.2)


def test_tail_power_is_the_renderers_expected_tail_energy(world):
    """The renderer's tail, isolated as half the difference of two realisations (the images cancel), has the
    expected power `tail_power` says, per frequency band (Monte Carlo over 24 pairs x the bins of each band)."""
    room, order = world.scene.room(), 2
    length = int(np.ceil((0.05 + world.scene.rt60) * 16000))
    mics = jnp.asarray([[0.3, 0.1, 0.4], [-0.2, 0.5, 0.3]], jnp.float32)
    source = jnp.asarray(world.scene.talker.position, jnp.float32)
    rir = jax.jit(lambda key: room_impulse_response(room, source, mics, length, order, tail=True, key=key))
    keys = jax.random.split(jax.random.PRNGKey(3), 48)
    power = np.mean([np.abs(np.fft.rfft(np.asarray(rir(keys[2 * k]) - rir(keys[2 * k + 1])), axis=-1)) ** 2 / 2
                     for k in range(24)], axis=(0, 1))  # [F]
    freqs = np.fft.rfftfreq(length, 1 / 16000)
    centres = np.array([250.0, 500.0, 1000.0, 2000.0, 4000.0, 6000.0])
    predicted = O.tail_power(room, centres, order, length)
    for centre, value in zip(centres, predicted):
        band = (freqs > centre / 1.2) & (freqs < centre * 1.2)
        np.testing.assert_allclose(np.mean(power[band]), value, rtol=0.12)


def _white_frame_scm(room, source, mics, order, seconds=8.0, tail=True, keys=1):
    """The frame SCM ``[F, C, C]`` of unit white noise rendered through the room at `mics`, per unit variance."""
    from armear_jax.room.propagation import convolve

    rng = np.random.default_rng(0)
    total = 0.0
    for k in range(keys):
        signal = jnp.asarray(rng.standard_normal(int(seconds * 16000)), jnp.float32)
        rirs = room_impulse_response(room, source, mics, 7200, order, tail=tail, key=jax.random.PRNGKey(k))
        spec = np.asarray(stft(convolve(signal, rirs)))[:, :, 8:-8]  # [C, F, T] steady state
        total = total + np.einsum("cft,dft->fcd", spec, np.conj(spec)) / spec.shape[-1]
    return total / keys / float(np.sum(np.asarray(StftConfig().window) ** 2))  # the STFT is unscaled


def test_expected_scm_of_a_talker_and_its_echoes_is_the_rendered_frame_scm_bin_by_bin(world):
    """Two reflecting walls (the other four absorb 99.99 %) and no tail: every path is deterministic, so the
    renderer's measured frame SCM of a white source is the modelled one bin by bin, within 12 % (Frobenius; about 7 % on average: the model takes ρ(δ_i) ρ(δ_j) for ρ(δ_i - δ_j)),
    and the same model with every path fully coherent (ρ = 1, no window) is at least twice as far off."""
    from armear_jax.pose_optimisation import expected as E
    from armear_jax.room.shoebox import shoebox

    room = shoebox((5.0, 5.0, 2.75), absorption=[0.9999, 0.0, 0.9999, 0.3, 0.9999, 0.9999])
    bins = np.array([11, 16, 23, 32, 45, 64, 90, 128])
    pose = O.pose_scene(world.scene, order=6, freqs=tuple(float(b) * 31.25 for b in bins))
    pose = dataclasses.replace(pose, room=room, speech_psd=jnp.ones(len(bins), jnp.float32),
                               tail_speech=jnp.zeros(len(bins), jnp.float32))
    mics = A.forward_kinematics(A.build_arm(), jnp.asarray(A.named_pose("stat_1"), jnp.float32)).mic_positions[::3]
    pose = dataclasses.replace(pose, reference=mics.shape[0] - 1)
    measured = _white_frame_scm(room, pose.talker, mics, 6, seconds=30.0, tail=False)[bins]
    relative = lambda x: np.linalg.norm(x - measured, axis=(1, 2)) / np.linalg.norm(measured, axis=(1, 2))  # noqa
    error = relative(np.asarray(E.expected_scms(pose, mics)[0]))
    assert np.all(error < 0.12), error
    original = E.window_coherence
    try:
        E.window_coherence = lambda lag, config=None: jnp.ones_like(lag)
        error_coherent = relative(np.asarray(E.expected_scms(pose, mics)[0]))
    finally:
        E.window_coherence = original
    assert np.mean(error_coherent) > 2.0 * np.mean(error), (error, error_coherent)


def test_expected_sdr_is_level_invariant_and_finite_with_a_finite_gradient(world):
    pose = O.pose_scene(world.scene, order=2, freqs=O.EXPECTED_BINS[::4])
    model = A.build_arm()
    q = jnp.asarray(A.named_pose("stat_1"), jnp.float32)
    base = float(O.score_pose(model, q, pose, objective="expected"))
    for factor in (1e-6, 1e6):
        scaled = dataclasses.replace(pose, **{name: getattr(pose, name) * factor for name in (
            "speech_psd", "noise_psd", "sensor", "floor", "late_speech", "late_noise", "tail_speech", "tail_noise")})
        np.testing.assert_allclose(float(O.score_pose(model, q, scaled, objective="expected")), base, atol=0.02)
    grad = jax.grad(lambda q: O.score_pose(model, q, pose, objective="expected"))(q)
    assert np.all(np.isfinite(np.asarray(grad))) and float(jnp.linalg.norm(grad)) > 1e-3


def test_expected_sdr_rises_as_the_noise_falls_and_the_talker_comes_closer(world):
    """Physical monotonicity at the renderer's order: at higher SNR, and with the face nearer the arm (a higher
    direct-to-reverberant ratio at the same input SNR), the predicted SDR is higher."""
    model, q = A.build_arm(), jnp.asarray(A.named_pose("stat_1"), jnp.float32)

    def score(w, snr=0.0):
        scene = O.pose_scene(dataclasses.replace(w.scene, snr_db=snr), order=O.EXPECTED_ORDER,
                             freqs=O.EXPECTED_BINS[::4])
        return float(O.score_pose(model, q, scene, objective="expected"))

    values = [score(world, snr) for snr in (-5.0, 5.0, 15.0)]
    assert values[0] < values[1] < values[2]
    near, far = (S.make_world(talker_doa=60.0, noise_doa=250.0, noise_kind="drill", snr_db=0.0, talker_distance=d)
                 for d in (0.8, 2.4))
    assert score(near) > score(far) + 1.0
