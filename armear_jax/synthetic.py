"""Free-field synthetic scenes for tests, demos and benchmarks.

Exact band-limited fractional delays (FFT over a zero-padded buffer), plane waves and point
sources with 1/r spreading, a deterministic speech-like test signal, and a fixed 16-mic
example geometry. The room simulator (image sources, reverberation) builds on the same delay.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import _checks
from armear_jax.numerics import safe_norm
from armear_jax.stft import SAMPLE_RATE
from armear_jax.steering import SPEED_OF_SOUND

__all__ = [
    "fractional_delay",
    "plane_wave",
    "point_source",
    "speech_like",
    "example_array",
    "example_scms",
    "example_recording",
    "SUBARRAYS",
]

SUBARRAYS = {"A": slice(0, 4), "B": slice(4, 8), "C": slice(8, 12), "D": slice(12, 16)}


def fractional_delay(signal: jax.Array, delays_s: jax.Array, sample_rate: float = SAMPLE_RATE) -> jax.Array:
    """Delay one signal ``[N]`` by ``[C]`` non-negative delays in seconds: ``[C, N]``.

    Band-limited (ideal sinc) interpolation through an FFT over ``2N`` samples; content
    delayed past the end is cut. Differentiable in `delays_s`.
    """
    _checks.check_rank(signal, 1, "signal", "[N]")
    _checks.check_rank(delays_s, 1, "delays_s", "[C]")
    n = signal.shape[0]
    spectrum = jnp.fft.rfft(signal, n=2 * n)
    freqs = jnp.asarray(np.fft.rfftfreq(2 * n, d=1.0 / sample_rate), signal.dtype)
    phase = -2.0 * jnp.pi * delays_s.astype(signal.dtype)[:, None] * freqs[None, :]
    shifted = spectrum[None, :] * jax.lax.complex(jnp.cos(phase), jnp.sin(phase))
    return jnp.fft.irfft(shifted, n=2 * n, axis=-1)[:, :n]


def plane_wave(
    signal: jax.Array,
    mic_positions: jax.Array,
    direction: jax.Array,
    sample_rate: float = SAMPLE_RATE,
    speed_of_sound: float = SPEED_OF_SOUND,
) -> jax.Array:
    """Far-field image ``[C, N]`` of `signal` ``[N]`` arriving from unit `direction` ``[3]``.

    Mic c lags the earliest mic by ``(max_k r_k·θ - r_c·θ) / c``.
    """
    advance = mic_positions @ direction / speed_of_sound
    return fractional_delay(signal, jnp.max(advance) - advance, sample_rate)


def point_source(
    signal: jax.Array,
    mic_positions: jax.Array,
    source_position: jax.Array,
    sample_rate: float = SAMPLE_RATE,
    speed_of_sound: float = SPEED_OF_SOUND,
) -> jax.Array:
    """Free-field image ``[C, N]`` of a point source at ``[3]``: delay ``r/c`` and gain ``1/r`` (r in m)."""
    distance = safe_norm(mic_positions - source_position[None, :], axis=-1)
    if not isinstance(distance, jax.core.Tracer) and float(jnp.min(distance)) < 1e-3:
        raise ValueError("`source_position` coincides with a microphone (closer than 1 mm).")
    return fractional_delay(signal, distance / speed_of_sound, sample_rate) / distance[:, None]


def speech_like(key: jax.Array, num_samples: int, sample_rate: float = SAMPLE_RATE) -> jax.Array:
    """Deterministic speech-like test signal ``[N]``, unit RMS.

    A voiced source (harmonics of a gliding 100–220 Hz f0 with a -6 dB/octave tilt) gated
    into 3–6 Hz syllables with pauses, plus a little fricative noise. Not speech, but sparse in
    time and frequency like speech, which is what masks and whitening need.
    """
    k_f0, k_gate, k_noise, k_phase = jax.random.split(key, 4)
    dt = jnp.float32
    t = jnp.arange(num_samples, dtype=dt) / sample_rate
    f0 = 160.0 + 60.0 * jnp.sin(2 * jnp.pi * 0.7 * t + jax.random.uniform(k_f0, (), dt, maxval=6.28))
    phase0 = 2 * jnp.pi * jnp.cumsum(f0) / sample_rate
    harmonics = jnp.arange(1, 31, dtype=dt)
    offsets = jax.random.uniform(k_phase, (30,), dt, maxval=2 * jnp.pi)
    amplitudes = harmonics**-1.0
    alive = ((harmonics[None, :] * f0[:, None]) < 0.45 * sample_rate).astype(dt)
    voiced = jnp.sum(alive * amplitudes[None, :] * jnp.sin(harmonics[None, :] * phase0[:, None] + offsets[None, :]), -1)
    syllable_rate = 3.0 + 3.0 * jax.random.uniform(k_gate, (), dt)
    gate = jnp.clip(jnp.sin(2 * jnp.pi * syllable_rate * t) * 1.5 - 0.3, 0.0, 1.0)
    pause = (jnp.sin(2 * jnp.pi * 0.45 * t) > -0.5).astype(dt)
    fricative = 0.05 * jax.random.normal(k_noise, (num_samples,), dt) * (gate < 0.2).astype(dt) * pause
    out = voiced * gate * pause + fricative
    return (out / jnp.sqrt(jnp.mean(out**2))).astype(jnp.float32)


def _square(center, normal, side=0.05) -> np.ndarray:
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    helper = np.array([0.0, 0.0, 1.0]) if abs(normal[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    corners = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
    return np.array([np.asarray(center) + 0.5 * side * (a * e1 + b * e2) for a, b in corners])


def example_array(dtype=jnp.float32) -> jax.Array:
    """A fixed 16-mic geometry ``[16, 3]`` in metres, shaped like the arm array near Home.

    Four 5 cm squares: A flat on the base (z = 0.16 m), B upright on the shoulder,
    C on the forearm and D around the end effector (0.46, 0, 0.43) facing +x. For demos and
    tests that need no arm; `armear_jax` arm kinematics give the real positions for any pose.
    """
    groups = [
        _square([0.0, 0.0, 0.16], [0, 0, 1]),
        _square([0.0, 0.07, 0.30], [0, 1, 0]),
        _square([0.10, 0.0, 0.78], [1, 0, 0.3]),
        _square([0.46, 0.0, 0.43], [1, 0, 0]),
    ]
    return jnp.asarray(np.concatenate(groups), dtype)


def example_scms(num_bins: int = 257, num_mics: int = 4, snapshots: int = 8, seed: int = 0):
    """A rank-1 speech SCM and a full-rank noise SCM for examples: ``(d [F, C], phi_xx [F, C, C], phi_bb [F, C, C])``.

    ``d`` has unit-modulus entries of random phase; ``phi_xx = d d^H``; ``phi_bb`` is the sample SCM of
    `snapshots` complex Gaussian snapshots (full rank when ``snapshots >= C``). Complex128 NumPy draws, jnp out.
    """
    rng = np.random.default_rng(seed)
    d = np.exp(1j * rng.uniform(-np.pi, np.pi, (num_bins, num_mics)))
    b = rng.standard_normal((num_bins, num_mics, snapshots)) + 1j * rng.standard_normal((num_bins, num_mics, snapshots))
    phi_xx = np.einsum("fc,fd->fcd", d, np.conj(d))
    phi_bb = b @ np.conj(np.swapaxes(b, 1, 2)) / snapshots
    return jnp.asarray(d), jnp.asarray(phi_xx), jnp.asarray(phi_bb)


def example_recording(num_samples: int = 4000, azimuths: int = 36, source: int = 9, seed: int = 0):
    """White noise from one ring direction at `example_array`, for examples: ``(mics [16, 3], ring [G, 3],
    stft [16, F, T])`` with ``G = azimuths`` directions 360/G degrees apart and the source at ``ring[source]``."""
    from armear_jax.grids import azimuth_ring
    from armear_jax.stft import stft

    mics, ring = example_array(), azimuth_ring(azimuths)
    talker = jnp.asarray(np.random.default_rng(seed).standard_normal(num_samples), jnp.float32)
    return mics, ring, stft(plane_wave(talker, mics, ring[source]))
