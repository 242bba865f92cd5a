"""`armear_jax.streaming` against the offline chain it streams: the STFT frames, the paper's online SCMs, the
localisers' maps (with the geometry of each frame's joint angles), the masked SCMs and beamformer weights,
the overlap-add; the tracker against a plain loop; level invariance, vmap and chunking."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armear_jax import streaming as S
from armear_jax.tracking import track, tracker_init
from armear_jax.arm.kinematics import build_arm, mic_positions
from armear_jax.arm.poses import named_pose
from armear_jax.beamforming import beamformer_weights
from armear_jax.covariance import masked_scms, online_scms
from armear_jax.localisation import srp_phat_map, srp_weights, whitened_srp_phat_map
from armear_jax.mask_net import MASK_NET_CONFIGS, init_mask_net
from armear_jax.masks import pool_masks
from armear_jax.stft import stft

HOP, BINS, FRAMES = 128, 257, 48


@pytest.fixture(scope="module")
def arm():
    return build_arm()


@pytest.fixture(scope="module")
def signals():
    rng = np.random.default_rng(7)
    audio = rng.standard_normal((16, FRAMES * HOP)).astype(np.float32)
    masks = rng.uniform(0.05, 0.95, (16, BINS, FRAMES)).astype(np.float32)
    return audio, masks


def _offline_stft(audio):
    """Streaming frame k is the offline frame of the signal one hop later (`stft` centres frames)."""
    return stft(jnp.asarray(np.concatenate([np.zeros((audio.shape[0], HOP), np.float32), audio], 1)))[..., :FRAMES]


def _run(config, arm, audio, joints, masks=None, variables=None):
    params = S.stream_params(arm, masker_variables=variables)
    return S.process(config, params, S.stream_init(config), audio, joints, masks)


def _q():
    return jnp.asarray(named_pose("stat_1"), jnp.float32)


def test_output_is_the_reference_mic_delayed_until_the_first_refresh(arm, signals):
    audio, masks = signals
    config = S.StreamConfig(refresh=10_000)
    _, out = _run(config, arm, audio, _q(), masks)
    enhanced, lag = np.asarray(out.enhanced).reshape(-1), S.latency_samples(config)
    assert lag == 384
    # unit-variance input, float32 FFTs: errors ~1e-6; a wrong window, norm or delay is O(1) off
    np.testing.assert_allclose(enhanced[lag:], audio[15, :-lag], atol=1e-5)
    np.testing.assert_allclose(enhanced[:lag], 0.0, atol=1e-6)


def test_ssl_scms_are_the_papers_online_scms_of_the_offline_stft(arm, signals):
    audio, masks = signals
    config = S.StreamConfig(refresh=10_000)
    state, _ = _run(config, arm, audio, _q(), masks)
    spectrum = _offline_stft(audio)[:8, 1:]  # SSL channels, every bin but DC
    phi_xx, phi_bb = online_scms(spectrum, pool_masks(jnp.asarray(masks[:8]))[1:], 0.1)
    scale = float(jnp.max(jnp.abs(phi_xx[-1])))
    np.testing.assert_allclose(state.ssl.phi_xx, phi_xx[-1], atol=1e-5 * scale)
    np.testing.assert_allclose(state.ssl.phi_bb, phi_bb[-1], atol=1e-5 * scale)


@pytest.mark.parametrize("localiser", ["whitened-srp-phat", "srp-phat"])
def test_each_frames_map_is_the_offline_localisers_at_that_frames_geometry(arm, signals, localiser):
    """The arm turns (joint 1 by 0.6 rad) at frame 24: the maps after it use the new mic positions."""
    audio, masks = signals
    config = S.StreamConfig(localiser=localiser, ssl_every=1, refresh=10_000, refine_num=0)
    q1, q2 = _q(), _q().at[0].add(0.6)
    joints = jnp.stack([q1] * 24 + [q2] * (FRAMES - 24))
    _, out = _run(config, arm, audio, joints, masks)
    params = S.stream_params(arm)
    spectrum, pooled = _offline_stft(audio)[:8], pool_masks(jnp.asarray(masks[:8]))
    for q, frames in ((q1, slice(0, 24)), (q2, slice(24, FRAMES))):
        weights = srp_weights(mic_positions(arm, q)[:8], params.grid)
        offline = (whitened_srp_phat_map(spectrum, pooled, weights) if localiser == "whitened-srp-phat"
                   else srp_phat_map(spectrum, weights))[frames]
        best = np.argmax(np.asarray(offline), axis=1)
        np.testing.assert_allclose(out.peak[frames], np.max(np.asarray(offline), axis=1), rtol=1e-4, atol=1e-6)
        expected = np.rad2deg(np.arctan2(params.grid[best, 1], params.grid[best, 0])) % 360
        np.testing.assert_allclose(np.asarray(out.azimuth_deg[frames]), expected, atol=1e-3)


def test_refinement_searches_around_the_coarse_peak(arm, signals):
    """Kills: the local grid ignored, or centred elsewhere than the coarse peak."""
    audio, masks = signals
    _, coarse = _run(S.StreamConfig(ssl_every=1, refresh=10_000, refine_num=0), arm, audio, _q(), masks)
    _, fine = _run(S.StreamConfig(ssl_every=1, refresh=10_000, refine_deg=8.0, refine_num=5), arm, audio, _q(), masks)
    # the local grid (odd size) holds its centre, so the refined peak is never lower and is higher somewhere
    assert np.all(np.asarray(fine.peak) >= np.asarray(coarse.peak) - 1e-6)
    assert np.mean(np.asarray(fine.peak) > np.asarray(coarse.peak) + 1e-6) > 0.5


def test_map_is_held_between_ssl_frames(arm, signals):
    audio, masks = signals
    _, every = _run(S.StreamConfig(ssl_every=1, refresh=10_000), arm, audio, _q(), masks)
    _, fourth = _run(S.StreamConfig(ssl_every=4, refresh=10_000), arm, audio, _q(), masks)
    for k in range(FRAMES):
        source = (k + 1) // 4 * 4 - 1  # the last frame with a map
        expected = every.peak[source] if source >= 0 else 0.0
        np.testing.assert_allclose(fourth.peak[k], expected, rtol=1e-5, atol=1e-7)


def test_beamformer_weights_are_the_offline_weights_of_the_frames_so_far(arm, signals):
    audio, masks = signals
    for beamformer in ("mvdr", "gev"):
        config = S.StreamConfig(refresh=16, beam_alpha=1e-7, beamformer=beamformer)
        state, _ = _run(config, arm, audio, _q(), masks)  # 48 frames: the last refresh saw all of them
        phi_xx, phi_bb = masked_scms(_offline_stft(audio), jnp.asarray(masks))
        expected = beamformer_weights(phi_xx, phi_bb, 15, beamformer)
        scale = float(jnp.max(jnp.abs(expected)))
        # MVDR and GEV are invariant to the SCMs' common scale (running mean here, sum offline); float32 solves of
        # 16x16 SCMs of 48 frames (condition ~1e3): ~1e-4 relative
        np.testing.assert_allclose(state.weights, expected, atol=2e-3 * scale)


def test_enhanced_hops_apply_the_refreshed_weights(arm, signals):
    """The first refresh waits for 2C = 32 frames; frames 32..46 are filtered by its weights (47 refreshes)."""
    audio, masks = signals
    config = S.StreamConfig(refresh=16)
    _, out = _run(config, arm, audio, _q(), masks)
    first, _ = _run(config, arm, audio[:, :32 * HOP], _q(), masks[..., :32])
    empty, _ = _run(config, arm, audio[:, :31 * HOP], _q(), masks[..., :31])
    np.testing.assert_array_equal(empty.weights[:, 15], 1.0)  # frame 15 did not refresh: still mic 16
    frames = _offline_stft(audio)
    filtered = jnp.einsum("fc,cft->ft", jnp.conj(first.weights), frames[:, :, 32:47])
    window = np.sqrt(0.5 - 0.5 * np.cos(2 * np.pi * np.arange(512) / 512))
    pieces = np.fft.irfft(np.asarray(filtered).T, n=512) * window  # [15, 512]: frame 32 + k at k HOP
    total = np.zeros(14 * HOP + 512)
    for k, piece in enumerate(pieces):
        total[k * HOP:k * HOP + 512] += piece
    # output hop h holds samples [(h - 32) HOP, (h - 31) HOP) of `total`: complete (four frames) for h = 35..46
    got = np.asarray(out.enhanced[35:47]).reshape(-1)
    expected = total[3 * HOP: 15 * HOP] / 2.0  # Σ w² of four sqrt-Hann frames = 2
    np.testing.assert_allclose(got, expected, atol=1e-4 * np.max(np.abs(expected)))


def _track_loop(tracker, activity, peaks):
    """The tracker as a plain loop (one map per frame), its median by brute force over the window."""
    smoothed, active, quiet, tracked, kept = 0.0, False, 0, 0.0, 0
    history, weights = np.zeros(tracker.window), np.zeros(tracker.window)
    rows = []
    for k, (a, theta) in enumerate(zip(activity, peaks)):
        smoothed = (1 - tracker.activity_rate) * smoothed + tracker.activity_rate * a
        started = (not active) and smoothed > tracker.start
        quiet = quiet + 1 if active and smoothed < tracker.stop else 0
        stopped = active and quiet >= tracker.hold_frames
        active = (active or started) and not stopped
        quiet = quiet if active else 0
        if active:
            history[kept % tracker.window], weights[kept % tracker.window] = theta, 1.0
            kept += 1
        if weights.max() > 0:
            def cost(c):
                return sum(w * abs((h - c + np.pi) % (2 * np.pi) - np.pi) for h, w in zip(history, weights))
            tracked = min((h for h, w in zip(history, weights) if w > 0), key=cost)
        rows.append((started, stopped, active, tracked))
    return rows


def test_tracker_matches_a_plain_loop():
    """Kills: the hysteresis thresholds or hold swapped, the peaks of silences kept, a mean instead of the median
    (the outliers below would pull it), the window not rolling over to a new talker."""
    tracker = S.TrackerConfig(hold_frames=5, window=12)
    activity = np.concatenate([np.full(20, 0.05), np.full(40, 0.9), np.full(30, 0.05), np.full(30, 0.8)])
    peaks = np.deg2rad(np.concatenate([np.full(60, 100.0), np.full(30, 10.0), np.full(30, 200.0)]))
    rng = np.random.default_rng(0)
    peaks = peaks + rng.normal(0, 0.05, peaks.size)
    peaks[rng.choice(np.arange(25, 60), 4, replace=False)] += np.pi / 2  # outliers while the talker is at 100°
    state = tracker_init(tracker)
    got = []
    for a, theta in zip(activity, peaks):
        state, started, stopped = track(tracker, state, jnp.float32(a), jnp.bool_(True), jnp.float32(theta),
                                           jnp.float32(1))
        got.append((bool(started), bool(stopped), bool(state.active), float(state.tracked)))
    expected = _track_loop(tracker, activity, peaks.astype(np.float32))
    assert [g[:3] for g in got] == [e[:3] for e in expected]
    # near-equal median costs may pick a neighbouring sample in float32: within the peaks' spread (σ = 0.05 rad)
    np.testing.assert_allclose([g[3] for g in got], [e[3] for e in expected], atol=0.1)
    starts = [k for k, g in enumerate(got) if g[0]]
    stops = [k for k, g in enumerate(got) if g[1]]
    assert len(starts) == 2 and len(stops) == 1 and starts[0] < 30 < stops[0] < starts[1]
    assert abs(np.rad2deg(got[59][3]) - 100.0) < 10.0  # the median ignores the 90° outliers
    assert abs(np.rad2deg(got[-1][3]) % 360 - 200.0) < 10.0  # the second talker, not the first


def test_level_invariant_with_the_causal_masker(arm, signals):
    """A causal masker (random weights) on the running level: the stream at 1000x and 1/1000x the level gives the
    same azimuths and activity and a scaled output."""
    audio, _ = signals
    config = S.StreamConfig(masker=MASK_NET_CONFIGS["causal"], ssl_every=1, refresh=16)
    variables = init_mask_net(config.masker, jax.random.PRNGKey(0))
    _, base = _run(config, arm, audio, _q(), variables=variables)
    for gain in (1e3, 1e-3):
        _, scaled = _run(config, arm, gain * audio, _q(), variables=variables)
        np.testing.assert_allclose(scaled.activity, base.activity, atol=1e-4)
        np.testing.assert_allclose(scaled.peak, base.peak, rtol=1e-3, atol=1e-5)
        np.testing.assert_allclose(np.asarray(scaled.enhanced) / gain, base.enhanced,
                                   atol=1e-3 * float(np.max(np.abs(base.enhanced))))


def test_chunks_and_a_vmapped_batch_equal_one_stream(arm, signals):
    audio, masks = signals
    config = S.StreamConfig(ssl_every=2, refresh=8)
    params = S.stream_params(arm)
    whole_state, whole = S.process(config, params, S.stream_init(config), audio, _q(), masks)
    state, head = S.process(config, params, S.stream_init(config), audio[:, :20 * HOP], _q(), masks[..., :20])
    state, tail = S.process(config, params, state, audio[:, 20 * HOP:], _q(), masks[..., 20:])
    np.testing.assert_allclose(np.concatenate([head.enhanced, tail.enhanced]), whole.enhanced, atol=1e-6)
    np.testing.assert_allclose(state.weights, whole_state.weights, atol=1e-6)
    batch = jax.vmap(functools.partial(S.process, config, params), in_axes=(None, 0, None, 0))
    _, both = batch(S.stream_init(config), jnp.stack([audio, audio[::-1]]), _q(), jnp.stack([masks, masks[::-1]]))
    _, flipped = S.process(config, params, S.stream_init(config), audio[::-1], _q(), masks[::-1])
    np.testing.assert_allclose(both.enhanced[0], whole.enhanced, atol=1e-5)
    np.testing.assert_allclose(both.enhanced[1], flipped.enhanced, atol=1e-5)
    np.testing.assert_allclose(both.tracked_deg[1], flipped.tracked_deg, atol=1e-3)


def test_bad_input_names_what_came_and_what_was_expected(arm, signals):
    audio, masks = signals
    config = S.StreamConfig()
    params, state = S.stream_params(arm), S.stream_init(config)
    with pytest.raises(ValueError, match=r"\[C, hop\] = \(16, 128\); got \(16, 100\)"):
        S.stream_update(config, params, state, jnp.zeros((16, 100), jnp.float32), _q(), jnp.asarray(masks[..., 0]))
    with pytest.raises(ValueError, match=r"joint angles \[7\].*got \(6,\)"):
        S.stream_update(config, params, state, jnp.zeros((16, HOP), jnp.float32), _q()[:6], jnp.asarray(masks[..., 0]))
    with pytest.raises(ValueError, match="no masks"):
        S.process(config, params, state, audio, _q())
    with pytest.raises(ValueError, match="whole hops of 128"):
        S.process(config, params, state, audio[:, :1000], _q(), masks)
    with pytest.raises(ValueError, match="causal masker"):
        S.StreamConfig(masker=MASK_NET_CONFIGS["small"])
    with pytest.raises(ValueError, match="`localiser` must be one of"):
        S.StreamConfig(localiser="music")


def test_band_steering_is_the_far_field_steering(arm):
    """Kills: a wrong bin offset, block size or phase step in the factored exponentials."""
    from armear_jax.grids import icosphere

    mics = mic_positions(arm, _q())[:8]
    directions = icosphere(2)
    expected = srp_weights(mics, directions).steering  # [256, 8, 162] on bins 1..256
    got = S.band_steering(mics, directions, 1, 257)
    # unit phasors; float32 phases up to 2π 8 kHz x 1.4 ms ~ 70 rad: rounding ~1e-5 rad
    np.testing.assert_allclose(got, expected, atol=5e-5)
    part = S.band_steering(mics, directions, 40, 77)  # a band that is not a whole number of blocks
    np.testing.assert_allclose(part, expected[39:76], atol=5e-5)
