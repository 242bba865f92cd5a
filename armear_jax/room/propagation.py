"""Sound propagation in a shoebox: acoustic transfer functions, room impulse responses, late tail.

Over 350 lines because the transfer function and the impulse response are one model in two domains, built from
the same image paths, bands, high-pass and scattering correction so that one is the DFT of the other; splitting
would part the two halves of that identity.

Every image source i reaches mic c after ``τ = r / c_sound`` with amplitude
``g_b(c, i) / r``: the product of wall reflection amplitudes, the source's and the mic's
directivity gains, per octave band b (one band when nothing depends on frequency). With
`scattering` (`room.Scatterers`, the arm's links), the direct path and the early images are
multiplied by the links' frequency-dependent scattering factor (`room.scattering`). Amplitudes use
``1 / r`` (no 4π), as `synthetic.point_source` and pyroomacoustics. Bands are joined by a power-complementary partition over log frequency that
sums to one, so the transfer function at any frequency is the DFT of the impulse response.

Shapes: mics ``[C, 3]``, images ``[I, 3]``, bands ``[B]``, frequencies ``[F]``; transfer
functions ``[F, C]``; impulse responses ``[C, L]``.

Both are high-passed (`HIGHPASS_HZ`), as in Allen and Berkley's image method and pyroomacoustics: the
summed images give an impulse response a large, unphysical gain near DC. Left in, with low-frequency
noise it put 40-70 % of a mic's energy in the 0-31 Hz STFT bin, and there the float32 MVDR's SI-SDR
moved by up to 7 dB under a -120 dB perturbation of the input.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import _checks
from armear_jax.numerics import safe_norm, segment_distance
from armear_jax.room.directivity import OMNI, Directivity
from armear_jax.room.fields import diffuse_noise
from armear_jax.room.scattering import Scatterers, scattering_factor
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
    "HIGHPASS_HZ",
    "highpass_response",
    "Paths",
    "check_geometry",
    "image_paths",
    "band_partition",
    "transfer_function",
    "room_impulse_response",
    "tail_energy",
    "convolve",
    "KERNEL_HALF_WIDTH",
]

HIGHPASS_HZ = 10.0  # the RIR high-pass: 2nd-order Butterworth at 10 Hz, pyroomacoustics' default (there zero-phase)
KERNEL_HALF_WIDTH = 31  # taps each side of the Hann-windowed sinc fractional delay (63 taps)
_FARROW_DEGREE = 6  # polynomial degree of the Farrow fractional delay
_TAPER_WIDTH = 0.25  # m: images fade out, and the tail fades in, over this distance
_DIRECTIONS = 512  # quasi-uniform directions for the tail's mean decay
_DIRECTION_CHUNKS = 8  # the tail's mean decay sums the directions in this many loop steps
_SCATTERING_GRID = 257  # the RIR evaluates the links' scattering on this grid over [0, fs/2] (31.25 Hz at 16 kHz)


def _scattered_count(scattering: Scatterers, order: int) -> int:
    """How many of the first images (by reflection order) the links scatter."""
    return int(np.sum(np.abs(image_indices(order)).sum(1) <= scattering.order))


def _scattering_correction(paths: Paths, mics: jax.Array, scattering: Scatterers, order: int, freqs,
                           weights: jax.Array, speed_of_sound: float, grid=None) -> jax.Array:
    """``Σ_e a_fce (S_fce - 1) exp(-j 2π f τ_ce)`` ``[F, C]`` over the scattered images e at `freqs` ``[F]``,
    with the band amplitudes spread by `weights` ``[B, F]``. S is evaluated on `grid` (default `freqs`) and
    interpolated linearly to `freqs` (smooth: the scattered wave lags the direct one by a few ms at most)."""
    count = _scattered_count(scattering, order)
    freqs = jnp.asarray(freqs, mics.dtype)
    factor = scattering_factor(scattering, mics, paths.images[:count], freqs if grid is None else grid,
                               speed_of_sound) - 1.0  # [G, C, E]
    if grid is not None:
        grid = jnp.asarray(grid, mics.dtype)
        flat = factor.reshape(factor.shape[0], -1)
        interp = jax.vmap(lambda column: jnp.interp(freqs, grid, column), in_axes=1, out_axes=1)
        factor = jax.lax.complex(interp(flat.real), interp(flat.imag)).reshape(freqs.shape + factor.shape[1:])
    amplitude = jnp.einsum("bf,bce->fce", weights, paths.gain[:, :, :count] / paths.distance[None, :, :count])
    phase = -2.0 * jnp.pi * freqs[:, None, None] * (paths.distance[None, :, :count] / speed_of_sound)
    free = jax.lax.complex(amplitude * jnp.cos(phase), amplitude * jnp.sin(phase))
    return jnp.sum(free * factor, axis=-1)


class Paths(NamedTuple):
    """Image-source paths to each mic: distances ``[C, I]`` (m), gains ``[B, C, I]``, bands ``[B]`` (Hz),
    image positions ``[I, 3]`` (direct path first, then by reflection order)."""

    distance: jax.Array
    gain: jax.Array
    bands: tuple[float, ...]
    images: jax.Array


def _bands(room: Room, source_pattern: Directivity, mic_pattern: Directivity) -> tuple[float, ...]:
    if room.bands:
        return room.bands
    if source_pattern.frequency_dependent or mic_pattern.frequency_dependent:
        return OCTAVE_BANDS
    return ()


def check_geometry(room: Room, source: jax.Array, mics: jax.Array) -> None:
    """Refuse a `source` ``[3]`` or `mics` ``[C, 3]`` of the wrong shape, outside `room`, or a source within
    1 cm of a mic (the value checks only on concrete arrays: call it before `jax.jit`)."""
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


def image_paths(room: Room, source: jax.Array, mics: jax.Array, order: int,
                source_pattern: Directivity = OMNI, source_axis: jax.Array | None = None,
                mic_pattern: Directivity = OMNI, mic_axes: jax.Array | None = None) -> Paths:
    """Distances and per-band gains of every image of `source` ``[3]`` up to `order` at `mics` ``[C, 3]``.

    `source_axis` ``[3]`` and `mic_axes` ``[C, 3]`` are the patterns' unit on-axis directions
    (needed unless the pattern is omni).
    """
    check_geometry(room, source, mics)
    for pattern, axis, name in ((source_pattern, source_axis, "source_axis"), (mic_pattern, mic_axes, "mic_axes")):
        if pattern.kind != "omni" and axis is None:
            raise ValueError(f"A {pattern.kind} pattern needs `{name}` (its on-axis unit direction).")
    indices = image_indices(order)
    images = image_positions(room, source, indices)  # [I, 3]
    offsets = images[None, :, :] - mics[:, None, :]  # [C, I, 3] mic -> image
    distance = safe_norm(offsets, axis=-1)  # [C, I]
    arrival = offsets / distance[..., None]  # unit, from the mic toward where the sound comes from
    bands = _bands(room, source_pattern, mic_pattern)
    band_freqs = jnp.asarray(bands if bands else (1000.0,), mics.dtype)
    gain = image_reflection_gains(room, indices)[:, None, :]  # [B or 1, 1, I]
    if source_pattern.kind != "omni":
        departure = -arrival * jnp.asarray(image_mirrors(indices), mics.dtype)[None]  # unfolded at the source
        gain = gain * source_pattern.gain(jnp.einsum("cix,x->ci", departure, source_axis), band_freqs)
    if mic_pattern.kind != "omni":
        gain = gain * mic_pattern.gain(jnp.einsum("cix,cx->ci", arrival, mic_axes), band_freqs)
    gain = jnp.broadcast_to(gain, (band_freqs.shape[0],) + distance.shape)
    return Paths(distance, gain, bands, images)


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


def highpass_response(freqs, cutoff: float = HIGHPASS_HZ, sample_rate: float = SAMPLE_RATE) -> jax.Array:
    """Complex response ``[F]`` at `freqs` ``[F]`` Hz of the RIR high-pass, the bilinear 2nd-order Butterworth
    high-pass at `cutoff` Hz (scipy's ``butter(2, cutoff, "highpass")``, causal); 1 where `cutoff` is 0.

    ``H = s² / (s² - (t c)² - j√2 t s c)`` with ``s, c = sin, cos(π f / fs)`` and ``t = tan(π cutoff / fs)``:
    the prewarped analog ``(jx)² / ((jx)² + √2 jx + 1)``, written without the cancellation of the filter's
    coefficients near DC."""
    freqs = jnp.asarray(freqs)
    if cutoff <= 0:
        return jax.lax.complex(jnp.ones_like(freqs), jnp.zeros_like(freqs))
    if not 0 < cutoff < sample_rate / 2:
        raise ValueError(f"`cutoff` must be in (0, {sample_rate / 2:g}) Hz, or 0 for none; got {cutoff}.")
    angle = jnp.pi * freqs / sample_rate
    s, tc = jnp.sin(angle), float(np.tan(np.pi * cutoff / sample_rate)) * jnp.cos(angle)
    return jax.lax.complex(s**2, jnp.zeros_like(s)) / jax.lax.complex(s**2 - tc**2, -(2.0**0.5) * s * tc)


def _fast_size(n: int) -> int:
    """The smallest 5-smooth integer >= n (XLA's FFT is several times slower on sizes with large primes)."""
    best = 1 << (n - 1).bit_length()
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            size = p35 * (1 << max(0, (n - 1) // p35).bit_length()) if p35 < n else p35
            best = min(best, size)
            p35 *= 3
        p5 *= 5
    return best


def _uniform_step(freqs) -> float | None:
    """The spacing of a concrete, evenly spaced frequency grid, else None."""
    if isinstance(freqs, jax.core.Tracer) or np.ndim(freqs) != 1 or len(freqs) < 4:
        return None
    f = np.asarray(freqs, np.float64)
    step = np.diff(f)
    return float(step[0]) if step[0] > 0 and np.allclose(step, step[0], rtol=1e-6, atol=1e-9) else None


def _grid_sum(amplitude: jax.Array, delay: jax.Array, start: float, step: float, count: int) -> jax.Array:
    """``Σ_i a_bci exp(-j 2π (start + k step) τ_ci)`` for k < `count`: ``[B, C, count]``, as small GEMMs.

    With ``k = S q + s``, the phase factors split into ``exp(-j 2π (start + s step) τ)`` (S of
    them) and ``exp(-j 2π q S step τ)`` (Q of them), so 2√F exponentials per path replace F and the
    sum over images becomes a matrix product per mic.
    """
    s_count = int(np.ceil(np.sqrt(count)))
    q_count = int(np.ceil(count / s_count))
    s = jnp.asarray(start + step * np.arange(s_count), delay.dtype)
    q = jnp.asarray(step * s_count * np.arange(q_count), delay.dtype)
    inner = -2.0 * jnp.pi * delay[:, None, :] * s[None, :, None]  # [C, S, I]
    outer = -2.0 * jnp.pi * delay[:, None, :] * q[None, :, None]  # [C, Q, I]
    u_re = amplitude[:, :, None, :] * jnp.cos(inner)[None]  # [B, C, S, I]
    u_im = amplitude[:, :, None, :] * jnp.sin(inner)[None]
    v_re, v_im = jnp.cos(outer), jnp.sin(outer)  # [C, Q, I]
    real = jnp.einsum("bcsi,cqi->bcqs", u_re, v_re) - jnp.einsum("bcsi,cqi->bcqs", u_im, v_im)
    imag = jnp.einsum("bcsi,cqi->bcqs", u_re, v_im) + jnp.einsum("bcsi,cqi->bcqs", u_im, v_re)
    shape = amplitude.shape[:2] + (q_count * s_count,)
    return real.reshape(shape)[..., :count], imag.reshape(shape)[..., :count]


def transfer_function(room: Room, source: jax.Array, mics: jax.Array, freqs, order: int = 6,
                      speed_of_sound: float = SPEED_OF_SOUND, highpass_hz: float = HIGHPASS_HZ,
                      sample_rate: float = SAMPLE_RATE, scattering: Scatterers | None = None,
                      **patterns) -> jax.Array:
    """Acoustic transfer functions ``[F, C]`` from `source` ``[3]`` to `mics` ``[C, 3]`` at `freqs` ``[F]`` Hz.

    ``H(f, c) = Σ_i g(f, c, i) / r_ci · exp(-j 2π f r_ci / c)`` over the images up to `order`
    (no stochastic tail), times the RIR high-pass (`highpass_response`; ``highpass_hz=0`` for none);
    differentiable in the positions, the room and the absorption.
    `scattering` multiplies the direct path and early images by the links' scattering (`room.scattering`).
    `patterns` are `image_paths`' directivity arguments. A concrete, evenly
    spaced `freqs` (e.g. the STFT bins) takes a factored path (2√F exponentials per path and
    small GEMMs); any other grid sums directly (memory ``F · C · I``).
    """
    paths = image_paths(room, source, mics, order, **patterns)
    weights = band_partition(jnp.asarray(freqs, mics.dtype), paths.bands)  # [B, F]
    highpass = highpass_response(jnp.asarray(freqs, mics.dtype), highpass_hz, sample_rate)[:, None]  # [F, 1]
    amplitude = paths.gain / paths.distance[None]  # [B, C, I]
    delay = paths.distance / speed_of_sound  # [C, I]
    correction = 0.0 if scattering is None else _scattering_correction(
        paths, mics, scattering, order, freqs, weights, speed_of_sound)
    step = _uniform_step(freqs)
    if step is not None:
        real, imag = _grid_sum(amplitude, delay, float(np.asarray(freqs)[0]), step, len(freqs))  # [B, C, F]
        return highpass * (jax.lax.complex(jnp.einsum("bf,bcf->fc", weights, real),
                                           jnp.einsum("bf,bcf->fc", weights, imag)) + correction)
    freqs = jnp.asarray(freqs, mics.dtype)
    per_frequency = jnp.einsum("bf,bci->fci", weights, amplitude)
    phase = -2.0 * jnp.pi * freqs[:, None, None] * delay[None]  # [F, C, I]
    real = jnp.sum(per_frequency * jnp.cos(phase), axis=-1)
    imag = jnp.sum(per_frequency * jnp.sin(phase), axis=-1)
    return highpass * (jax.lax.complex(real, imag) + correction)


@functools.lru_cache(maxsize=4)
def _farrow_coefficients(half_width: int, degree: int) -> np.ndarray:
    """``[P+1, 2H+1]``: per tap m, the polynomial in δ ∈ [-½, ½] that fits the Hann-windowed sinc
    ``w(m - δ) sinc(m - δ)`` (a Farrow structure; degree 6 fits within 5e-6)."""
    taps = np.arange(-half_width, half_width + 1)
    delta = 0.5 * np.cos(np.linspace(0.0, np.pi, 8 * (degree + 1)))  # Chebyshev-like nodes
    x = taps[None, :] - delta[:, None]
    kernel = 0.5 * (1.0 + np.cos(np.pi * x / (half_width + 1))) * np.sinc(x)
    coefficients, *_ = np.linalg.lstsq(np.vander(delta, degree + 1, increasing=True), kernel, rcond=None)
    return coefficients


def _impulse_spectra(delay_samples: jax.Array, amplitude: jax.Array, length: int, fft_size: int) -> jax.Array:
    """DFTs ``[B, C, fft_size//2+1]`` of band-limited impulses, delays ``[C, I]``, amplitudes ``[B, C, I]``.

    Farrow structure: an impulse at ``n0 + δ`` (n0 the nearest sample) puts ``a δ^p`` at n0 in
    comb p; the combs are filtered by fixed polynomial taps and summed, in the DFT domain. Each
    impulse costs P+1 scatter-adds instead of 2H+1 kernel evaluations, and the result is a
    smooth function of the delay (gradients flow through positions). Samples ``[0, length)`` of
    the inverse DFT are the response (time 0 first); taps outside are cut, none wrap in.
    """
    h, degree = KERNEL_HALF_WIDTH, _FARROW_DEGREE
    comb_length = length + 2 * h
    if fft_size < comb_length:
        raise ValueError(f"`fft_size` {fft_size} must be at least length + {2 * h}.")
    base = jnp.round(jax.lax.stop_gradient(delay_samples))
    frac = delay_samples - base  # [C, I] in [-1/2, 1/2]
    powers = [jnp.ones_like(frac)]
    for _ in range(degree):
        powers.append(powers[-1] * frac)  # products, not pow (exp/log per element)
    powers = jnp.stack(powers)  # [P+1, C, I]
    values = powers[:, None] * amplitude[None]  # [P+1, B, C, I]
    c, bands = delay_samples.shape[0], amplitude.shape[0]
    index = (base + h).astype(jnp.int32)  # comb index: time n0 sits at n0 + H
    valid = (index >= 0) & (index < comb_length)
    flat = jnp.where(valid, index + comb_length * jnp.arange(c, dtype=jnp.int32)[:, None], c * comb_length)
    rows = jnp.moveaxis(values, (2, 3), (0, 1)).reshape(-1, (degree + 1) * bands)  # [C*I, (P+1)*B]
    combs = jnp.zeros((c * comb_length, (degree + 1) * bands), values.dtype)
    combs = combs.at[flat.reshape(-1)].add(rows, mode="drop").reshape(c, comb_length, (degree + 1) * bands)
    combs = jnp.swapaxes(combs, 1, 2).reshape(c, degree + 1, bands, comb_length)  # FFT along the last axis
    # tap m at index (m + H - 2H) mod fft_size, so comb n0 + H and tap m meet at output n0 + m
    taps = np.zeros((degree + 1, fft_size))
    taps[:, : 2 * h + 1] = _farrow_coefficients(h, degree)
    tap_spectra = np.fft.rfft(np.roll(taps, -2 * h, axis=-1), axis=-1)  # [P+1, F]
    comb_spectra = jnp.fft.rfft(combs, n=fft_size, axis=-1)  # [C, P+1, B, F]
    t_re = jnp.asarray(tap_spectra.real, amplitude.dtype)[None, :, None, :]
    t_im = jnp.asarray(tap_spectra.imag, amplitude.dtype)[None, :, None, :]
    c_re, c_im = comb_spectra.real, comb_spectra.imag  # elementwise, not a complex einsum (slow on XLA CPU)
    real = jnp.sum(t_re * c_re - t_im * c_im, axis=1)
    imag = jnp.sum(t_re * c_im + t_im * c_re, axis=1)
    return jnp.swapaxes(jax.lax.complex(real, imag), 0, 1)  # [B, C, F]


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
    distance = speed_of_sound * times  # [T]

    # The mean over directions is accumulated in a loop, not one reduce of exp over [U, B, T]: jitted on CPU,
    # XLA (jax 0.10) fused that reduce (one band) with the broadcast over 2+ mics and the zero-padding of the
    # padded rfft into one YNNPACK fusion, which past 128 KiB per row (T > 16384 in float64, > 32768 in
    # float32) reads the decay of sample t - 16384 (resp. 32768) for sample t: RT60 1 s came out as 0.6 s,
    # eager was right. A loop-carried sum cannot be fused with its consumers (an optimization_barrier is
    # removed before fusion on CPU and did not help); see tests/test_room_jit.py.
    def add_chunk(total, chunk):  # chunk [U / K, B]
        return total + jnp.sum(jnp.exp(chunk[:, :, None] * distance[None, None, :]), axis=0), None

    chunks = rate.reshape(_DIRECTION_CHUNKS, -1, rate.shape[-1])  # [K, U / K, B]
    total, _ = jax.lax.scan(add_chunk, jnp.zeros((rate.shape[-1],) + times.shape, rate.dtype), chunks)
    decay = total / _DIRECTIONS  # [B, T]
    band_freqs = jnp.asarray(bands if bands else (1000.0,), times.dtype)
    directivity = source_pattern.mean_square(band_freqs) * mic_pattern.mean_square(band_freqs)  # [B]
    scale = 4.0 * jnp.pi * speed_of_sound / (room.volume * sample_rate)
    if decay.shape[0] != directivity.shape[0]:
        decay = jnp.broadcast_to(decay, directivity.shape + decay.shape[1:])
    return scale * directivity[:, None] * decay


def room_impulse_response(room: Room, source: jax.Array, mics: jax.Array, length: int, order: int = 6, *,
                          tail: bool = False, key: jax.Array | None = None, sample_rate: float = SAMPLE_RATE,
                          speed_of_sound: float = SPEED_OF_SOUND, highpass_hz: float = HIGHPASS_HZ,
                          scattering: Scatterers | None = None, **patterns) -> jax.Array:
    """Room impulse responses ``[C, L]`` from `source` ``[3]`` to `mics` ``[C, 3]``; sample 0 is emission.

    Images up to `order` as band-limited impulses. With ``tail=True`` (needs a PRNG `key`) the
    images fade out beyond the radius where the model of that order is complete and a
    stochastic tail fades in: diffuse (sinc-coherent across mics), with the expected energy
    and decay of the missing images (`tail_energy`), so RT60s of 0.3-1 s need only a low order.
    The result is high-passed at `highpass_hz` (`highpass_response`; 0 for none). `scattering` multiplies
    the direct path and the early images by the links' scattering (`room.scattering`, evaluated every
    31.25 Hz and interpolated). `patterns` are `image_paths`' directivity arguments.
    """
    if tail and key is None:
        raise ValueError("`tail=True` needs a PRNG `key` for the stochastic late reverberation.")
    paths = image_paths(room, source, mics, order, **patterns)
    amplitude = paths.gain / paths.distance[None]  # [B, C, I]
    delay = paths.distance * (sample_rate / speed_of_sound)  # [C, I]
    if tail:
        radius = complete_radius(room, order) - 2.0 * _TAPER_WIDTH
        amplitude = amplitude * jax.nn.sigmoid((radius - paths.distance) / (0.25 * _TAPER_WIDTH))[None]
    banded = len(paths.bands) > 1
    needed = (2 * length if banded else length) + 2 * KERNEL_HALF_WIDTH  # room for zero-phase band filters
    if highpass_hz > 0:  # ... and for the high-pass's ringing (decays by e^-4 over 1 / highpass_hz seconds)
        needed += int(np.ceil(sample_rate / highpass_hz))
    fft_size = _fast_size(needed)
    spectra = _impulse_spectra(delay, amplitude, length, fft_size)  # [B, C, F]
    if tail:
        times = jnp.arange(length, dtype=mics.dtype) / sample_rate
        energy = tail_energy(room, times, paths.bands, patterns.get("source_pattern", OMNI),
                             patterns.get("mic_pattern", OMNI), sample_rate, speed_of_sound)  # [B, L]
        fade_in = jax.nn.sigmoid((speed_of_sound * times - radius) / (0.25 * _TAPER_WIDTH))
        envelope = jnp.sqrt(energy) * fade_in[None, :]
        # One realisation shared by the bands, so the band partition (summing to 1) keeps its energy.
        noise = diffuse_noise(key, jax.lax.stop_gradient(mics), length, sample_rate, speed_of_sound)  # [C, L]
        spectra = spectra + jnp.fft.rfft(envelope[:, None, :] * noise[None], n=fft_size, axis=-1)
    freqs = jnp.asarray(np.fft.rfftfreq(fft_size, 1.0 / sample_rate), mics.dtype)
    weights = band_partition(freqs, paths.bands)
    if banded:
        spectrum = jnp.einsum("bf,bcf->cf", weights.astype(spectra.dtype), spectra)
    else:
        spectrum = spectra[0]
    if scattering is not None:
        grid = np.linspace(0.0, sample_rate / 2, _SCATTERING_GRID)
        spectrum = spectrum + _scattering_correction(paths, mics, scattering, order, freqs, weights,
                                                     speed_of_sound, grid).T
    spectrum = spectrum * highpass_response(freqs, highpass_hz, sample_rate)[None].astype(spectrum.dtype)
    return jnp.fft.irfft(spectrum, n=fft_size, axis=-1)[:, :length]


def convolve(signal: jax.Array, rirs: jax.Array) -> jax.Array:
    """Image ``[C, N]`` of a dry `signal` ``[N]`` through `rirs` ``[C, L]`` (FFT convolution, cut to N)."""
    _checks.check_rank(signal, 1, "signal", "[N]")
    _checks.check_rank(rirs, 2, "rirs", "[C, L]")
    n, length = signal.shape[0], rirs.shape[-1]
    size = int(2 ** np.ceil(np.log2(n + length - 1)))
    spectrum = jnp.fft.rfft(signal, n=size)[None, :] * jnp.fft.rfft(rirs, n=size, axis=-1)
    return jnp.fft.irfft(spectrum, n=size, axis=-1)[:, :n]
