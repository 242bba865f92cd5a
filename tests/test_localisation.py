import jax
import jax.numpy as jnp
import numpy as np
import pytest

import armear_jax as aj
from tests import reference
from tests.conftest import random_stft

SMALL = aj.StftConfig(n_fft=16, hop=4)


def _small_geometry(rng, c=4, g=10):
    mics = rng.uniform(-0.1, 0.1, size=(c, 3))
    dirs = rng.standard_normal((g, 3))
    return mics, dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


def test_plain_map_matches_loop_reference(rng):
    mics, dirs = _small_geometry(rng)
    y = random_stft(rng, c=4, f=9, t=3)
    weights = aj.srp_weights(jnp.asarray(mics), jnp.asarray(dirs), config=SMALL)
    got = np.asarray(aj.srp_phat_map(jnp.asarray(y), weights))
    freqs = aj.bin_frequencies(16000, SMALL)[1:]
    for t in range(3):
        cross = np.einsum("cf,df->fcd", y[:, 1:, t], y[:, 1:, t].conj())
        np.testing.assert_allclose(got[t], reference.srp_power(cross, mics, dirs, freqs), atol=1e-10)
    integrated = np.asarray(aj.srp_phat_integrated(jnp.asarray(y), weights))
    np.testing.assert_allclose(integrated, got.mean(0), atol=1e-10)


def test_whitened_map_matches_loop_reference(rng):
    mics, dirs = _small_geometry(rng)
    y = random_stft(rng, c=4, f=9, t=5)
    mask = rng.uniform(size=(9, 5))
    weights = aj.srp_weights(jnp.asarray(mics), jnp.asarray(dirs), config=SMALL)
    got = np.asarray(aj.whitened_srp_phat_map(jnp.asarray(y), jnp.asarray(mask), weights, alpha=0.3, loading=1e-3))
    ref_xx, ref_bb = reference.online_scms(y[:, 1:], mask[1:], 0.3)
    freqs = aj.bin_frequencies(16000, SMALL)[1:]
    for t in range(5):
        loaded = ref_bb[t] + (1e-3 * np.trace(ref_bb[t], axis1=1, axis2=2).real / 4 + 100 * np.finfo(float).eps)[
            :, None, None] * np.eye(4)
        whitened = np.linalg.solve(loaded, ref_xx[t])  # not Hermitian: both pair orders count
        np.testing.assert_allclose(got[t], reference.srp_power(whitened, mics, dirs, freqs), atol=1e-9)


def _white_noise_scene(rng, direction, n=8000):
    mics = aj.example_array(jnp.float64)
    source = jnp.asarray(rng.standard_normal(n))
    return mics, aj.plane_wave(source, mics, jnp.asarray(direction))


def test_finds_fractionally_delayed_source_within_2_degrees(rng):
    coarse = aj.icosphere(3, jnp.float64)
    band = (300.0, 6000.0)

    @jax.jit
    def locate(spec, mics):
        def best(grid):
            return grid[jnp.argmax(aj.srp_phat_integrated(spec, aj.srp_weights(mics, grid, frequency_range=band)))]

        estimate = best(coarse)  # about 8 degrees apart, then two local refinements
        estimate = best(aj.local_grid(estimate, radius_deg=10.0, num=21))
        return best(aj.local_grid(estimate, radius_deg=1.5, num=16))

    errors = []
    for _ in range(20):
        truth = rng.standard_normal(3)
        truth /= np.linalg.norm(truth)
        mics, signal = _white_noise_scene(rng, truth)
        errors.append(float(aj.angular_error(locate(aj.stft(signal), mics), jnp.asarray(truth))))
    assert np.rad2deg(max(errors)) < 2.0, np.rad2deg(errors)


def test_agrees_with_pyroomacoustics_srp(rng):
    pra = pytest.importorskip("pyroomacoustics")
    grid = aj.azimuth_ring(72, dtype=jnp.float64)
    truth = aj.unit_vector(np.deg2rad(131.0))
    mics, signal = _white_noise_scene(rng, np.asarray(truth))
    mics = mics.at[:, 2].set(0.0)  # pyroomacoustics' azimuth-only SRP assumes a planar view
    signal = aj.plane_wave(jnp.asarray(rng.standard_normal(8000)), mics, truth)
    spec = aj.stft(signal)
    ours = np.asarray(aj.srp_phat_integrated(spec, aj.srp_weights(mics, grid)))
    doa = pra.doa.algorithms["SRP"](np.asarray(mics).T, 16000, 512, c=343.0, num_src=1,
                                    azimuth=np.asarray(aj.azimuth(grid)))
    doa.locate_sources(np.asarray(spec), freq_bins=np.arange(1, 257))
    theirs = doa.grid.values
    assert np.argmax(ours) == np.argmax(theirs) == 131 // 5 + (131 % 5 > 2)
    assert np.corrcoef(ours, theirs)[0, 1] > 0.95


def _directional_noise_trial(rng, seed):
    mics = aj.example_array(jnp.float64)[:8]
    n = 24000
    talker_az, noise_az = rng.uniform(0, 2 * np.pi), rng.uniform(0, 2 * np.pi)
    noise_az = talker_az + np.pi * rng.uniform(0.4, 1.6)
    talker = 1.5 * np.asarray(aj.unit_vector(talker_az, 0.3)) + np.array([0, 0, 0.2])
    noise_pos = 2.0 * np.asarray(aj.unit_vector(noise_az, 0.15)) + np.array([0, 0, 0.2])
    speech = aj.point_source(aj.speech_like(jax.random.PRNGKey(seed), n).astype(jnp.float64), mics, jnp.asarray(talker))
    noise = aj.point_source(jnp.asarray(rng.standard_normal(n)), mics, jnp.asarray(noise_pos))
    noise = noise * jnp.sqrt(jnp.sum(speech[:4] ** 2) / jnp.sum(noise[:4] ** 2) * 10 ** 0.5)  # -5 dB on A
    spec_x, spec_b = aj.stft(speech), aj.stft(noise)
    return spec_x + spec_b, aj.pool_masks(aj.ideal_ratio_mask(spec_x, spec_b)), mics, talker_az


def _directional_noise_errors(rng, localiser: str) -> tuple[list[float], list[float]]:
    """Azimuth errors (rad) of `localiser` and of plain SRP-PHAT over six directional-noise trials."""
    grid = aj.icosphere(3, jnp.float64)

    @jax.jit  # one program for the six trials
    def errors_of(spec, mask, mics, truth):
        weights = aj.srp_weights(mics, grid)
        maps = aj.localisation_map(spec, mask, weights, localiser=localiser), aj.srp_phat_map(spec, weights)
        return [aj.azimuth_error(aj.median_azimuth(aj.frame_azimuths(p, grid)), truth) for p in maps]

    ours, plain = [], []
    for seed in range(6):
        spec, mask, mics, truth = _directional_noise_trial(rng, seed)
        errors = errors_of(spec, mask, mics, jnp.asarray(truth))
        ours.append(float(errors[0]))
        plain.append(float(errors[1]))
    return ours, plain


def test_whitened_beats_plain_with_strong_directional_noise(rng):
    whitened_errors, plain_errors = _directional_noise_errors(rng, "whitened-srp-phat")
    whitened_rate = float(aj.success_rate(jnp.asarray(whitened_errors)))
    plain_rate = float(aj.success_rate(jnp.asarray(plain_errors)))
    assert whitened_rate >= 5 / 6 and whitened_rate > plain_rate, (whitened_errors, plain_errors)
    assert np.mean(whitened_errors) < np.mean(plain_errors)


def test_jit_vmap_and_finite_gradients(rng):
    mics, dirs = _small_geometry(rng)
    y = jnp.asarray(np.stack([random_stft(rng, c=4, f=9, t=4) for _ in range(3)]))
    mask = jnp.asarray(rng.uniform(size=(3, 9, 4)))
    weights = aj.srp_weights(jnp.asarray(mics), jnp.asarray(dirs), config=SMALL)
    batched = jax.vmap(aj.whitened_srp_phat_map, in_axes=(0, 0, None))(y, mask, weights)
    np.testing.assert_allclose(batched[2], aj.whitened_srp_phat_map(y[2], mask[2], weights), atol=1e-10)
    np.testing.assert_allclose(jax.jit(aj.srp_phat_map)(y[0], weights), aj.srp_phat_map(y[0], weights), atol=1e-12)

    def loss(positions, spec, m):
        w = aj.srp_weights(positions, jnp.asarray(dirs), config=SMALL)
        return jnp.sum(aj.whitened_srp_phat_map(spec, m, w)) + jnp.sum(aj.srp_phat_map(spec, w))

    silent = jnp.zeros((4, 9, 4), jnp.complex128)
    for spec, m in [(silent, jnp.zeros((9, 4))), (y[0], jnp.zeros((9, 4))), (silent, jnp.ones((9, 4)))]:
        grads = jax.grad(loss, argnums=(0, 1, 2))(jnp.asarray(mics), spec, m)
        assert all(np.all(np.isfinite(g)) for g in grads)
    np.testing.assert_array_equal(np.isfinite(aj.whitened_srp_phat_map(silent, jnp.zeros((9, 4)), weights)), True)


def test_peaks_median_and_success_rate():
    grid = aj.azimuth_ring(8, dtype=jnp.float64)
    power = jnp.eye(8)[jnp.array([0, 1, 7, 7, 0])]
    az = aj.frame_azimuths(power, grid)
    np.testing.assert_allclose(np.rad2deg(az), [0, 45, 315, 315, 0])
    assert float(aj.median_azimuth(az)) in (0.0,)  # circular: 315 and 45 straddle 0
    assert float(aj.median_azimuth(az, weights=jnp.array([0.0, 0, 1, 1, 0]))) == pytest.approx(np.deg2rad(315))
    assert float(aj.success_rate(jnp.deg2rad(jnp.array([1.0, 14.9, 15.1, 90.0])))) == 0.5


def test_bad_input(rng):
    mics, dirs = _small_geometry(rng)
    weights = aj.srp_weights(jnp.asarray(mics), jnp.asarray(dirs), config=SMALL)
    with pytest.raises(ValueError, match=r"channels of the SrpWeights.*got shape \(3, 9, 4\)"):
        aj.srp_phat_map(jnp.asarray(random_stft(rng, c=3, f=9, t=4)), weights)
    with pytest.raises(ValueError, match=r"`mask` must be \[F, T\].*got shape \(4, 9, 4\)"):
        aj.whitened_srp_phat_map(jnp.asarray(random_stft(rng, c=4, f=9, t=4)), jnp.ones((4, 9, 4)), weights)
    with pytest.raises(ValueError, match=r"\[C, 3\]"):
        aj.srp_weights(jnp.ones((4, 2)), jnp.asarray(dirs))
    with pytest.raises(ValueError, match="selects no STFT bin"):
        aj.srp_weights(jnp.asarray(mics), jnp.asarray(dirs), frequency_range=(9000.0, 9500.0))


# ------------------------------------------------------------------------------------------------ GEVD-MUSIC

def test_gevd_music_matches_the_scipy_loop_reference(rng):
    mics, dirs = _small_geometry(rng)
    source = rng.standard_normal((4, 9, 1)) + 1j * rng.standard_normal((4, 9, 1))  # one talker's transfer
    speech, noise = source * random_stft(rng, c=1, f=9, t=6), 0.1 * random_stft(rng, c=4, f=9, t=6)
    y = speech + noise
    mask = np.abs(speech[0]) ** 2 / (np.abs(speech[0]) ** 2 + np.abs(noise[0]) ** 2)  # the IRM
    weights = aj.srp_weights(jnp.asarray(mics), jnp.asarray(dirs), config=SMALL)
    got = np.asarray(aj.gevd_music_map(jnp.asarray(y), jnp.asarray(mask), weights, alpha=0.3, loading=1e-3))
    ref_xx, ref_bb = reference.online_scms(y[:, 1:], mask[1:], 0.3)
    steering = np.asarray(weights.steering)
    for t in range(6):
        want = reference.gevd_music(ref_xx[t], ref_bb[t], steering, 1e-3)
        # float64; 40 power iterations leave about (λ₂/λ₁)^40 of the second eigenvector, so the bound follows from
        # this frame's worst eigenvalue ratio (0 at the first frame, up to 0.8 later: 1e-13 to 1e-4), while a wrong
        # subspace, numerator or bin weight is off by more than 1e-2
        ratios = [np.sort(np.linalg.eigvals(np.linalg.solve(b + 1e-3 * np.trace(b).real / 4 * np.eye(4), x)).real)
                  for x, b in zip(ref_xx[t], ref_bb[t])]
        worst = max(v[-2] / v[-1] for v in ratios)
        np.testing.assert_allclose(got[t], want, rtol=1e-9 + 10 * worst**40)


def test_gevd_music_finds_the_talker_beside_a_strong_directional_noise(rng):
    music_errors, plain_errors = _directional_noise_errors(rng, "gevd-music")
    music_rate = float(aj.success_rate(jnp.asarray(music_errors)))
    assert music_rate >= 5 / 6 and music_rate > float(aj.success_rate(jnp.asarray(plain_errors))), music_errors


def test_gevd_music_does_not_depend_on_the_level_and_is_finite_on_silence(rng):
    mics, dirs = _small_geometry(rng)
    y = jnp.asarray(random_stft(rng, c=4, f=9, t=5))
    mask = jnp.asarray(rng.uniform(size=(9, 5)))
    weights = aj.srp_weights(jnp.asarray(mics), jnp.asarray(dirs), config=SMALL)
    base = np.asarray(aj.gevd_music_map(y, mask, weights))
    assert np.all(base >= 1.0 - 1e-9)  # one over a share <= 1 of the whitened steering's power
    for gain in (1e-5, 1e5):
        np.testing.assert_allclose(aj.gevd_music_map(gain * y, mask, weights), base, rtol=1e-7)
    silent = jnp.zeros_like(y)
    assert np.all(np.isfinite(aj.gevd_music_map(silent, mask, weights)))

    def loss(positions, spec):
        return jnp.sum(aj.gevd_music_map(spec, mask, aj.srp_weights(positions, jnp.asarray(dirs), config=SMALL)))

    for spec in (y, silent):
        grads = jax.grad(loss, argnums=(0, 1))(jnp.asarray(mics), spec)
        assert all(np.all(np.isfinite(g)) for g in grads)


def test_the_registry_names_its_localisers(rng):
    mics, dirs = _small_geometry(rng)
    y = jnp.asarray(random_stft(rng, c=4, f=9, t=4))
    mask = jnp.asarray(rng.uniform(size=(9, 4)))
    weights = aj.srp_weights(jnp.asarray(mics), jnp.asarray(dirs), config=SMALL)
    assert tuple(aj.LOCALISERS) == ("whitened-srp-phat", "srp-phat", "gevd-music")
    np.testing.assert_array_equal(aj.localisation_map(y, mask, weights, 0.2, "srp-phat"), aj.srp_phat_map(y, weights))
    np.testing.assert_array_equal(aj.localisation_map(y, mask, weights, 0.2),
                                  aj.whitened_srp_phat_map(y, mask, weights, 0.2))
    with pytest.raises(ValueError, match=r"`localiser` must be one of .*got 'music'"):
        aj.localisation_map(y, mask, weights, localiser="music")
    with pytest.raises(ValueError, match=r"`mask` must be \[F, T\]"):
        aj.gevd_music_map(y, jnp.ones((4, 9, 4)), weights)
