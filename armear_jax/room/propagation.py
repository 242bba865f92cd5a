"""Sound propagation in a shoebox: acoustic transfer functions, room impulse responses, late tail.

Every image source i reaches mic c after ``τ = r / c_sound`` with amplitude
``g_b(c, i) / r``: the product of wall reflection amplitudes, the source's and the mic's
directivity gains, and optional body shadowing, per octave band b (one band when nothing
depends on frequency). Amplitudes use ``1 / r`` (no 4π), as `synthetic.point_source` and
pyroomacoustics. Bands are joined by a power-complementary partition over log frequency that
sums to one, so the transfer function at any frequency is the DFT of the impulse response.

Shapes: mics ``[C, 3]``, images ``[I, 3]``, bands ``[B]``, frequencies ``[F]``; transfer
functions ``[F, C]``; impulse responses ``[C, L]``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import _checks
from armear_jax.numerics import safe_norm, segment_distance
from armear_jax.room.directivity import OMNI, Directivity
from armear_jax.room.fields import diffuse_noise
from armear_jax.room.shoebox import (
    OCTAVE_BANDS,
    Room,
    check_inside,
    complete_radius,
    fibonacci_sphere,
    image_indices,
    image_mirrors,
    image_positions,
    image_reflection_gains,
)
from armear_jax.stft import SAMPLE_RATE
from armear_jax.steering import SPEED_OF_SOUND

__all__ = [
    "Shadowing",
    "Paths",
    "image_paths",
    "band_partition",
    "transfer_function",
    "room_impulse_response",
    "tail_energy",
    "convolve",
    "KERNEL_HALF_WIDTH",
]

KERNEL_HALF_WIDTH = 32  # taps each side of the Hann-windowed sinc fractional delay
_TAPER_WIDTH = 0.25  # m: images fade out, and the tail fades in, over this distance
_DIRECTIONS = 512  # quasi-uniform directions for the tail's mean decay


class Shadowing(NamedTuple):
    """Capsules that shadow sound paths (e.g. the arm's links from `arm.forward_kinematics`).

    A path whose straight line passes inside a capsule (radius r) is attenuated smoothly, by
    ``floor + (1 - floor) / (1 + (k r)^2)`` at full depth: long waves diffract around a link,
    short ones are blocked. Only the last leg of a reflected path (where it crosses the real
    room) is tested; a mic's own link is shrunk to pass just under the mic.
    """

    start: jax.Array  # [K, 3]
    end: jax.Array  # [K, 3]
    radius: jax.Array  # [K]
    floor: float = 0.1  # amplitude at high frequency, full depth (-20 dB)
    width: float = 0.005  # m: the smooth edge of the shadow


class Paths(NamedTuple):
    """Image-source paths to each mic: distances ``[C, I]`` (m), gains ``[B, C, I]``, bands ``[B]`` (Hz)."""

    distance: jax.Array
    gain: jax.Array
    bands: tuple[float, ...]


def _bands(room: Room, source_pattern: Directivity, mic_pattern: Directivity, shadowing) -> tuple[float, ...]:
    if room.bands:
        return room.bands
    if source_pattern.frequency_dependent or mic_pattern.frequency_dependent or shadowing is not None:
        return OCTAVE_BANDS
    return ()


def _shadow_gain(shadowing: Shadowing, mics, images, band_freqs):
    """Amplitude ``[B, C, I]`` left after the capsules shadow each mic-image line."""
    own = segment_distance(mics[:, None, :], mics[:, None, :], shadowing.start[None], shadowing.end[None])  # [C, K]
    radius = jnp.minimum(shadowing.radius[None, :], own - 0.002)  # [C, K]
    d = segment_distance(mics[:, None, None, :], images[None, :, None, :],
                         shadowing.start[None, None], shadowing.end[None, None])  # [C, I, K]
    depth = jax.nn.sigmoid((radius[:, None, :] - d) / shadowing.width)  # [C, I, K]
    k_r = 2.0 * jnp.pi * band_freqs[:, None] / SPEED_OF_SOUND * shadowing.radius[None, :]  # [B, K]
    blocked = shadowing.floor + (1.0 - shadowing.floor) / (1.0 + k_r**2)  # [B, K]
    loss = 1.0 - depth[None] * (1.0 - blocked[:, None, None, :])  # [B, C, I, K]
    return jnp.prod(loss, axis=-1)


def image_paths(room: Room, source: jax.Array, mics: jax.Array, order: int,
                source_pattern: Directivity = OMNI, source_axis: jax.Array | None = None,
                mic_pattern: Directivity = OMNI, mic_axes: jax.Array | None = None,
                shadowing: Shadowing | None = None) -> Paths:
    """Distances and per-band gains of every image of `source` ``[3]`` up to `order` at `mics` ``[C, 3]``.

    `source_axis` ``[3]`` and `mic_axes` ``[C, 3]`` are the patterns' unit on-axis directions
    (needed unless the pattern is omni).
    """
    _checks.check_rank(mics, 2, "mics", "[C, 3]")
    _checks.check_axis(mics, 1, 3, "mics", "[C, 3]", "x, y, z")
    _checks.check_rank(source, 1, "source", "[3]")
    check_inside(room, mics, "mics")
    check_inside(room, source[None], "source", "[3]")
    if not isinstance(mics, jax.core.Tracer) and not isinstance(source, jax.core.Tracer):
        gap = np.linalg.norm(np.asarray(mics, float) - np.asarray(source, float)[None], axis=1)
        if gap.min() < 0.01:
            raise ValueError(f"`source` is {gap.min() * 100:.2f} cm from mic {int(gap.argmin())} (0-based); "
                             "a source must be at least 1 cm from every mic.")
    for pattern, axis, name in ((source_pattern, source_axis, "source_axis"), (mic_pattern, mic_axes, "mic_axes")):
        if pattern.kind != "omni" and axis is None:
            raise ValueError(f"A {pattern.kind} pattern needs `{name}` (its on-axis unit direction).")
    indices = image_indices(order)
    images = image_positions(room, source, indices)  # [I, 3]
    offsets = images[None, :, :] - mics[:, None, :]  # [C, I, 3] mic -> image
    distance = safe_norm(offsets, axis=-1)  # [C, I]
    arrival = offsets / distance[..., None]  # unit, from the mic toward where the sound comes from
    bands = _bands(room, source_pattern, mic_pattern, shadowing)
    band_freqs = jnp.asarray(bands if bands else (1000.0,), mics.dtype)
    gain = image_reflection_gains(room, indices)[:, None, :]  # [B or 1, 1, I]
    if source_pattern.kind != "omni":
        departure = -arrival * jnp.asarray(image_mirrors(indices), mics.dtype)[None]  # unfolded at the source
        gain = gain * source_pattern.gain(jnp.einsum("cix,x->ci", departure, source_axis), band_freqs)
    if mic_pattern.kind != "omni":
        gain = gain * mic_pattern.gain(jnp.einsum("cix,cx->ci", arrival, mic_axes), band_freqs)
    if shadowing is not None:
        gain = gain * _shadow_gain(shadowing, mics, images, band_freqs)
    gain = jnp.broadcast_to(gain, (band_freqs.shape[0],) + distance.shape)
    return Paths(distance, gain, bands)


def band_partition(freqs: jax.Array, bands: tuple[float, ...]) -> jax.Array:
    """Weights ``[B, F]`` that split frequencies ``[F]`` (Hz) among `bands`; columns sum to 1.

    Between neighbouring centres the weights cross over as cos² / sin² of the position in
    log frequency; below the first centre and above the last one band takes all.
    """
    if len(bands) <= 1:
        return jnp.ones((1,) + freqs.shape, freqs.dtype)
    log_f = jnp.log2(jnp.maximum(freqs, bands[0]))
    log_c = jnp.log2(jnp.asarray(bands, freqs.dtype))
    pos = jnp.clip(jnp.interp(log_f, log_c, jnp.arange(len(bands), dtype=freqs.dtype)), 0, len(bands) - 1)
    lower = jnp.floor(pos)
    frac = pos - lower
    index = jnp.arange(len(bands), dtype=freqs.dtype)[:, None]
    low_w = jnp.where(index == lower[None, :], jnp.cos(0.5 * jnp.pi * frac)[None, :] ** 2, 0.0)
    high_w = jnp.where(index == lower[None, :] + 1.0, jnp.sin(0.5 * jnp.pi * frac)[None, :] ** 2, 0.0)
    return low_w + high_w


def transfer_function(room: Room, source: jax.Array, mics: jax.Array, freqs: jax.Array, order: int = 6,
                      speed_of_sound: float = SPEED_OF_SOUND, **patterns) -> jax.Array:
    """Acoustic transfer functions ``[F, C]`` from `source` ``[3]`` to `mics` ``[C, 3]`` at `freqs` ``[F]`` Hz.

    ``H(f, c) = Σ_i g(f, c, i) / r_ci · exp(-j 2π f r_ci / c)`` over the images up to `order`
    (no stochastic tail); differentiable in the positions, the room and the absorption.
    `patterns` are `image_paths`' directivity and shadowing arguments. Memory ``F · C · I``.
    """
    paths = image_paths(room, source, mics, order, **patterns)
    weights = band_partition(freqs, paths.bands)  # [B, F]
    amplitude = jnp.einsum("bf,bci->fci", weights, paths.gain) / paths.distance[None]
    phase = (-2.0 * jnp.pi / speed_of_sound) * freqs[:, None, None] * paths.distance[None]  # [F, C, I]
    real = jnp.sum(amplitude * jnp.cos(phase), axis=-1)
    imag = jnp.sum(amplitude * jnp.sin(phase), axis=-1)
    return jax.lax.complex(real, imag)


def _place_impulses(delay_samples: jax.Array, amplitude: jax.Array, length: int) -> jax.Array:
    """Sum of band-limited impulses: ``[C, L]`` from delays and amplitudes ``[..., C, I]``.

    Each impulse is a Hann-windowed sinc centred on its fractional delay, continuous in the
    delay (so gradients flow through positions); taps past either end are dropped.
    """
    h = KERNEL_HALF_WIDTH
    taps = jnp.arange(-h + 1, h + 1, dtype=delay_samples.dtype)  # [K]
    base = jnp.floor(jax.lax.stop_gradient(delay_samples))
    offset = base[..., None] + taps[None, None, :] - delay_samples[..., None]  # [C, I, K] tap time minus delay
    window = 0.5 * (1.0 + jnp.cos(jnp.pi * offset / h))
    values = amplitude[..., None] * window * jnp.sinc(offset)
    index = (base[..., None] + taps[None, None, :]).astype(jnp.int32)
    channel = jnp.broadcast_to(jnp.arange(index.shape[-3])[:, None, None], index.shape)
    out = jnp.zeros((index.shape[-3], length), amplitude.dtype)
    return out.at[channel.reshape(-1), index.reshape(-1)].add(values.reshape(-1), mode="drop")


def _combine_bands(per_band: jax.Array, bands: tuple[float, ...], sample_rate: float) -> jax.Array:
    """Filter band RIRs ``[B, C, L]`` by `band_partition` (zero phase, no wrap) and sum: ``[C, L]``."""
    if per_band.shape[0] == 1:
        return per_band[0]
    length = per_band.shape[-1]
    freqs = jnp.asarray(np.fft.rfftfreq(2 * length, 1.0 / sample_rate), per_band.dtype)
    weights = band_partition(freqs, bands)  # [B, F]
    spectrum = jnp.fft.rfft(per_band, n=2 * length, axis=-1)
    joined = jnp.einsum("bf,bcf->cf", weights.astype(spectrum.dtype), spectrum)
    return jnp.fft.irfft(joined, n=2 * length, axis=-1)[:, :length]


def tail_energy(room: Room, times: jax.Array, bands: tuple[float, ...], source_pattern: Directivity = OMNI,
                mic_pattern: Directivity = OMNI, sample_rate: float = SAMPLE_RATE,
                speed_of_sound: float = SPEED_OF_SOUND) -> jax.Array:
    """Expected energy per sample ``[B, T]`` of the image-source response at `times` ``[T]`` (s).

    Image density ``4π c³ t² / V`` per second times amplitude² ``1 / (c t)²`` gives
    ``4π c / (V fs)`` per sample; a ray along u hits the walls of axis a ``c t |u_a| / L_a``
    times, shared between its two walls, so the reflection loss is averaged over directions:
    ``E[Π_a (β_a- β_a+)^(c t |u_a| / L_a)]``. Directivities scale it by their mean square.
    """
    alpha = room.absorption if room.absorption.ndim == 2 else room.absorption[:, None]
    log_pair = 0.5 * (jnp.log1p(-alpha[0::2]) + jnp.log1p(-alpha[1::2]))  # [3, B] ln(β- β+)
    u = jnp.asarray(np.abs(fibonacci_sphere(_DIRECTIONS)), times.dtype)  # [U, 3]
    rate = jnp.einsum("ua,ab->ub", u / room.size[None, :], log_pair)  # [U, B] per metre
    decay = jnp.mean(jnp.exp(rate[:, :, None] * (speed_of_sound * times)[None, None, :]), axis=0)  # [B, T]
    band_freqs = jnp.asarray(bands if bands else (1000.0,), times.dtype)
    directivity = source_pattern.mean_square(band_freqs) * mic_pattern.mean_square(band_freqs)  # [B]
    scale = 4.0 * jnp.pi * speed_of_sound / (room.volume * sample_rate)
    if decay.shape[0] != directivity.shape[0]:
        decay = jnp.broadcast_to(decay, directivity.shape + decay.shape[1:])
    return scale * directivity[:, None] * decay


def room_impulse_response(room: Room, source: jax.Array, mics: jax.Array, length: int, order: int = 6, *,
                          tail: bool = False, key: jax.Array | None = None, sample_rate: float = SAMPLE_RATE,
                          speed_of_sound: float = SPEED_OF_SOUND, **patterns) -> jax.Array:
    """Room impulse responses ``[C, L]`` from `source` ``[3]`` to `mics` ``[C, 3]``; sample 0 is emission.

    Images up to `order` as band-limited impulses. With ``tail=True`` (needs a PRNG `key`) the
    images fade out beyond the radius where the model of that order is complete and a
    stochastic tail fades in: diffuse (sinc-coherent across mics), with the expected energy
    and decay of the missing images (`tail_energy`), so RT60s of 0.3-1 s need only a low order.
    `patterns` are `image_paths`' directivity and shadowing arguments.
    """
    if tail and key is None:
        raise ValueError("`tail=True` needs a PRNG `key` for the stochastic late reverberation.")
    paths = image_paths(room, source, mics, order, **patterns)
    amplitude = paths.gain / paths.distance[None]  # [B, C, I]
    delay = paths.distance * (sample_rate / speed_of_sound)  # [C, I]
    if tail:
        radius = complete_radius(room, order) - 2.0 * _TAPER_WIDTH
        amplitude = amplitude * jax.nn.sigmoid((radius - paths.distance) / (0.25 * _TAPER_WIDTH))[None]
    per_band = jax.vmap(lambda a: _place_impulses(delay, a, length))(amplitude)  # [B, C, L]
    if tail:
        times = jnp.arange(length, dtype=mics.dtype) / sample_rate
        energy = tail_energy(room, times, paths.bands, patterns.get("source_pattern", OMNI),
                             patterns.get("mic_pattern", OMNI), sample_rate, speed_of_sound)  # [B, L]
        fade_in = jax.nn.sigmoid((speed_of_sound * times - radius) / (0.25 * _TAPER_WIDTH))
        envelope = jnp.sqrt(energy) * fade_in[None, :]
        # One realisation shared by the bands, so the band partition (summing to 1) keeps its energy.
        noise = diffuse_noise(key, jax.lax.stop_gradient(mics), length, sample_rate, speed_of_sound)  # [C, L]
        per_band = per_band + envelope[:, None, :] * noise[None]
    return _combine_bands(per_band, paths.bands, sample_rate)


def convolve(signal: jax.Array, rirs: jax.Array) -> jax.Array:
    """Image ``[C, N]`` of a dry `signal` ``[N]`` through `rirs` ``[C, L]`` (FFT convolution, cut to N)."""
    _checks.check_rank(signal, 1, "signal", "[N]")
    _checks.check_rank(rirs, 2, "rirs", "[C, L]")
    n, length = signal.shape[0], rirs.shape[-1]
    size = int(2 ** np.ceil(np.log2(n + length - 1)))
    spectrum = jnp.fft.rfft(signal, n=size)[None, :] * jnp.fft.rfft(rirs, n=size, axis=-1)
    return jnp.fft.irfft(spectrum, n=size, axis=-1)[:, :n]
