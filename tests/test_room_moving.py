"""The moving array (`room.moving`): joint angles through time, the hop-wise joint stream, and block-wise
cross-faded renders, against `numpy.interp`, fake renders with known signals, and static renders at the
poses the arm holds before and after a turn of joint 1."""

import numpy as np
import pytest

from armear_jax.arm.poses import named_pose
from armear_jax.arm.safety import plan_trajectory
from armear_jax.room import moving
from armear_jax.room.realism import IDEAL, LAB
from armear_jax.room.scenes import ArmDevice, Rendered, device_geometry, render

FS = 16000


@pytest.fixture(scope="module")
def scene():
    from armear_jax.simulation import make_world

    return make_world(talker_doa=90, noise_doa=250, noise_kind="drill", snr_db=10).scene


@pytest.fixture(scope="module")
def speech():
    from armear_jax.datasets import embedded_speech

    return embedded_speech("test")[0].load()[:24000]  # 1.5 s


# ---------------------------------------------------------------------------------------------- joints through time


def test_joints_at_holds_the_ends_and_matches_numpy_interp(rng):
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.4, 5))])  # [6], uneven
    waypoints = rng.uniform(-2.0, 2.0, (6, 7))
    start = 0.7
    t = np.concatenate([rng.uniform(-0.5, start + times[-1] + 0.5, 200), start + times, [start - 3.0, 99.0]])
    q = moving.joints_at(times, waypoints, t, start_s=start)
    assert q.shape == (len(t), 7)
    reference = np.stack([np.interp(t - start, times, waypoints[:, j]) for j in range(7)], axis=1)
    np.testing.assert_allclose(q, reference, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(q[t <= start], np.broadcast_to(waypoints[0], q[t <= start].shape))
    after = t >= start + times[-1]
    np.testing.assert_array_equal(q[after], np.broadcast_to(waypoints[-1], q[after].shape))
    np.testing.assert_array_equal(q[200:206], waypoints)  # each waypoint exactly at its own time
    # a two-waypoint move is halfway at its midpoint; a scalar time is one row
    two = moving.joints_at([0.0, 2.0], waypoints[:2], 1.0 + 0.25, start_s=0.25)
    np.testing.assert_allclose(two, [(waypoints[0] + waypoints[1]) / 2], rtol=0, atol=1e-15)


def test_joints_at_rejects_bad_trajectories_naming_what_came():
    good = np.zeros((3, 7))
    with pytest.raises(ValueError, match=r"\[K, 7\].*\(3, 6\)"):
        moving.joints_at([0.0, 1.0, 2.0], np.zeros((3, 6)), [0.5])
    with pytest.raises(ValueError, match=r"`times` must be \[K\].*\(4,\)"):
        moving.joints_at([0.0, 1.0, 2.0, 3.0], good, [0.5])
    with pytest.raises(ValueError, match="non-decreasing"):
        moving.joints_at([0.0, 2.0, 1.0], good, [0.5])
    with pytest.raises(ValueError, match=r"start at 0 s.*0\.5"):
        moving.joints_at([0.5, 1.0, 2.0], good, [0.5])
    with pytest.raises(ValueError, match=r"`t` must be \[M\].*\(2, 2\)"):
        moving.joints_at([0.0, 1.0, 2.0], good, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="`start_s`"):
        moving.joints_at([0.0, 1.0, 2.0], good, [0.5], start_s=float("nan"))


@pytest.mark.parametrize("num_samples", [1, 1000, 1024])
def test_hop_joints_is_the_pose_at_the_end_of_each_hop(num_samples):
    times, waypoints = plan_trajectory(named_pose("stat_1"), named_pose("stat_2"), 1.0)
    start = 0.01
    stream = moving.hop_joints(times, waypoints, num_samples, start_s=start, hop=128, sample_rate=FS)
    hops = int(np.ceil(num_samples / 128))
    assert stream.shape == (hops, 7)
    for k in range(hops):
        np.testing.assert_array_equal(stream[k], moving.joints_at(times, waypoints, (k + 1) * 128 / FS, start)[0])
    assert not np.array_equal(stream[0], stream[-1]) or num_samples == 1  # the arm moves within the clip


# ------------------------------------------------------------------------------------ cross-fades on fake renders


def _fake_render(signal_of_pose, calls, gain_of_pose=lambda q: 0.25, gain_from_reference=True):
    """A `render` stand-in: signals chosen by the arm's pose, the gain from the reference device's pose (the
    first device unless named), as `room.scenes.render`'s SNR rule (or from the arm's own pose, a render that
    ignores its reference); each call's poses are logged."""

    def fake(scene, devices, speech, reference=None, sample_rate=FS, realism=IDEAL):
        ref = devices[reference] if reference is not None else next(iter(devices.values()))
        q = np.asarray(devices["arm"].q)
        calls.append((q, np.asarray(ref.q), len(devices)))
        s, b = signal_of_pose(q)
        return {"arm": Rendered(s + b, s, b, gain_of_pose(np.asarray(ref.q) if gain_from_reference else q))}

    return fake


def test_crossfade_weights_sum_to_one(monkeypatch, rng):
    n = 5000
    s, b = rng.standard_normal((2, 16, n)).astype(np.float32)
    calls, done = [], []
    monkeypatch.setattr(moving, "render", _fake_render(lambda q: (s, b), calls))
    times, waypoints = plan_trajectory(named_pose("stat_1"), named_pose("stat_2"), 1.0)
    out = moving.render_moving(None, times, waypoints, np.zeros(n, np.float32), start_s=0.05, block_seconds=0.03,
                               progress=lambda i, total: done.append((i, total)))
    np.testing.assert_array_equal(out.speech, s)
    np.testing.assert_array_equal(out.noise, b)
    np.testing.assert_array_equal(out.mixture, s + b)
    assert out.speech.dtype == np.float32 and out.gain == 0.25
    _, poses = moving.block_poses(times, waypoints, n, 0.05, 0.03)
    distinct = len({tuple(q) for q in poses})
    assert distinct > 5 and len(calls) == distinct  # one render per distinct pose, the still start once
    assert done == [(i + 1, distinct) for i in range(distinct)]
    for q, q_ref, count in calls:  # every render away from the start pose takes its gain from the start pose
        np.testing.assert_array_equal(q_ref, poses[0])
        assert count == (1 if np.array_equal(q, poses[0]) else 2)


def test_crossfade_between_two_poses_is_the_linear_blend(monkeypatch, rng):
    """Blocks of 800 samples; the arm jumps from pose A to pose B between block centres 2 and 3 (a 10 ms move
    starting at centre 2): A exactly up to sample 1600, B exactly from 2400, ``(1 - f) A + f B`` between."""
    n, block = 4321, 800
    q_a = named_pose("stat_1")
    q_b = q_a + np.array([0.3, 0, 0, 0, 0, 0, 0])
    signals = {round(q_a[0], 6): rng.standard_normal((2, 16, n)).astype(np.float32),
               round(q_b[0], 6): rng.standard_normal((2, 16, n)).astype(np.float32)}
    calls = []
    monkeypatch.setattr(moving, "render", _fake_render(lambda q: signals[round(q[0], 6)], calls))
    out = moving.render_moving(None, [0.0, 0.01], np.stack([q_a, q_b]), np.zeros(n, np.float32), start_s=0.1,
                               block_seconds=block / FS)
    (a_s, a_b), (b_s, b_b) = signals[round(q_a[0], 6)], signals[round(q_b[0], 6)]
    assert len(calls) == 2
    for got, a, b in [(out.speech, a_s, b_s), (out.noise, a_b, b_b), (out.mixture, a_s + a_b, b_s + b_b)]:
        np.testing.assert_array_equal(got[:, :1601], a[:, :1601])  # centres 0, 800 and 1600 hold A
        np.testing.assert_array_equal(got[:, 2400:], b[:, 2400:])  # centres 2400, 3200, 4000 hold B
        f = (np.arange(1600, 2400) - 1600) / block
        blend = (1 - f) * a[:, 1600:2400].astype(np.float64) + f * b[:, 1600:2400]
        np.testing.assert_allclose(got[:, 1600:2400], blend, rtol=0, atol=1e-6)  # float32 rounding of |x| < 10


def test_render_moving_refuses_a_render_whose_gain_follows_the_pose(monkeypatch, rng):
    n = 3000
    s, b = rng.standard_normal((2, 16, n)).astype(np.float32)
    times, waypoints = plan_trajectory(named_pose("stat_1"), named_pose("stat_1") + 0.2, 1.0)
    for from_reference in (True, False):
        monkeypatch.setattr(moving, "render", _fake_render(lambda q: (s, b), [], lambda q: 0.2 + q[0],
                                                           gain_from_reference=from_reference))
        if from_reference:  # the start pose as reference: one gain
            out = moving.render_moving(None, times, waypoints, np.zeros(n, np.float32), block_seconds=0.02)
            assert out.gain == 0.2 + named_pose("stat_1")[0]
        else:
            with pytest.raises(ValueError, match=r"noise gain .*expected the start pose's"):
                moving.render_moving(None, times, waypoints, np.zeros(n, np.float32), block_seconds=0.02)
    with pytest.raises(ValueError, match=r"`speech` must be the dry signal \[N\].*\(2, 3000\)"):
        moving.render_moving(None, times, waypoints, np.zeros((2, n), np.float32))


# ------------------------------------------------------------------------------------------------ real renders


def test_a_still_trajectory_is_the_static_render_in_one_render(monkeypatch, scene, speech):
    q = named_pose("stat_1")
    calls = []

    def counted(*args, **kwargs):
        calls.append(args[1])
        return render(*args, **kwargs)

    monkeypatch.setattr(moving, "render", counted)
    out = moving.render_moving(scene, [0.0, 0.4, 1.0], np.stack([q, q, q]), speech[:16000], start_s=0.2)
    assert len(calls) == 1 and list(calls[0]) == ["arm"]
    static = render(scene, {"arm": ArmDevice(tuple(q))}, speech[:16000])["arm"]
    for name in ("mixture", "speech", "noise"):  # bit for bit: every sample is the one render's
        np.testing.assert_array_equal(getattr(out, name), getattr(static, name))
    assert out.gain == static.gain


def test_turning_joint_1_moves_from_the_start_render_to_the_end_render(scene, speech):
    """Joint 1 turns by 1 rad (57°) in 1.02 s from 0.2 s into 1.5 s of speech (speed fraction 0.7: at the brief's
    0.5 the 1.43 s move would leave no still 0.2 s at the end), blocks of 0.1 s.

    First 0.2 s: every block whose weight reaches it is centred at <= 0.2 s, where the arm has not moved, so it
    is the start pose's static render bit for bit. Last 0.2 s (the move ends at 1.223 s; the blocks there are
    centred at 1.3-1.5 s): the end pose's speech bit for bit, and its noise times the start pose's gain over
    its own (IDEAL noise is gain x image, so to float32 rounding, 1e-6 of the peak). Middle (0.6-0.9 s):
    sub-arrays B-D, which turn with the arm (D by ~0.4 m), differ from both static renders by > 30 % (0.60 and
    0.71 measured); A, on the base, stays within 10 % of both (0.05: only its share of the late tail, drawn
    jointly over all 16 mics, follows the others)."""
    q0 = named_pose("stat_1")
    times, waypoints = plan_trajectory(q0, q0 + np.array([1.0, 0, 0, 0, 0, 0, 0]), 0.7)
    assert 1.0 < times[-1] < 1.05
    out = moving.render_moving(scene, times, waypoints, speech, start_s=0.2, block_seconds=0.1)
    start = render(scene, {"arm": ArmDevice(tuple(q0))}, speech)["arm"]
    end = render(scene, {"arm": ArmDevice(tuple(waypoints[-1]))}, speech)["arm"]
    assert out.gain == start.gain and abs(end.gain / start.gain - 1) > 1e-3  # one gain, the start pose's
    e = int(0.2 * FS)
    for name in ("mixture", "speech", "noise"):
        np.testing.assert_array_equal(getattr(out, name)[:, :e], getattr(start, name)[:, :e])
    np.testing.assert_array_equal(out.speech[:, -e:], end.speech[:, -e:])
    scaled = end.noise[:, -e:] * (start.gain / end.gain)
    np.testing.assert_allclose(out.noise[:, -e:], scaled, rtol=0, atol=1e-6 * np.max(np.abs(scaled)))

    def rel(x, y):
        return float(np.linalg.norm(x - y) / np.linalg.norm(y))

    mid = slice(int(0.6 * FS), int(0.9 * FS))
    for static in (start, end):
        assert rel(out.speech[4:, mid], static.speech[4:, mid]) > 0.3
        assert rel(out.speech[:4, mid], static.speech[:4, mid]) < 0.1
    # the bound of the module docstring: joint 1 turns the mics about the base's z axis, so a mic at horizontal
    # radius r moves by the chord 2 r sin(δ / 2) when the joint turns by δ between adjacent blocks
    _, poses = moving.block_poses(times, waypoints, len(speech), 0.2, 0.1)
    turn = np.max(np.abs(np.diff(poses[:, 0])))
    mics = np.asarray(device_geometry(ArmDevice(tuple(q0)))[0], float)
    chord = 2 * np.max(np.hypot(mics[:, 0], mics[:, 1])) * np.sin(turn / 2)
    np.testing.assert_allclose(moving.max_block_displacement(times, waypoints, len(speech), 0.2, 0.1), chord,
                               rtol=1e-5)


def test_lab_realism_keeps_what_the_unit_records_at_the_end_pose(scene, speech):
    """Under LAB (scattering links, mic errors, floors), 1 s, joint 1 turns 0.3 rad from 0.3 s (done by 0.52 s),
    blocks of 0.25 s: the last 0.2 s is the end pose's static LAB render: its speech bit for bit, its noise to
    < 1 % (8e-4 measured: the floors are not rescaled with the gain, 0.18 % apart; had the arm lost the static
    render's recording key, its floors would differ by ~70 %)."""
    q0 = named_pose("stat_1")
    times, waypoints = plan_trajectory(q0, q0 + np.array([0.3, 0, 0, 0, 0, 0, 0]), 1.0)
    out = moving.render_moving(scene, times, waypoints, speech[:16000], start_s=0.3, block_seconds=0.25,
                               realism=LAB)
    end = render(scene, {"arm": ArmDevice(tuple(waypoints[-1]))}, speech[:16000], realism=LAB)["arm"]
    e = int(0.2 * FS)
    np.testing.assert_array_equal(out.speech[:, -e:], end.speech[:, -e:])
    scaled = end.noise[:, -e:] * (out.gain / end.gain)
    assert np.linalg.norm(out.noise[:, -e:] - scaled) < 0.01 * np.linalg.norm(scaled)
