"""The talker tracker of the stream (`armear_jax.streaming`): speech activity with a start/stop hysteresis, and
the azimuth as a windowed circular median of the SSL map peaks; an ``init``/``update`` pair on scalars."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from armear_jax.localisation import median_azimuth

__all__ = ["TrackerConfig", "TrackerState", "tracker_init", "track"]


@dataclasses.dataclass(frozen=True)
class TrackerConfig:
    """The talker tracker (rates per frame; a frame is one hop, 8 ms at the defaults).

    Activity ``a(t) = Σ_f M(t, f) P(t, f) / Σ_f P(t, f)`` is the pooled mask's share of the frame's power P on
    the SSL channels (level-free, in [0, 1]), smoothed at `activity_rate`. A talker starts when the smoothed
    activity rises above `start` and stops after `hold_frames` frames below `stop`. The tracked azimuth is the
    circular median (`localisation.median_azimuth`, the offline SSL's statistic) of the last `window` map peaks
    made while a talker was active (the peaks of silences do not enter): robust to the scattered peaks of
    noise-dominated frames, as a running mean is not. The window is the paper's SSL segment (3 s of speech at the
    defaults) and the peaks count equally, as in the offline median: a 1.5 s window, one weighted by activity, and
    one emptied at each start (a pause of `hold_frames` within a sentence emptied it) did worse on the SSL quick
    grid. A new talker takes over the median once half the window is theirs.
    """

    activity_rate: float = 0.1
    start: float = 0.4
    stop: float = 0.25
    hold_frames: int = 40
    window: int = 48  # active map peaks (48 x 8 frames: 3 s of speech at the defaults)

    def __post_init__(self):
        if not 0.0 < self.activity_rate <= 1.0:
            raise ValueError(f"`activity_rate` must be in (0, 1]; got {self.activity_rate}.")
        if self.window < 1:
            raise ValueError(f"`window` must be >= 1 map; got {self.window}.")
        if not 0.0 <= self.stop <= self.start <= 1.0:
            raise ValueError(f"need 0 <= stop <= start <= 1; got stop={self.stop}, start={self.start}.")
        if self.hold_frames < 1:
            raise ValueError(f"`hold_frames` must be >= 1; got {self.hold_frames}.")


class TrackerState(NamedTuple):
    """The tracker's carry (scalars and the ``[W]`` window)."""

    activity: jax.Array  # smoothed activity, scalar
    active: jax.Array  # bool
    quiet: jax.Array  # int32, frames below `stop` while active
    peak_azimuth: jax.Array  # rad, the last map's peak direction
    peak: jax.Array  # the last map's peak value
    history: jax.Array  # [W] rad, the last W map peaks (a ring)
    weights: jax.Array  # [W] 1 for a kept peak, 0 for an empty slot
    maps: jax.Array  # int32, peaks kept (the ring's write position)
    tracked: jax.Array  # rad, the tracked azimuth


def tracker_init(tracker: TrackerConfig) -> TrackerState:
    """No talker, an empty window."""
    zero = jnp.float32(0.0)
    window = jnp.zeros((tracker.window,), jnp.float32)
    return TrackerState(zero, jnp.bool_(False), jnp.int32(0), zero, zero, window, window, jnp.int32(0), zero)


def track(tracker: TrackerConfig, state: TrackerState, activity, mapped, peak_azimuth, peak):
    """Activity hysteresis every frame; a frame with a new map (`mapped`) while a talker is active adds its peak to
    the window."""
    smoothed = (1.0 - tracker.activity_rate) * state.activity + tracker.activity_rate * activity
    started = ~state.active & (smoothed > tracker.start)
    quiet = jnp.where(state.active & (smoothed < tracker.stop), state.quiet + 1, 0)
    stopped = state.active & (quiet >= tracker.hold_frames)
    active = (state.active | started) & ~stopped
    peak_azimuth = jnp.where(mapped, peak_azimuth, state.peak_azimuth)
    weights = state.weights
    kept = mapped & active  # only peaks made while a talker speaks enter the window
    slot = state.maps % tracker.window
    history = jnp.where(kept, state.history.at[slot].set(peak_azimuth), state.history)
    weights = jnp.where(kept, weights.at[slot].set(1.0), weights)
    tracked = jnp.where(jnp.any(weights > 0), median_azimuth(history, weights), state.tracked)
    new = TrackerState(smoothed, active, jnp.where(active, quiet, 0).astype(jnp.int32), peak_azimuth,
                       jnp.where(mapped, peak, state.peak), history, weights,
                       state.maps + kept.astype(jnp.int32), tracked)
    return new, started, stopped
