"""The whole chain one hop at a time, with the array's geometry following the arm.

Over 350 lines because the docstrings carry the method; the code is about 200 lines.

One `stream_init` / `stream_update` pair: each update takes one hop of 16-channel audio ``[C, hop]`` and the
joint angles ``[7]`` at the end of that hop, and returns the enhanced hop ``[hop]`` with what the frame showed
(`StreamOutput`). Per frame:

1. analysis: the last ``n_fft`` samples, windowed, ``Y(t) [C, F]`` (frame t of `stft.stft`, one frame later);
2. masks ``[C, F]``: the causal mask network (`mask_net.stream_update`) on log-magnitudes scaled by a running
   level estimate (the offline masker scales by the whole recording's RMS, which a stream does not have), or
   masks the caller supplies (oracle masks in simulation);
3. SSL on the SSL channels (sub-arrays A+B): the paper's online SCMs (rate α), the map of the named localiser
   (`STREAM_LOCALISERS`) with the steering of the mic positions FK gives for this frame's joint angles, and
   its peak azimuth
   (every `ssl_every` frames: the steering of a moving array is new each time, and the map is most of the
   cost);
4. a tracker (`armear_jax.tracking`): speech activity from the pooled mask, a start/stop hysteresis, an azimuth
   smoothed while a talker is active;
5. beamforming on all channels: recursive masked SCMs (``Φ(t) = (1 - a_t) Φ(t - 1) + a_t x̂ x̂ᴴ`` with
   ``x̂ = M ⊙ Y`` as in `covariance.masked_scms`, ``a_t = max(1 / (t + 1), beam_alpha)``: the running mean of
   the offline SCMs until ``1 / beam_alpha`` frames, then exponential forgetting), the named beamformer's
   weights (`beamforming.BEAMFORMERS`) refreshed every `refresh` frames once the SCMs hold ``2 C`` frames (the
   reference mic passes through until then: 32 frames, 0.26 s, for 16 mics), the frame filtered and
   overlap-added.

Latency: each emitted hop is the input delayed by ``n_fft - hop`` samples (24 ms at the defaults: one window
less one hop), and the weights that filter it were computed from SCMs at most ``refresh - 1`` frames old
(``refresh · hop / fs`` = 128 ms at K = 16). The state is a pytree: `jax.vmap` over a batch of streams.
`process` runs `stream_update` over a whole recording (or a chunk of one) with `jax.lax.scan`.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import TYPE_CHECKING, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import _checks
from armear_jax.beamforming import BEAMFORMERS, REFERENCE_MIC, beamformer_weights
from armear_jax.covariance import OnlineScmState, online_scm_init, online_scm_update
from armear_jax.grids import azimuth, icosphere
from armear_jax.localisation import local_grid, srp_weights, whitened_scm
from armear_jax.mask_net import REFERENCE_RMS, MaskNetConfig, log_magnitude, stream_init as masker_init
from armear_jax.mask_net import StreamState as MaskerState, stream_update as masker_update
from armear_jax.numerics import abs_sq, phase_normalise, safe_divide, tiny
from armear_jax.steering import SPEED_OF_SOUND, far_field_delays
from armear_jax.stft import DEFAULT, SAMPLE_RATE, StftConfig
from armear_jax.tracking import TrackerConfig, TrackerState, track, tracker_init

if TYPE_CHECKING:  # the CLI lists this module's names without loading MuJoCo
    from armear_jax.arm.kinematics import ArmModel

__all__ = ["TrackerConfig", "StreamConfig", "StreamParams", "TrackerState", "StreamState", "StreamOutput",
           "STREAM_LOCALISERS", "band_steering", "stream_params", "stream_init", "stream_update", "process", "latency_samples"]


def _quadratic_map(matrix: jax.Array, steering: jax.Array) -> jax.Array:
    """``Σ_f Σ_{u≠v} Re[conj(d_u) m_uv d_v] / (S (S - 1) F')``: ``[F', S, S], [F', S, G] -> [G]``.

    The pair sum of `localisation.srp_map` for one frame (``ψ_uv = m_uv + conj(m_vu)`` folds both orders),
    computed as the quadratic form ``Re(dᴴ M d)`` less its direction-free diagonal (``|d_u| = 1``): real
    batched products, no gather of the ``P`` pair weights (which cost ~7x more per frame with a new geometry).
    """
    f, s, _ = steering.shape
    d_re, d_im, m_re, m_im = jnp.real(steering), jnp.imag(steering), jnp.real(matrix), jnp.imag(matrix)
    md_re, md_im = m_re @ d_re - m_im @ d_im, m_re @ d_im + m_im @ d_re  # M d
    quadratic = jnp.sum(d_re * md_re + d_im * md_im, axis=(0, 1))  # Re(dᴴ M d)
    diagonal = jnp.sum(jnp.real(jnp.trace(matrix, axis1=1, axis2=2)))
    return (quadratic - diagonal) / float(s * (s - 1) * f)


def _whitened_srp_phat_frame(phi_xx, phi_bb, band, steering, loading: float):
    del band  # the whitened map reads only the SCMs
    return _quadratic_map(phase_normalise(whitened_scm(phi_xx, phi_bb, loading)), steering)


def _srp_phat_frame(phi_xx, phi_bb, band, steering, loading: float):
    del phi_xx, phi_bb, loading  # the baseline: this frame's PHAT cross-spectra only, M = q qᴴ
    unit = phase_normalise(band).T  # [F', S]
    coherent = abs_sq(jnp.einsum("fs,fsg->fg", jnp.conj(unit), steering))  # |qᴴ d|² = Re(dᴴ q qᴴ d)
    f, s, _ = steering.shape
    return (jnp.sum(coherent, axis=0) - jnp.sum(abs_sq(unit))) / float(s * (s - 1) * f)


# name -> (Φ̂_XX [F', S, S], Φ̂_BB [F', S, S], this frame's band Y [S, F'], steering [F', S, G], loading) -> map [G],
# each the per-frame map of the offline localiser of the same name (`localisation.LOCALISERS`)
STREAM_LOCALISERS = {"whitened-srp-phat": _whitened_srp_phat_frame, "srp-phat": _srp_phat_frame}


@dataclasses.dataclass(frozen=True)
class StreamConfig:
    """Static settings of the stream (hashable: a static argument under jit).

    Attributes:
      masker: the causal `MaskNetConfig` of `StreamParams.masker_variables`, or None when the caller supplies the
        masks each frame.
      ssl_channels: the 0-based channels that localise (the paper: sub-arrays A and B, mics 1-8).
      alpha: the SSL oSCMs' rate α (the paper: 0.1).
      localiser: a name in `STREAM_LOCALISERS`.
      ssl_loading: relative diagonal loading of Φ̂_BB in the whitening.
      frequency_range: ``(lo, hi)`` Hz of the SSL band (None: every bin but DC, as offline).
      ssl_every: the map (and the tracker's azimuth) is computed every `ssl_every` frames (8: every 64 ms, 15
        maps a second; one map costs about as much as 30 frames of everything else); the SSL SCMs are updated
        every frame.
      refine_deg, refine_num: the coarse grid's peak is refined on a ``refine_num²`` local grid ±`refine_deg`
        around it (`localisation.local_grid`; ``refine_num <= 1``: no refinement).
      beamformer: a name in `beamforming.BEAMFORMERS`; reference: its 0-based reference mic (15 = mic 16).
      beam_alpha: the floor of the beamformer SCMs' rate (memory ``1 / beam_alpha`` frames; 0.002 is 500 frames,
        4 s: on the enhancement quick grid 0.005, 1.6 s, lost about 2 dB of SI-SDR against the whole-utterance
        SCMs with oracle masks).
      refresh: K, the frames between weight refreshes.
      level_seconds: memory of the running level the masker's input is scaled by.
      tracker: `TrackerConfig`.
      stft: the `StftConfig` (``n_fft`` a multiple of ``hop``); sample_rate: Hz.
    """

    masker: MaskNetConfig | None = None
    ssl_channels: tuple[int, ...] = tuple(range(8))
    alpha: float = 0.1
    localiser: str = "whitened-srp-phat"
    ssl_loading: float = 1e-3
    frequency_range: tuple[float, float] | None = None
    ssl_every: int = 8
    refine_deg: float = 8.0
    refine_num: int = 5
    beamformer: str = "mvdr"
    reference: int = REFERENCE_MIC
    beam_alpha: float = 0.002
    refresh: int = 16
    level_seconds: float = 3.0
    tracker: TrackerConfig = TrackerConfig()
    stft: StftConfig = DEFAULT
    sample_rate: float = SAMPLE_RATE

    def __post_init__(self):
        if self.masker is not None and self.masker.bidirectional:
            raise ValueError("streaming needs a causal masker (bidirectional=False, e.g. MASK_NET_CONFIGS['causal']); "
                             f"got {self.masker}.")
        if self.localiser not in STREAM_LOCALISERS:
            raise ValueError(f"`localiser` must be one of {tuple(STREAM_LOCALISERS)}; got {self.localiser!r}.")
        if self.beamformer not in BEAMFORMERS:
            raise ValueError(f"`beamformer` must be one of {tuple(BEAMFORMERS)}; got {self.beamformer!r}.")
        if len(self.ssl_channels) < 2 or len(set(self.ssl_channels)) != len(self.ssl_channels):
            raise ValueError(f"`ssl_channels` must name two or more distinct channels; got {self.ssl_channels}.")
        if not 0.0 < self.alpha <= 1.0 or not 0.0 < self.beam_alpha <= 1.0:
            raise ValueError(f"`alpha` and `beam_alpha` must be in (0, 1]; got {self.alpha}, {self.beam_alpha}.")
        if self.refine_num > 1 and not 0.0 < self.refine_deg < 90.0:
            raise ValueError(f"`refine_deg` must be in (0, 90); got {self.refine_deg}.")
        if self.refresh < 1 or self.ssl_every < 1:
            raise ValueError(f"`refresh` and `ssl_every` must be >= 1 frame; got {self.refresh}, {self.ssl_every}.")
        if self.stft.n_fft % self.stft.hop:
            raise ValueError(f"streaming needs n_fft a multiple of hop; got {self.stft}.")
        if self.level_seconds <= 0:
            raise ValueError(f"`level_seconds` must be positive; got {self.level_seconds}.")

    @property
    def level_rate(self) -> float:
        return min(1.0, self.stft.hop / (self.level_seconds * self.sample_rate))


class StreamParams(NamedTuple):
    """The stream's arrays: the arm whose FK places the mics, the SSL direction grid ``[G, 3]`` and the causal
    masker's variables (None with caller-supplied masks)."""

    arm: ArmModel
    grid: jax.Array
    masker_variables: dict | None = None


def stream_params(arm: ArmModel, grid: jax.Array | None = None, masker_variables=None) -> StreamParams:
    """`StreamParams` with the default coarse grid, the 162 directions of `icosphere(2)` (about 17° apart; each
    peak is refined on a local grid, `StreamConfig.refine_num`). A ring at one elevation does not serve: sub-arrays
    A and B lie in two planes, and a talker 20-30° above them is confused front to back on a 0° ring."""
    grid = icosphere(2) if grid is None else jnp.asarray(grid, jnp.float32)
    _checks.check_rank(grid, 2, "grid", "[G, 3] (unit vectors)")
    return StreamParams(arm, grid, masker_variables)


class StreamState(NamedTuple):
    """Everything carried from hop to hop (a pytree)."""

    frame: jax.Array  # int32, frames processed
    analysis: jax.Array  # [C, n_fft - hop] the last input samples
    synthesis: jax.Array  # [n_fft - hop] the overlap-add tail of the output
    level: jax.Array  # running mean |Y|² (bias-corrected on use)
    masker: MaskerState | None
    ssl: OnlineScmState  # [F', S, S] on the SSL channels and band
    beam: OnlineScmState  # [F, C, C]
    weights: jax.Array  # [F, C] the beamformer weights in use
    tracker: TrackerState


class StreamOutput(NamedTuple):
    """One hop's results (scalars unless stated; angles in degrees in [0, 360))."""

    enhanced: jax.Array  # [hop], the input `latency_samples` earlier, filtered
    azimuth_deg: jax.Array  # the latest map's peak (a new map every `ssl_every` frames)
    peak: jax.Array  # that map's value there
    tracked_deg: jax.Array  # the tracker's smoothed azimuth
    activity: jax.Array  # this frame's speech activity in [0, 1]
    active: jax.Array  # bool: a talker is active
    started: jax.Array  # bool: one started at this frame
    stopped: jax.Array  # bool: one stopped at this frame
    input_db: jax.Array  # mean square of this hop on the reference mic, dB re full scale 1
    output_db: jax.Array  # mean square of the enhanced hop, dB re 1


def latency_samples(config: StreamConfig = StreamConfig()) -> int:
    """Samples between an input sample and its enhanced output: ``n_fft - hop``."""
    return config.stft.n_fft - config.stft.hop


STEERING_BLOCK = 16  # bins per block of `band_steering`


def band_steering(mics: jax.Array, directions: jax.Array, lo: int, hi: int, sample_rate: float = SAMPLE_RATE,
                  n_fft: int = DEFAULT.n_fft, speed_of_sound: float = SPEED_OF_SOUND) -> jax.Array:
    """`steering.far_field_steering` on the STFT bins ``lo..hi-1``, rearranged ``[F', C, G]`` as `SrpWeights`, with
    about 1/8 of its sines and cosines: ``exp(jkφ) = exp(j(lo + 16a)φ) · exp(jbφ)`` for bin ``k = lo + 16a + b``
    (φ = 2π Δf r·θ / c), two small tables multiplied out. The stream recomputes the steering at every map (the
    geometry follows the arm), where the transcendentals were half the map's cost. Float32 phases of up to
    ``hi φ``: the same rounding as the direct ``2π f r·θ / c``."""
    delays = far_field_delays(mics, directions, speed_of_sound).T  # [C, G] seconds
    step = 2.0 * np.pi * sample_rate / n_fft  # rad/s per bin
    count = hi - lo
    blocks = -(-count // STEERING_BLOCK)
    fine = np.arange(STEERING_BLOCK, dtype=np.float32)  # b
    coarse = (lo + STEERING_BLOCK * np.arange(blocks)).astype(np.float32)  # lo + 16 a

    def table(multiples):
        phase = jnp.asarray(multiples * step, delays.dtype)[:, None, None] * delays[None]
        return jax.lax.complex(jnp.cos(phase), jnp.sin(phase))  # [K, C, G]

    product = table(coarse)[:, None] * table(fine)[None]  # [A, 16, C, G]
    return product.reshape(blocks * STEERING_BLOCK, *delays.shape)[:count]


def _ssl_bins(config: StreamConfig) -> tuple[int, int]:
    probe = srp_weights(jnp.zeros((2, 3)), jnp.asarray([[1.0, 0.0, 0.0]]), config.sample_rate, config.stft,
                        config.frequency_range)
    return probe.bins


def stream_init(config: StreamConfig, num_channels: int = 16) -> StreamState:
    """The state before the first hop: silence in the buffers, zero SCMs, pass-through weights (the reference
    mic) until the first refresh, no talker."""
    if not max(config.ssl_channels) < num_channels or not 0 <= config.reference < num_channels:
        raise ValueError(f"`ssl_channels` {config.ssl_channels} and `reference` {config.reference} must be channels "
                         f"of the {num_channels}.")
    n_fft, hop, bins = config.stft.n_fft, config.stft.hop, config.stft.num_bins
    lo, hi = _ssl_bins(config)
    weights = jnp.zeros((bins, num_channels), jnp.complex64).at[:, config.reference].set(1.0)
    tracker = tracker_init(config.tracker)
    return StreamState(
        frame=jnp.int32(0), analysis=jnp.zeros((num_channels, n_fft - hop), jnp.float32),
        synthesis=jnp.zeros((n_fft - hop,), jnp.float32), level=jnp.float32(0.0),
        masker=None if config.masker is None else masker_init(config.masker, num_channels),
        ssl=online_scm_init(hi - lo, len(config.ssl_channels)), beam=online_scm_init(bins, num_channels),
        weights=weights, tracker=tracker)


def _synthesis_norm(config: StftConfig) -> np.ndarray:
    """``Σ_j w²[i + j hop]`` for the first hop of the buffer ``[hop]``: the overlap-add's normaliser there."""
    squared = np.asarray(config.window, np.float64) ** 2
    return squared.reshape(-1, config.hop).sum(axis=0)


def _masks(config: StreamConfig, params: StreamParams, state: StreamState, frame, masks):
    """(new masker state, new level, masks [C, F])."""
    power = jnp.mean(abs_sq(frame))
    rate = config.level_rate
    level = (1.0 - rate) * state.level + rate * power
    if masks is not None:
        return state.masker, level, masks
    if config.masker is None or params.masker_variables is None:
        raise ValueError("no masks: give `masks` [C, F] each frame, or a causal masker (StreamConfig.masker and "
                         "StreamParams.masker_variables).")
    corrected = level / (1.0 - (1.0 - rate) ** (state.frame.astype(jnp.float32) + 1.0))
    window_energy = frame.shape[-1] - 1  # n_fft / 2 for the sqrt-Hann window, as `mask_net.normalise_level`
    gain = REFERENCE_RMS * jnp.sqrt(window_energy / jnp.maximum(corrected, tiny(corrected.dtype)))
    masker, masks = masker_update(config.masker, params.masker_variables, state.masker,
                                  log_magnitude(frame * gain.astype(frame.dtype)))
    return masker, level, masks


def _degrees(radians):
    return jnp.mod(jnp.rad2deg(radians), 360.0)


def _db(x):
    return 10.0 * jnp.log10(jnp.maximum(jnp.mean(x * x), tiny(x.dtype)))


def stream_update(config: StreamConfig, params: StreamParams, state: StreamState, hop: jax.Array, q: jax.Array,
                  masks: jax.Array | None = None) -> tuple[StreamState, StreamOutput]:
    """One hop: ``[C, hop]`` audio and the joint angles ``[7]`` (rad) at its end -> (state, `StreamOutput`).

    `masks` ``[C, F]``: this frame's speech masks, when the config has no masker (oracle masks in simulation).
    Pure and jit-able with `config` static (`jax.jit(stream_update, static_argnums=0)`).
    """
    n_fft, size = config.stft.n_fft, config.stft.hop
    num_channels = state.analysis.shape[0]
    if hop.shape != (num_channels, size):
        raise ValueError(f"`hop` must be [C, hop] = {(num_channels, size)}; got {tuple(hop.shape)}.")
    if q.shape != (7,):
        raise ValueError(f"`q` must be the 7 joint angles [7] (rad) at the end of the hop; got {tuple(q.shape)}.")
    if masks is not None and masks.shape != (num_channels, config.stft.num_bins):
        raise ValueError(f"`masks` must be [C, F] = {(num_channels, config.stft.num_bins)}; got {tuple(masks.shape)}.")
    window = jnp.asarray(config.stft.window, jnp.float32)
    samples = jnp.concatenate([state.analysis, hop.astype(jnp.float32)], axis=1)  # [C, n_fft]
    frame = jnp.fft.rfft(samples * window[None], axis=-1)  # [C, F]
    masker, level, masks = _masks(config, params, state, frame, masks)
    masks = jnp.clip(masks.astype(jnp.float32), 0.0, 1.0)

    # SSL: online SCMs on the SSL channels and band every frame; the map at this frame's geometry every K' frames
    channels = np.asarray(config.ssl_channels)
    lo, hi = _ssl_bins(config)
    pooled = jnp.max(masks[channels], axis=0)  # [F], as `masks.pool_masks`
    band = frame[channels, lo:hi]  # [S, F']
    ssl = online_scm_update(state.ssl, band, pooled[lo:hi], config.alpha)
    mapped = (state.frame + 1) % config.ssl_every == 0

    def localise(_):
        from armear_jax.arm.kinematics import mic_positions

        mics = mic_positions(params.arm, q.astype(jnp.float32))[channels]

        def peak(directions):
            steering = band_steering(mics, directions, lo, hi, config.sample_rate, config.stft.n_fft)
            power_map = STREAM_LOCALISERS[config.localiser](ssl.phi_xx, ssl.phi_bb, band, steering,
                                                            config.ssl_loading)
            best = jnp.argmax(power_map)
            return directions[best], power_map[best]

        direction, value = peak(params.grid)
        if config.refine_num > 1:  # a second, local grid around the coarse peak (`localisation.local_grid`)
            direction, value = peak(local_grid(direction, config.refine_deg, config.refine_num))
        return azimuth(direction), value

    peak_azimuth, peak = jax.lax.cond(mapped, localise, lambda _: (state.tracker.peak_azimuth, state.tracker.peak),
                                      None)
    band_power = jnp.sum(abs_sq(band), axis=0)  # [F']
    activity = safe_divide(jnp.sum(pooled[lo:hi] * band_power), jnp.sum(band_power))
    tracker, started, stopped = track(config.tracker, state.tracker, activity, mapped, peak_azimuth, peak)

    # beamforming: recursive masked SCMs, weights refreshed every K frames
    rate = jnp.maximum(1.0 / (state.frame.astype(jnp.float32) + 1.0), config.beam_alpha).astype(frame.dtype)
    speech = masks.astype(frame.dtype) * frame
    noise = (1.0 - masks).astype(frame.dtype) * frame
    beam = OnlineScmState(
        (1.0 - rate) * state.beam.phi_xx + rate * jnp.einsum("cf,df->fcd", speech, jnp.conj(speech)),
        (1.0 - rate) * state.beam.phi_bb + rate * jnp.einsum("cf,df->fcd", noise, jnp.conj(noise)))
    seen = state.frame + 1
    refresh = (seen % config.refresh == 0) & (seen >= 2 * num_channels)  # SCMs of 2C frames at the first
    filters = jax.lax.cond(refresh, lambda b: beamformer_weights(b.phi_xx, b.phi_bb, config.reference,
                                                                 config.beamformer),
                           lambda b: state.weights, beam)
    output = jnp.einsum("fc,cf->f", jnp.conj(filters), frame)  # [F]
    overlap = jnp.concatenate([state.synthesis, jnp.zeros((size,), jnp.float32)])
    overlap = overlap + jnp.fft.irfft(output, n=n_fft) * window
    enhanced = overlap[:size] / jnp.asarray(_synthesis_norm(config.stft), jnp.float32)

    new_state = StreamState(state.frame + 1, samples[:, size:], overlap[size:], level, masker, ssl, beam, filters,
                            tracker)
    out = StreamOutput(enhanced, _degrees(tracker.peak_azimuth), tracker.peak, _degrees(tracker.tracked),
                       activity, tracker.active, started, stopped, _db(hop[config.reference]), _db(enhanced))
    return new_state, out


@functools.partial(jax.jit, static_argnums=0)
def _scan(config: StreamConfig, params: StreamParams, state: StreamState, hops, joints, masks):
    def step(carry, inputs):
        hop, q, mask = inputs
        return stream_update(config, params, carry, hop, q, mask)

    return jax.lax.scan(step, state, (hops, joints, masks))


def process(config: StreamConfig, params: StreamParams, state: StreamState, audio: jax.Array, joints: jax.Array,
            masks: jax.Array | None = None) -> tuple[StreamState, StreamOutput]:
    """`stream_update` over consecutive hops, jitted and scanned: audio ``[C, H hop]``, joints ``[H, 7]`` (or
    ``[7]`` for a still arm), masks ``[C, F, H]`` or None -> (state, `StreamOutput` with a leading ``[H]`` axis;
    `enhanced` ``[H, hop]``). Calling it chunk after chunk with the returned state equals one call."""
    _checks.check_rank(audio, 2, "audio", "[C, H hop]")
    size = config.stft.hop
    if audio.shape[1] % size:
        raise ValueError(f"`audio` must hold whole hops of {size} samples; got {audio.shape[1]} samples.")
    count = audio.shape[1] // size
    joints = jnp.asarray(joints, jnp.float32)
    joints = jnp.broadcast_to(joints, (count, 7)) if joints.shape == (7,) else joints
    if joints.shape != (count, 7):
        raise ValueError(f"`joints` must be [H, 7] = {(count, 7)} (one pose per hop) or [7]; got {tuple(joints.shape)}.")
    hops = jnp.moveaxis(jnp.asarray(audio, jnp.float32).reshape(audio.shape[0], count, size), 1, 0)  # [H, C, hop]
    if masks is not None:
        masks = jnp.moveaxis(jnp.asarray(masks, jnp.float32), -1, 0)  # [H, C, F]
    return _scan(config, params, state, hops, joints, masks)
