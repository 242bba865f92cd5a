"""The mask estimator: a BLSTM from log|Y| of one channel to its ideal ratio mask (the paper's DNN).

Input log|Y| ``[B, T, F]`` (F = 257), batch normalisation over frequency, two (B)LSTM layers,
a dense layer to F outputs and a sigmoid, as in the paper (1024 hidden units, after SteerNet).
The 16 channels of one recording go through as one batch (`predict_masks`). LSTM weights are
one flat vector in cuDNN's layout, so the same parameters run on either backend:

- ``"scan"``: pure JAX, the input projections of all frames (and both directions) as one matrix
  product and only the recurrence in `lax.scan`; bf16 matmuls as an option. Runs everywhere.
- ``"cudnn"``: `jax.experimental.rnn.lstm` (cuDNN on NVIDIA GPUs). **Not trusted**: on jax 0.11.2 with
  an H100 (2026-12-15) its masks differ from the scan backend's by up to 0.98 on random input, at 4 and
  at 256 sequences (`studies/gpu_run.sh` prints the comparison), while the scan backend on that GPU
  reproduces this CPU's localisation results to 0.01°. It stays selectable for that comparison only.

``"auto"`` picks the scan on every platform until the cuDNN path agrees with it. The ``causal`` configuration is
unidirectional and streams frame by frame (`stream_init` / `stream_update`), the paper's
future work. Shapes: features and masks ``[B, T, F]``; `predict_masks` takes an STFT ``[C, F, T]``.
"""

from __future__ import annotations

import dataclasses
import json
import warnings
from importlib import resources
from pathlib import Path
from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
from flax import serialization
from jax.experimental import rnn

from armear_jax import _checks
from armear_jax.numerics import abs_sq, safe_abs

__all__ = [
    "MaskNetConfig", "MASK_NET_CONFIGS", "MaskNet", "lstm_layers", "log_magnitude", "predict_masks",
    "normalise_level", "REFERENCE_RMS", "init_mask_net", "save_mask_net", "load_mask_net", "StreamState",
    "stream_init", "stream_update",
]

LOG_FLOOR = 1e-5  # added to |Y| before the log (STFT magnitudes are unscaled: a unit sine gives about 160)
# `predict_masks` scales each recording to this RMS (the centre of the training mixtures' levels, 0.05 ± 10 dB,
# `training.data.mixture`), so the masks do not depend on the card's gain and LOG_FLOOR sits at a fixed level
# below the signal.
REFERENCE_RMS = 0.05


@dataclasses.dataclass(frozen=True)
class MaskNetConfig:
    """Architecture of the mask network (hashable: a static argument under jit)."""

    hidden: int = 256  # LSTM units per direction (the paper: 1024)
    layers: int = 2  # stacked LSTM layers
    bidirectional: bool = True  # False: causal, streams frame by frame
    bins: int = 257  # frequency bins in and out (n_fft 512)
    backend: str = "auto"  # "auto" | "scan" | "cudnn"
    compute_dtype: str = "float32"  # "bfloat16": the scan backend's matmuls in bf16 (f32 accumulation)

    def __post_init__(self):
        if self.backend not in ("auto", "scan", "cudnn"):
            raise ValueError(f"`backend` must be 'auto', 'scan' or 'cudnn'; got {self.backend!r}.")
        if self.compute_dtype not in ("float32", "bfloat16"):
            raise ValueError(f"`compute_dtype` must be 'float32' or 'bfloat16'; got {self.compute_dtype!r}.")

    @property
    def directions(self) -> int:
        return 2 if self.bidirectional else 1


MASK_NET_CONFIGS = {
    "paper": MaskNetConfig(hidden=1024),
    "small": MaskNetConfig(hidden=256),
    "causal": MaskNetConfig(hidden=192, bidirectional=False),
}


def _resolve_backend(config: MaskNetConfig) -> str:
    if config.backend == "cudnn":
        warnings.warn("the cuDNN LSTM backend disagreed with the scan backend on the GPU (masks differ by up to "
                      "0.98; see armear_jax.mask_net); use backend='scan' or 'auto' for results", stacklevel=3)
        return "cudnn"
    return "scan"


def lstm_layers(weights: jax.Array, x: jax.Array, config: MaskNetConfig) -> jax.Array:
    """Stacked (B)LSTM of `config` over `x` ``[B, T, D]`` with cuDNN-layout `weights`: ``[B, T, dirs·H]``.

    Gates i, f, g, o as PyTorch and cuDNN: ``c = f c + i g``, ``h = o tanh(c)``.
    """
    b, t, d = x.shape
    h, layers, dirs = config.hidden, config.layers, config.directions
    if _resolve_backend(config) == "cudnn":
        zeros = jnp.zeros((layers * dirs, b, h), x.dtype)
        y, _, _ = rnn.lstm(x, zeros, zeros, weights, jnp.full((b,), t, jnp.int32), d, h, layers, 0.0,
                           config.bidirectional)
        return y
    w_ih, w_hh, b_ih, b_hh = rnn.unpack_lstm_weights(weights, d, h, layers, config.bidirectional)
    dtype = jnp.bfloat16 if config.compute_dtype == "bfloat16" else x.dtype
    for layer in range(layers):
        ids = [layer * dirs + k for k in range(dirs)]
        w_in = jnp.concatenate([w_ih[i] for i in ids], axis=0)  # [dirs·4H, D]
        bias = jnp.concatenate([b_ih[i] + b_hh[i] for i in ids], axis=0)
        projected = jnp.einsum("btd,gd->tbg", x.astype(dtype), w_in.astype(dtype),
                               preferred_element_type=jnp.float32) + bias[None, None, :]  # [T, B, dirs·4H], all frames
        projected = projected.reshape(t, b, dirs, 4 * h)
        if dirs == 2:  # the backward direction reads time reversed
            projected = jnp.stack([projected[:, :, 0], projected[::-1, :, 1]], axis=2)
        recurrent = jnp.stack([w_hh[i].T for i in ids]).astype(dtype)  # [dirs, H, 4H]

        def step(carry, gates_in, recurrent=recurrent):
            hidden, cell = carry  # [dirs, B, H]
            gates = jnp.swapaxes(gates_in, 0, 1) + jnp.einsum(
                "kbh,khg->kbg", hidden.astype(dtype), recurrent, preferred_element_type=jnp.float32)
            i, f, g, o = jnp.split(gates, 4, axis=-1)
            cell = jax.nn.sigmoid(f) * cell + jax.nn.sigmoid(i) * jnp.tanh(g)
            hidden = jax.nn.sigmoid(o) * jnp.tanh(cell)
            return (hidden, cell), hidden

        init = (jnp.zeros((dirs, b, h), jnp.float32), jnp.zeros((dirs, b, h), jnp.float32))
        _, out = jax.lax.scan(step, init, projected)  # [T, dirs, B, H]
        if dirs == 2:
            out = jnp.stack([out[:, 0], out[::-1, 1]], axis=1)
        x = jnp.transpose(out, (2, 0, 1, 3)).reshape(b, t, dirs * h).astype(x.dtype)
    return x


class MaskNet(nn.Module):
    """log|Y| ``[B, T, F]`` -> masks ``[B, T, F]`` in (0, 1). Call with ``train=True`` to update batch statistics."""

    config: MaskNetConfig

    @nn.compact
    def __call__(self, features: jax.Array, train: bool = False) -> jax.Array:
        c = self.config
        _checks.check_rank(features, 3, "features", "[B, T, F]")
        _checks.check_axis(features, 2, c.bins, "features", "[B, T, F]", "the config's bins")
        x = nn.BatchNorm(use_running_average=not train, momentum=0.99, epsilon=1e-5, name="norm")(features)
        weights = self.param("lstm", lambda key: rnn.init_lstm_weight(key, c.bins, c.hidden, c.layers,
                                                                      c.bidirectional).astype(jnp.float32))
        y = lstm_layers(weights, x, c)
        return jax.nn.sigmoid(nn.Dense(c.bins, name="out")(y))


def log_magnitude(spectrum: jax.Array) -> jax.Array:
    """Network input ``log(|Y| + floor)`` with the same layout as `spectrum`; grad-safe at 0."""
    return jnp.log(safe_abs(spectrum) + LOG_FLOOR)


def normalise_level(spectrum: jax.Array, rms: float = REFERENCE_RMS) -> jax.Array:
    """`spectrum` ``[..., F, T]`` (default STFT) scaled by one gain so its signal's RMS is `rms`.

    The RMS is read off the STFT by Parseval: with the sqrt-Hann window (``Σ w² = n_fft / 2``) the mean
    ``|Y|²`` over bins and frames is about ``n_fft / 2`` times the signal's mean square. One gain for every
    channel keeps the level differences between microphones. Silence stays silence.
    """
    power = jnp.mean(abs_sq(spectrum))
    window_energy = spectrum.shape[-2] - 1  # n_fft / 2 for F = n_fft / 2 + 1 bins
    gain = jax.lax.stop_gradient(rms * jnp.sqrt(window_energy / jnp.maximum(power, jnp.finfo(power.dtype).tiny)))
    return spectrum * gain.astype(spectrum.dtype)


def predict_masks(config: MaskNetConfig, variables, spectrum: jax.Array) -> jax.Array:
    """Per-channel masks ``[C, F, T]`` for a multichannel STFT ``[C, F, T]``: the C channels are one batch.

    The recording is first scaled to `REFERENCE_RMS` (`normalise_level`), so the masks are the same at any
    input level.
    """
    _checks.check_rank(spectrum, 3, "spectrum", "[C, F, T]")
    _checks.check_complex(spectrum, "spectrum")
    features = jnp.swapaxes(log_magnitude(normalise_level(spectrum)), 1, 2)  # [C, T, F]
    masks = MaskNet(config).apply(variables, features.astype(jnp.float32), train=False)
    return jnp.swapaxes(masks, 1, 2)


def init_mask_net(config: MaskNetConfig, key: jax.Array, frames: int = 8):
    """Fresh variables ``{"params", "batch_stats"}`` for `config`."""
    return MaskNet(config).init(key, jnp.zeros((1, frames, config.bins), jnp.float32))


def _default_weights() -> Path:
    return Path(str(resources.files("armear_jax") / "data" / "mask_net_small.msgpack"))


def save_mask_net(path, config: MaskNetConfig, variables, card: dict | None = None) -> None:
    """Write `variables` (msgpack) and ``<path>.json`` (the config and a model card), atomically."""
    path = Path(path)
    meta = {"config": dataclasses.asdict(config), "card": card or {}}
    for target, data in ((path, serialization.to_bytes(jax.device_get(variables))),
                         (path.with_suffix(".json"), json.dumps(meta, indent=2).encode())):
        tmp = target.with_name(target.name + ".tmp")
        tmp.write_bytes(data)
        tmp.replace(target)


def load_mask_net(path=None, backend: str = "auto") -> tuple[MaskNetConfig, dict]:
    """(config, variables) from `path` (default: the shipped ``small`` weights) and its ``.json``; `backend`
    ("auto", "scan" or "cudnn") is the config's LSTM backend, as in `MaskNetConfig`."""
    path = _default_weights() if path is None else Path(path)
    meta_path = path.with_suffix(".json")
    if not path.is_file() or not meta_path.is_file():
        raise FileNotFoundError(f"mask network weights {path} or their config {meta_path} are missing; train one "
                                "with `armear train --config small --workdir DIR` and pass DIR/mask_net.msgpack.")
    meta = json.loads(meta_path.read_text())
    config = MaskNetConfig(**{**meta["config"], "backend": backend})
    template = init_mask_net(config, jax.random.PRNGKey(0))
    try:
        variables = serialization.from_bytes(template, path.read_bytes())
    except (ValueError, KeyError) as error:
        raise ValueError(f"{path} does not hold weights for {config}: {error}") from error
    return config, jax.tree_util.tree_map(jnp.asarray, variables)


class StreamState(NamedTuple):
    """Causal streaming state: hidden and cell ``[layers, B, H]``."""

    hidden: jax.Array
    cell: jax.Array


def stream_init(config: MaskNetConfig, batch: int) -> StreamState:
    """Zero state for `batch` channels of a causal (unidirectional) network."""
    if config.bidirectional:
        raise ValueError("Streaming needs a causal config (bidirectional=False), e.g. MASK_NET_CONFIGS['causal'].")
    zeros = jnp.zeros((config.layers, batch, config.hidden), jnp.float32)
    return StreamState(zeros, zeros)


def stream_update(config: MaskNetConfig, variables, state: StreamState, frame: jax.Array):
    """One frame: `frame` log|Y| ``[B, F]`` -> (new state, mask ``[B, F]``); equals the full causal pass."""
    params, stats = variables["params"], variables["batch_stats"]["norm"]
    norm = params["norm"]
    x = (frame - stats["mean"][None]) / jnp.sqrt(stats["var"][None] + 1e-5) * norm["scale"][None] + norm["bias"][None]
    w_ih, w_hh, b_ih, b_hh = rnn.unpack_lstm_weights(params["lstm"], config.bins, config.hidden, config.layers,
                                                     False)
    hidden, cell = [], []
    for layer in range(config.layers):
        gates = x @ w_ih[layer].T + state.hidden[layer] @ w_hh[layer].T + (b_ih[layer] + b_hh[layer])[None]
        i, f, g, o = jnp.split(gates, 4, axis=-1)
        c = jax.nn.sigmoid(f) * state.cell[layer] + jax.nn.sigmoid(i) * jnp.tanh(g)
        x = jax.nn.sigmoid(o) * jnp.tanh(c)
        hidden.append(x)
        cell.append(c)
    out = params["out"]
    mask = jax.nn.sigmoid(x @ out["kernel"] + out["bias"][None])
    return StreamState(jnp.stack(hidden), jnp.stack(cell)), mask
