"""The arm moving while it records: joint angles at any time, and a scene rendered through time-varying RIRs.

A timed trajectory (`arm.safety.plan_trajectory`: ``times [K]`` s from 0, ``waypoints [K, 7]`` rad, straight
joint-space segments) that starts moving `start_s` seconds into the recording gives the joint angles at any
time by linear interpolation per joint (`joints_at`), held at the first waypoint before and at the last one
after; `hop_joints` is the joint stream a streaming pipeline reads, one pose per STFT hop.

`render_moving` renders a scene for the 16 arm mics while the arm follows such a trajectory. Method: block
centres ``c_k = k B`` (B = `block_seconds` in samples, k = 0 .. ceil((N - 1) / B)), the pose ``q_k = q(c_k)``,
one full static render ``r_k`` (`room.scenes.render`, mixture, speech and noise ``[C, N]``) per *distinct*
pose (a still stretch of the arm costs one render), and the output

    y(n) = Σ_k w_k(n) r_k(n),    w_k(n) = max(0, 1 - |n - c_k| / B),

triangular cross-fades that sum to one everywhere: on ``[c_k, c_{k+1})`` it is ``r_k + u (r_{k+1} - r_k)``
with ``u = (n - c_k) / B``, so at a block centre it is that block's render exactly. Since convolution is
linear, this is the scene heard through the RIR ``h(n, τ) = Σ_k w_k(n) h_k(τ)``, interpolated linearly in
*reception* time n between the block poses: the right time index for a moving receiver, whose received sound
travelled to where the mic is when it arrives (the mic's own travel during the flight, |v| / c below 0.5 %
at the Gen3's joint speeds, is neglected: no Doppler shift). The stochastic late tail follows the pose
continuously (one random draw, shaped by the symmetric root of the mics' coherence), not redrawn per block.

Pose interpolation, and the bound to check. Cross-fading two renders is close to the continuous motion only
while each path length changes little between adjacent blocks against the wavelength: midway between two poses
a path that changed by Δℓ comes out as ``½ (1 + e^{-j 2π f Δℓ / c})``, of magnitude ``|cos(π f Δℓ / c)|``, a
dip that repeats at the block rate. Every path (direct or image) changes by at most the mic's displacement d,
so `max_block_displacement` (the largest displacement of any mic between adjacent block poses) bounds it: with
``d <= c / (8 f_max)`` the dip is at most ``1 - cos(π / 8)``, 0.7 dB, up to `f_max` (5.4 mm for 8 kHz, 2.1 cm
for 2 kHz). Above that frequency the blend is a smear of the two poses, not the moving array's Doppler-shifted
field; shorter blocks tighten it, at one render per block while moving.

The noise gain. `render`'s rule sets the noise gain from the SNR on sub-array A. A sits on the base and does
not move, but its images still change with the pose: the stochastic late tail is drawn jointly over all 16 mics
(the symmetric root of the sinc coherence, `room.fields.diffuse_noise`), so A's tail depends on where the other
twelve are (about 1 % in gain for joint 1 turned by 1 rad at Stat. 1). A recording has one gain, so every
block takes the gain of the pose at sample 0: each block away from that pose is rendered with the start pose as
`render`'s reference device (``{"arm": q_k, reference: q_0}``, the arm first so that what its unit records,
floors included, keeps the static render's random key), and the gains are checked equal.

Not modelled: what changes *because* the arm moves. The ego-noise (``realism.ego_noise``) is `render`'s holding
noise at each pose, not the louder noise of turning joints, and the links' scattering follows the pose like the
mics. Host-side NumPy at the edges, as `arm.safety`'s trajectory checks; signals ``[C, N]`` float32.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from armear_jax.arm.safety import validate_trajectory
from armear_jax.room.realism import IDEAL, Realism
from armear_jax.room.scenes import ArmDevice, Rendered, Scene, device_geometry, render
from armear_jax.stft import SAMPLE_RATE

__all__ = ["joints_at", "hop_joints", "block_poses", "render_moving", "max_block_displacement"]

HOP = 128  # samples: the STFT hop (docs/conventions.md)
POSE_DECIMALS = 9  # poses equal to 1e-9 rad share one render (a mic within 1.2 m of its joint moves < 2 nm)
GAIN_RTOL = 1e-6  # every block's render must report the start pose's noise gain to this relative tolerance
_GAIN_REFERENCE = "gain_reference"  # the start pose's device name in `render`'s mapping


def _number(value, name: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or (positive and value <= 0):
        raise ValueError(f"`{name}` must be a finite{' positive' if positive else ''} number; got {value!r}.")
    return float(value)


def _count(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"`{name}` must be an integer >= 1; got {value!r}.")
    return int(value)


def _trajectory(times, waypoints) -> tuple[np.ndarray, np.ndarray]:
    """`validate_trajectory` (shapes ``[K]``, ``[K, 7]``, finite, non-decreasing) and ``times[0] == 0``."""
    times, waypoints = validate_trajectory(times, waypoints)
    if times[0] != 0.0:
        raise ValueError(f"`times` must start at 0 s (the move's own clock; `start_s` places it in the "
                         f"recording); got times[0] = {times[0]:g} s.")
    return times, waypoints


def joints_at(times, waypoints, t, start_s: float = 0.0) -> np.ndarray:
    """Joint angles ``[M, 7]`` (rad) at recording times `t` ``[M]`` (s; a scalar counts as ``[1]``).

    The trajectory ``times [K]`` (s, non-decreasing, from 0) and ``waypoints [K, 7]`` (rad) starts moving at
    `start_s` s: before then the arm holds ``waypoints[0]``, after ``start_s + times[-1]`` ``waypoints[-1]``, and
    in between each joint is interpolated linearly in time between the waypoints around it (a waypoint is
    returned exactly at its own time). Raises ValueError naming the shape or value that came.
    """
    times, waypoints = _trajectory(times, waypoints)
    start_s = _number(start_s, "start_s")
    t = np.asarray(t, float)
    if t.ndim > 1:
        raise ValueError(f"`t` must be [M] seconds (or a scalar); got shape {t.shape}.")
    t = np.atleast_1d(t)
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ValueError(f"`t` must be finite; t[{bad[0]}] is {t[bad[0]]}.")
    local = t - start_s  # the move's own clock
    out = np.broadcast_to(waypoints[0], (len(t), waypoints.shape[1])).copy()
    if len(times) > 1:
        i = np.clip(np.searchsorted(times, local, side="right") - 1, 0, len(times) - 2)
        span = times[i + 1] - times[i]  # > 0 wherever 0 < local < times[-1]
        inside = (local > 0.0) & (local < times[-1])
        f = np.where(inside, (local - times[i]) / np.where(span > 0, span, 1.0), 0.0)
        out = np.where(inside[:, None], waypoints[i] + f[:, None] * (waypoints[i + 1] - waypoints[i]), out)
    return np.where((local >= times[-1])[:, None], waypoints[-1], out)


def hop_joints(times, waypoints, num_samples: int, start_s: float = 0.0, hop: int = HOP,
               sample_rate: float = SAMPLE_RATE) -> np.ndarray:
    """The joint stream ``[T, 7]`` (rad) a streaming pipeline reads beside `num_samples` of audio: hop k's
    pose is the arm's at the END of the hop, sample ``(k + 1) hop`` (`joints_at` at ``(k + 1) hop /
    sample_rate`` s), for ``T = ceil(num_samples / hop)`` hops (the last one may end past the audio)."""
    num_samples, hop = _count(num_samples, "num_samples"), _count(hop, "hop")
    sample_rate = _number(sample_rate, "sample_rate", positive=True)
    hops = -(-num_samples // hop)
    return joints_at(times, waypoints, np.arange(1, hops + 1) * hop / sample_rate, start_s)


def block_poses(times, waypoints, num_samples: int, start_s: float = 0.0, block_seconds: float = 0.05,
                sample_rate: float = SAMPLE_RATE) -> tuple[np.ndarray, np.ndarray]:
    """The cross-fade blocks of `render_moving`: ``(centres [B], q [B, 7])``, block k centred on sample
    ``k · round(block_seconds · sample_rate)``, k = 0 .. ceil((N - 1) / block), every block whose weight
    reaches into ``[0, N)``, and the arm's pose there (`joints_at`)."""
    num_samples = _count(num_samples, "num_samples")
    sample_rate = _number(sample_rate, "sample_rate", positive=True)
    block = int(round(_number(block_seconds, "block_seconds", positive=True) * sample_rate))
    if block < 1:
        raise ValueError(f"`block_seconds` must be at least one sample (1 / {sample_rate:g} s); "
                         f"got {block_seconds!r}.")
    centres = np.arange(-(-(num_samples - 1) // block) + 1) * block
    return centres, joints_at(times, waypoints, centres / sample_rate, start_s)


def _pose_key(q) -> tuple[float, ...]:
    return tuple(np.round(np.asarray(q, float), POSE_DECIMALS).tolist())


def render_moving(scene: Scene, times, waypoints, speech, start_s: float = 0.0, block_seconds: float = 0.05,
                  realism: Realism = IDEAL, sample_rate: float = SAMPLE_RATE,
                  progress: Callable[[int, int], None] | None = None) -> Rendered:
    """`scene` as the 16 arm mics record it while the arm follows the trajectory ``times [K]`` (s, from 0),
    ``waypoints [K, 7]`` (rad), starting to move `start_s` s into the dry `speech` ``[N]``.

    Block-wise static renders cross-faded (module docstring): block centres every `block_seconds`, one
    `render` per distinct pose (equal to `POSE_DECIMALS` rad), triangular weights summing to one. The noise
    gain is the start pose's (the pose at sample 0) for every block, checked to `GAIN_RTOL`. `progress`, if
    given, is called ``progress(done, total)`` after each render. A trajectory that never moves gives
    `render`'s result at its pose exactly, in one render; each pose away from the start renders the start pose
    too (`render`'s reference device), about twice the cost of a static render.

    Returns:
      `room.scenes.Rendered`: `mixture`, `speech`, `noise` ``[16, N]`` float32 and the noise `gain`.
    """
    speech = np.asarray(speech, np.float32)
    if speech.ndim != 1 or speech.shape[0] < 1:
        raise ValueError(f"`speech` must be the dry signal [N] with N >= 1; got shape {speech.shape}.")
    n = speech.shape[0]
    centres, poses = block_poses(times, waypoints, n, start_s, block_seconds, sample_rate)
    block = int(centres[1] - centres[0]) if len(centres) > 1 else 1
    keys = [_pose_key(q) for q in poses]
    last_use = {key: k for k, key in enumerate(keys)}
    first_pose = {}
    for key, q in zip(keys, poses):
        first_pose.setdefault(key, q)
    total, renders, gain = len(first_pose), {}, []
    start = ArmDevice(tuple(poses[0].tolist()))

    def rendered(key) -> Rendered:
        if key not in renders:
            arm = ArmDevice(tuple(first_pose[key].tolist()))
            if key == keys[0]:
                out = render(scene, {"arm": arm}, speech, sample_rate=sample_rate, realism=realism)["arm"]
            else:
                out = render(scene, {"arm": arm, _GAIN_REFERENCE: start}, speech, reference=_GAIN_REFERENCE,
                             sample_rate=sample_rate, realism=realism)["arm"]
            if gain and not abs(out.gain - gain[0]) <= GAIN_RTOL * abs(gain[0]):
                raise ValueError(f"the render at q = {np.round(first_pose[key], 4).tolist()} rad reports noise gain "
                                 f"{out.gain!r}; expected the start pose's {gain[0]!r} (relative tolerance "
                                 f"{GAIN_RTOL:g}): every block must take the gain of the pose at sample 0.")
            gain.append(out.gain)
            renders[key] = out
            if progress is not None:
                progress(len(gain), total)
        return renders[key]

    fields = ("mixture", "speech", "noise")
    out = None
    for k, (c, key) in enumerate(zip(centres, keys)):
        stop = min(c + block, n)
        if c >= stop:
            break
        here = rendered(key)
        if out is None:
            out = {name: np.empty_like(np.asarray(getattr(here, name), np.float32)) for name in fields}
        after = keys[k + 1] if k + 1 < len(keys) and stop - c > 1 else key
        if after == key:
            for name in fields:
                out[name][:, c:stop] = getattr(here, name)[:, c:stop]
        else:
            there = rendered(after)
            f = (np.arange(c, stop) - c) / block  # [L], 0 at this block's centre
            for name in fields:
                a = np.asarray(getattr(here, name)[:, c:stop], np.float64)
                b = np.asarray(getattr(there, name)[:, c:stop], np.float64)
                out[name][:, c:stop] = (a + f[None, :] * (b - a)).astype(np.float32)
        if last_use[key] <= k:
            del renders[key]  # no later block uses this pose: keep at most the renders still to come
    return Rendered(out["mixture"], out["speech"], out["noise"], gain[0])


def max_block_displacement(times, waypoints, num_samples: int, start_s: float = 0.0, block_seconds: float = 0.05,
                           realism: Realism = IDEAL, sample_rate: float = SAMPLE_RATE) -> float:
    """The largest displacement (m) of any of the 16 mics (as built under `realism`) between adjacent block
    poses of `render_moving` with these arguments: the bound d of the module docstring, to keep below
    ``c / (8 f_max)`` (5.4 mm for 8 kHz) for a cross-fade dip of at most 0.7 dB up to `f_max`."""
    _, poses = block_poses(times, waypoints, num_samples, start_s, block_seconds, sample_rate)
    mics, cache = [], {}
    for q in poses:
        key = _pose_key(q)
        if key not in cache:
            cache[key] = np.asarray(device_geometry(ArmDevice(tuple(q.tolist())), realism=realism)[0], float)
        mics.append(cache[key])
    mics = np.stack(mics)  # [B, C, 3]
    if len(mics) < 2:
        return 0.0
    return float(np.max(np.linalg.norm(np.diff(mics, axis=0), axis=-1)))
