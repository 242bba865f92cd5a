"""The room model against pyroomacoustics' ShoeBox and against physics (reciprocity, coherence, gradients)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal

from armear_jax import room as R
from armear_jax.room.shoebox import complete_radius, image_reflection_gains

pra = pytest.importorskip("pyroomacoustics")

FS = 16000
SIZE = [6.0, 5.0, 3.0]
SOURCE = np.array([2.0, 3.1, 1.4])
MICS = np.array([[4.1, 1.2, 1.5], [4.15, 1.25, 1.3], [1.0, 1.0, 1.0]])
WALLS = ("west", "east", "south", "north", "floor", "ceiling")  # pyroomacoustics' names for x-, x+, y-, y+, z-, z+
ALPHA = np.array([0.1, 0.3, 0.2, 0.45, 0.05, 0.6])


def _pra_room(alpha, order, mics=MICS, source=SOURCE):
    materials = {w: pra.Material(float(a)) for w, a in zip(WALLS, alpha)}
    p = pra.ShoeBox(SIZE, fs=FS, materials=materials, max_order=order, air_absorption=False)
    p.add_source(source)
    p.add_microphone_array(np.asarray(mics).T)
    return p


def _room(alpha=ALPHA):
    return R.shoebox(SIZE, absorption=alpha, corner=[0.0, 0.0, 0.0], dtype=jnp.float64)


def test_images_positions_and_amplitudes_match_pyroomacoustics():
    order = 3
    p = _pra_room(ALPHA, order)
    p.image_source_model()
    theirs, damping = p.sources[0].images.T, p.sources[0].damping[0]
    indices = R.image_indices(order)
    ours = np.asarray(R.image_positions(_room(), jnp.asarray(SOURCE), indices))
    assert len(ours) == len(theirs) == 63
    match = np.argmin(np.linalg.norm(ours[:, None] - theirs[None], axis=-1), axis=0)
    np.testing.assert_allclose(ours[match], theirs, atol=1e-5)  # every image, first order included
    first = np.abs(indices).sum(1) == 1
    x, y, z = SOURCE
    expected = [[-x, y, z], [12 - x, y, z], [x, -y, z], [x, 10 - y, z], [x, y, -z], [x, y, 6 - z]]  # mirrored in each wall
    np.testing.assert_allclose(np.sort(ours[first], axis=0), np.sort(np.asarray(expected), axis=0), atol=1e-12)
    assert np.min(np.linalg.norm(ours[first][:, None] - theirs[None], axis=-1), axis=1).max() < 1e-5
    gains = np.asarray(image_reflection_gains(_room(), indices))[0]
    np.testing.assert_allclose(gains[match], damping, rtol=1e-5)  # per-wall coefficients on the right walls
    # per-image amplitude and sign in the impulse response: direct and first-order peaks
    paths = R.image_paths(_room(), jnp.asarray(SOURCE), jnp.asarray(MICS[:1]), order)
    rir = np.asarray(R.room_impulse_response(_room(), jnp.asarray(SOURCE), jnp.asarray(MICS[:1]), 2000, order))[0]
    p.compute_rir()
    theirs_rir = p.rir[0][0][40:]  # pyroomacoustics delays everything by 40 samples
    for i in np.flatnonzero(np.abs(indices).sum(1) <= 1):
        n = int(round(float(paths.distance[0, i]) * FS / 343.0))
        amplitude = float(paths.gain[0, 0, i] / paths.distance[0, i])
        assert np.sign(rir[n]) == np.sign(theirs_rir[n]) == 1.0
        # pyroomacoustics' lookup-table sinc differs from ours only by interpolation error
        assert abs(rir[n] - theirs_rir[n]) < 0.05 * amplitude + 2e-3


def test_direct_path_delay_within_half_a_sample_of_pyroomacoustics():
    mics = MICS + np.array([0.013, -0.007, 0.0041])  # fractional delays
    p = _pra_room(ALPHA, 0, mics)
    p.compute_rir()
    ours = np.asarray(R.room_impulse_response(_room(), jnp.asarray(SOURCE), jnp.asarray(mics), 400, order=0))

    def peak(x):  # sub-sample peak by parabolic interpolation
        k = int(np.argmax(x))
        a, b, c = x[k - 1], x[k], x[k + 1]
        return k + 0.5 * (a - c) / (a - 2 * b + c)

    for m in range(len(mics)):
        truth = np.linalg.norm(mics[m] - SOURCE) / 343.0 * FS
        assert abs(peak(ours[m]) - (peak(p.rir[m][0]) - 40)) < 0.5
        assert abs(peak(ours[m]) - truth) < 0.1


@pytest.mark.parametrize("rt60", [0.3, 0.6, 1.0])
def test_rt60_and_late_energy_match_target_and_pyroomacoustics(rt60):
    room = R.shoebox(SIZE, rt60=rt60, corner=[0.0, 0.0, 0.0], dtype=jnp.float64)
    alpha = np.asarray(room.absorption)
    length = int(1.3 * rt60 * FS)
    rir = jax.jit(lambda *args: R.room_impulse_response(*args, length, order=6, tail=True, key=jax.random.PRNGKey(0)))
    ours = np.asarray(rir(room, jnp.asarray(SOURCE), jnp.asarray(MICS)))  # jitted: eager dispatch is 5x slower
    p = _pra_room(alpha, 60)
    p.compute_rir()
    for m in range(len(MICS)):
        theirs = p.rir[m][0][40:40 + length]
        measured = pra.experimental.measure_rt60(ours[m], FS, decay_db=30)
        assert abs(measured - rt60) < 0.1 * rt60
        assert abs(measured - pra.experimental.measure_rt60(theirs, FS, decay_db=30)) < 0.1 * rt60
        late = slice(int(0.12 * FS), int(0.25 * FS))  # well inside the stochastic tail
        ratio_db = 10 * np.log10(np.sum(ours[m, late] ** 2) / np.sum(theirs[late] ** 2))
        assert abs(ratio_db) < 1.5, ratio_db


def test_rt60_formulas_and_bad_rooms():
    room = R.shoebox(SIZE, rt60=0.5, method="eyring")
    assert float(R.rt60_of(room, "eyring")) == pytest.approx(0.5, rel=1e-4)
    assert float(R.rt60_of(R.shoebox(SIZE, rt60=0.5, method="sabine"), "sabine")) == pytest.approx(0.5, rel=1e-4)
    with pytest.raises(ValueError, match="rt60.*positive"):
        R.shoebox(SIZE, rt60=-0.2)
    with pytest.raises(ValueError, match=r"absorption.*\[0, 1\)"):
        R.shoebox(SIZE, absorption=1.2)
    with pytest.raises(ValueError, match="size"):
        R.shoebox([6.0, -1.0, 3.0], rt60=0.4)
    r = _room()
    with pytest.raises(ValueError, match=r"`mics` \[C, 3\]: entries \[1\] lie outside the room"):
        R.transfer_function(r, jnp.asarray(SOURCE), jnp.asarray([[1.0, 1.0, 1.0], [7.0, 1.0, 1.0]]), jnp.ones(3))
    with pytest.raises(ValueError, match="from mic 0"):
        R.room_impulse_response(r, jnp.asarray(MICS[0] + 0.001), jnp.asarray(MICS), 100)
    with pytest.raises(ValueError, match="needs a PRNG `key`"):
        R.room_impulse_response(r, jnp.asarray(SOURCE), jnp.asarray(MICS), 100, tail=True)


PATTERNS = {
    "omni": {},
    "directional": dict(source_pattern=R.LOUDSPEAKER, source_axis=jnp.asarray([1.0, 0.0, 0.0]),
                        mic_pattern=R.SHOTGUN, mic_axes=jnp.asarray(np.tile([[-0.6, 0.8, 0.0]], (3, 1)))),
}


@pytest.mark.parametrize("name", list(PATTERNS))
def test_transfer_function_is_the_dft_of_the_impulse_response(name):
    length = 4096
    args = (_room(), jnp.asarray(SOURCE), jnp.asarray(MICS))
    rir = jax.jit(lambda *a: R.room_impulse_response(*a, length, order=4, **PATTERNS[name]))(*args)
    freqs = jnp.asarray(np.fft.rfftfreq(length, 1.0 / FS))
    atf = np.asarray(jax.jit(lambda *a: R.transfer_function(*a, freqs, order=4, **PATTERNS[name]))(*args))  # [F, C]
    dft = np.fft.rfft(np.asarray(rir), axis=-1).T
    band = (freqs > 100) & (freqs < 6000)  # the windowed-sinc kernel is flat to 0.75 Nyquist
    error = np.abs(atf[band] - dft[band]) / np.sqrt(np.mean(np.abs(dft[band]) ** 2, axis=0))
    assert np.max(error) < 0.02, np.max(error)


def test_reciprocity_and_gradient_against_finite_differences():
    r = _room()
    freqs = jnp.linspace(100.0, 4000.0, 16)
    a, b = jnp.asarray(SOURCE), jnp.asarray(MICS[0])
    transfer = jax.jit(lambda source, mics: R.transfer_function(r, source, mics, freqs, order=5))  # one program
    np.testing.assert_allclose(transfer(a, b[None]), transfer(b, a[None]), rtol=1e-10, atol=1e-12)

    @jax.jit
    def objective(mics):
        h = R.transfer_function(r, a, mics, freqs, order=3)
        return jnp.sum(jnp.abs(h) ** 2) + jnp.sum(jnp.angle(h[:, 0] * jnp.conj(h[:, 1])))

    mics = jnp.asarray(MICS)
    grad = np.asarray(jax.grad(objective)(mics))
    numeric = np.zeros_like(grad)
    for i in range(3):
        for j in range(3):
            e = np.zeros((3, 3))
            e[i, j] = 1e-6
            numeric[i, j] = (objective(mics + e) - objective(mics - e)) / 2e-6
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-6)
    rir_grad = jax.jit(jax.grad(lambda m: jnp.sum(R.room_impulse_response(r, a, m, 2000, order=2)[:, 300:900] ** 2)))(
        mics)
    assert np.all(np.isfinite(rir_grad)) and np.any(rir_grad != 0)


def test_diffuse_noise_has_sinc_coherence():
    mics = jnp.asarray([[1.0, 1.0, 1.0], [1.04, 1.0, 1.0], [1.0, 1.2, 1.0]])
    noise = np.asarray(R.diffuse_noise(jax.random.PRNGKey(3), mics, 10 * FS))
    assert noise.shape == (3, 10 * FS) and np.allclose(noise.var(axis=1), 1.0, atol=0.05)
    from scipy.signal import csd

    f, s01 = csd(noise[0], noise[1], FS, nperseg=512)
    _, s02 = csd(noise[0], noise[2], FS, nperseg=512)
    _, s00 = csd(noise[0], noise[0], FS, nperseg=512)
    gamma = np.asarray(R.diffuse_coherence(mics, jnp.asarray(f)))
    for estimate, truth in (((s01 / s00).real, gamma[:, 0, 1]), ((s02 / s00).real, gamma[:, 0, 2])):
        assert np.sqrt(np.mean((estimate - truth) ** 2)) < 0.04  # 620 segments: estimation noise ~0.03 per bin
        assert np.max(np.abs(estimate - truth)) < 0.2


def test_directivity_patterns():
    freqs = jnp.asarray([100.0, 8000.0])
    cos = jnp.asarray([1.0, 0.0, -1.0])
    speaker = np.asarray(R.LOUDSPEAKER.gain(cos, freqs))
    assert np.allclose(speaker[:, 0], 1.0) and speaker[0, 2] > 0.95 and speaker[1, 2] < 0.1  # omni low, frontal high
    shotgun = np.asarray(R.SHOTGUN.gain(cos, freqs))
    assert np.allclose(shotgun[:, 0], 1.0) and abs(shotgun[1, 1]) < 0.5 * abs(shotgun[0, 1])  # narrower at 8 kHz
    assert np.allclose(np.asarray(R.SUPERCARDIOID.gain(cos, freqs))[:, 1], 0.37)
    with pytest.raises(ValueError, match="kind"):
        R.Directivity("cardoid")
    with pytest.raises(ValueError, match="needs `mic_axes`"):
        R.transfer_function(_room(), jnp.asarray(SOURCE), jnp.asarray(MICS), freqs, mic_pattern=R.SHOTGUN)


def test_complete_radius_bounds_every_higher_order_image():
    r = _room()
    order = 4
    indices = R.image_indices(order + 3)
    outer = indices[np.abs(indices).sum(1) > order]
    images = np.asarray(R.image_positions(r, jnp.asarray(SOURCE), outer))
    distance = np.linalg.norm(images[:, None] - MICS[None], axis=-1)
    assert distance.min() >= float(complete_radius(r, order))


def test_band_partition_sums_to_one():
    freqs = jnp.linspace(0.0, 8000.0, 257)
    weights = np.asarray(R.band_partition(freqs, R.OCTAVE_BANDS))
    np.testing.assert_allclose(weights.sum(0), 1.0, atol=1e-12)
    assert np.all(weights >= 0) and weights[3, np.argmin(np.abs(np.asarray(freqs) - 1000))] > 0.99


def test_high_pass_is_scipys_butterworth_and_removes_the_image_methods_dc():
    freqs = np.fft.rfftfreq(4096, 1.0 / FS)
    b, a = scipy.signal.butter(2, R.HIGHPASS_HZ, "highpass", fs=FS)
    _, expected = scipy.signal.freqz(b, a, worN=freqs, fs=FS)
    np.testing.assert_allclose(np.asarray(R.highpass_response(jnp.asarray(freqs))), expected, atol=1e-9)
    with pytest.raises(ValueError, match="cutoff"):
        R.highpass_response(jnp.asarray(freqs), 9000.0)
    args = (_room(), jnp.asarray(SOURCE), jnp.asarray(MICS), 6000, 4)
    raw = np.asarray(R.room_impulse_response(*args, highpass_hz=0.0))
    filtered = np.asarray(R.room_impulse_response(*args))
    # the same as filtering the unfiltered response with scipy (causal, cut to the same length)
    np.testing.assert_allclose(filtered, scipy.signal.lfilter(b, a, raw, axis=-1), atol=1e-6 * np.abs(raw).max())
    # the summed images' DC gain is gone, as in pyroomacoustics' own (high-passed) responses
    p = _pra_room(ALPHA, 4)
    p.compute_rir()
    theirs = np.array([p.rir[m][0].sum() for m in range(len(MICS))])
    assert np.all(np.abs(raw.sum(-1)) > 50 * np.abs(filtered.sum(-1)))
    assert np.all(np.abs(theirs) < 0.1 * np.abs(raw.sum(-1)))  # theirs: 6-8 % left by sosfiltfilt's edge padding
