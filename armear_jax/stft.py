"""Short-time Fourier transform ``[C, N] <-> [C, F, T]`` with perfect reconstruction.

Defaults follow the conventions: 16 kHz, ``n_fft = 512`` (F = 257 bins), hop 128, periodic
sqrt-Hann analysis and synthesis windows. Frames are centred like `scipy.signal.stft`
(``boundary='zeros'``, ``padded=True``): frame ``t`` is centred on sample ``t * hop``.
The transform is unscaled (``X = rfft(window * frame)``), i.e. `scipy.signal.stft` times
``sum(window)``. Synthesis is the least-squares weighted overlap-add (as `scipy.signal.istft`),
so ``istft(stft(x)) == x`` for any window whose squared overlap-add never vanishes.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import _checks

__all__ = ["StftConfig", "sqrt_hann", "stft", "istft", "num_frames", "bin_frequencies"]

SAMPLE_RATE = 16_000
N_FFT = 512
HOP = 128


@dataclasses.dataclass(frozen=True, eq=False)
class StftConfig:
    """Static STFT settings (hashable, so they can be jit-static): ``n_fft``, ``hop``, ``window``.

    `window` is a name (``"sqrt_hann"``, ``"hann"``) or a 1-D array of length ``n_fft``; it is stored as a
    read-only float array ``[n_fft]``. Two configs are equal when their sizes and window values are.
    """

    n_fft: int = N_FFT
    hop: int = HOP
    window: str | np.ndarray = "sqrt_hann"

    def __post_init__(self):
        n_fft, hop = self.n_fft, self.hop
        if n_fft <= 0 or hop <= 0 or hop > n_fft:
            raise ValueError(f"need 0 < hop <= n_fft; got n_fft={n_fft}, hop={hop}.")
        window = _make_window(self.window, int(n_fft))
        window.setflags(write=False)
        overlap = _overlap_add_power(window, int(hop))
        if overlap.min() <= 1e-8 * overlap.max():
            raise ValueError(
                f"window and hop={hop} do not overlap-add to a positive sum; perfect reconstruction is impossible."
            )
        object.__setattr__(self, "n_fft", int(n_fft))
        object.__setattr__(self, "hop", int(hop))
        object.__setattr__(self, "window", window)

    @property
    def num_bins(self) -> int:
        return self.n_fft // 2 + 1

    def _key(self):
        return self.n_fft, self.hop, self.window.tobytes()

    def __hash__(self):
        return hash(self._key())

    def __eq__(self, other):
        return isinstance(other, StftConfig) and self._key() == other._key()

    def __repr__(self):
        return f"StftConfig(n_fft={self.n_fft}, hop={self.hop})"


def sqrt_hann(n_fft: int = N_FFT) -> np.ndarray:
    """Periodic sqrt-Hann window ``[n_fft]`` (scipy's ``get_window('hann', n) ** 0.5``)."""
    n = np.arange(n_fft)
    return np.sqrt(0.5 - 0.5 * np.cos(2.0 * np.pi * n / n_fft))


def _make_window(window, n_fft: int) -> np.ndarray:
    if isinstance(window, str):
        if window == "sqrt_hann":
            return sqrt_hann(n_fft)
        if window == "hann":
            return sqrt_hann(n_fft) ** 2
        raise ValueError(f"unknown window {window!r}; expected 'sqrt_hann', 'hann' or an array.")
    window = np.array(window, dtype=np.float64)  # a copy: it is made read-only
    if window.shape != (n_fft,):
        raise ValueError(f"window must have shape ({n_fft},); got {window.shape}.")
    return window


def _overlap_add_power(window: np.ndarray, hop: int) -> np.ndarray:
    """Sum of ``window**2`` over all frames covering each of `hop` phases: ``[hop]``."""
    padded = np.zeros(-(-len(window) // hop) * hop)
    padded[: len(window)] = window**2
    return padded.reshape(-1, hop).sum(axis=0)


DEFAULT = StftConfig()


def num_frames(num_samples: int, config: StftConfig = DEFAULT) -> int:
    """Number of STFT frames T for a signal of `num_samples` samples (as `scipy.signal.stft`).

    >>> num_frames(16000), num_frames(4000, StftConfig(n_fft=256, hop=64))
    (126, 64)
    """
    extended = num_samples + 2 * (config.n_fft // 2)
    extra = (-(extended - config.n_fft) % config.hop) % config.n_fft
    return (extended + extra - config.n_fft) // config.hop + 1


def bin_frequencies(sample_rate: float = SAMPLE_RATE, config: StftConfig = DEFAULT) -> np.ndarray:
    """Centre frequency of each bin in Hz: ``[F]``.

    >>> freqs = bin_frequencies()
    >>> freqs.shape, float(freqs[1]), float(freqs[-1])
    ((257,), 31.25, 8000.0)
    """
    return np.fft.rfftfreq(config.n_fft, d=1.0 / sample_rate)


def _frame_indices(num_samples: int, config: StftConfig) -> np.ndarray:
    t = num_frames(num_samples, config)
    return np.arange(t)[:, None] * config.hop + np.arange(config.n_fft)[None, :]


@functools.partial(jax.jit, static_argnames=("config",))
def _stft(signal: jax.Array, config: StftConfig) -> jax.Array:
    n = signal.shape[-1]
    idx = _frame_indices(n, config)
    half = config.n_fft // 2
    total = idx[-1, -1] + 1
    padded = jnp.pad(signal, ((0, 0), (half, total - n - half)))
    if config.n_fft % config.hop == 0:  # frames from hop-sized blocks: slices, no gather
        overlap, t = config.n_fft // config.hop, idx.shape[0]
        blocks = padded.reshape(padded.shape[0], -1, config.hop)  # [C, T + overlap - 1, hop]
        frames = jnp.concatenate([blocks[:, k : k + t] for k in range(overlap)], axis=-1)
    else:
        frames = padded[:, idx]
    frames = frames * jnp.asarray(config.window, dtype=signal.dtype)[None, None, :]  # [C, T, n_fft]
    return jnp.swapaxes(jnp.fft.rfft(frames, axis=-1), -1, -2)  # [C, F, T]


def stft(signal: jax.Array, config: StftConfig = DEFAULT) -> jax.Array:
    """STFT of a multichannel signal.

    Args:
      signal: ``[C, N]`` real samples (float32 or float64), finite.
      config: static `StftConfig` (default n_fft 512, hop 128, sqrt-Hann).

    Returns:
      ``[C, F, T]`` complex STFT with ``F = n_fft // 2 + 1`` and ``T = num_frames(N)``.

    Raises:
      ValueError: `signal` is not ``[C, N]`` real, or holds NaN/Inf.

    >>> import jax.numpy as jnp, numpy as np
    >>> x = jnp.asarray(np.random.default_rng(0).standard_normal((16, 16000)), jnp.float32)  # 1 s, 16 mics
    >>> spec = stft(x)
    >>> spec.shape
    (16, 257, 126)
    >>> spec.shape[1:] == (DEFAULT.num_bins, num_frames(16000))
    True
    """
    _checks.check_rank(signal, 2, "signal", "[C, N] (channels, samples)")
    _checks.check_floating(signal, "signal")
    signal = _checks.check_finite(signal, "signal")
    return _stft(signal, config)


@functools.partial(jax.jit, static_argnames=("config", "length"))
def _istft(spec: jax.Array, config: StftConfig, length: int) -> jax.Array:
    frames = jnp.fft.irfft(jnp.swapaxes(spec, -1, -2), n=config.n_fft, axis=-1)  # [C, T, n_fft]
    frames = frames * jnp.asarray(config.window, dtype=frames.dtype)[None, None, :]
    t = spec.shape[-1]
    total = (t - 1) * config.hop + config.n_fft
    idx = np.arange(t)[:, None] * config.hop + np.arange(config.n_fft)[None, :]
    norm = np.zeros(total)
    np.add.at(norm, idx, np.broadcast_to(config.window**2, idx.shape))
    out = jnp.zeros((spec.shape[0], total), frames.dtype).at[:, idx].add(frames)
    half = config.n_fft // 2
    inverse_norm = 1.0 / norm[half : half + length]
    return out[:, half : half + length] * jnp.asarray(inverse_norm, dtype=frames.dtype)[None, :]


def istft(spec: jax.Array, length: int | None = None, config: StftConfig = DEFAULT) -> jax.Array:
    """Inverse STFT by weighted overlap-add.

    Args:
      spec: ``[C, F, T]`` complex STFT made with the same `config`.
      length: output length N (default: ``(T - 1) * hop``, the longest signal with T frames).
      config: static `StftConfig`.

    Returns:
      ``[C, N]`` real signal; ``istft(stft(x), N) == x`` to rounding.

    Raises:
      ValueError: `spec` is not ``[C, F, T]`` complex with ``F = n_fft // 2 + 1``.

    >>> import jax.numpy as jnp, numpy as np
    >>> x = jnp.asarray(np.random.default_rng(0).standard_normal((2, 4000)), jnp.float32)
    >>> y = istft(stft(x), length=4000)
    >>> y.shape
    (2, 4000)
    >>> round(float(jnp.max(jnp.abs(y - x))), 4)  # perfect reconstruction
    0.0
    """
    _checks.check_rank(spec, 3, "spec", "[C, F, T]")
    _checks.check_complex(spec, "spec")
    _checks.check_axis(spec, 1, config.num_bins, "spec", "[C, F, T]", f"n_fft={config.n_fft}")
    max_length = (spec.shape[-1] - 1) * config.hop
    length = max_length if length is None else int(length)
    if not 0 < length <= max_length:
        raise ValueError(f"`length` must be in 1..{max_length} for {spec.shape[-1]} frames; got {length}.")
    return _istft(spec, config, length)
