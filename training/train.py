"""Mask-network training after the flax examples: pure jitted `train_step`/`eval_step` and a
`train_and_evaluate(config, workdir)` loop that logs, evaluates, checkpoints and resumes.

Runs users can trust: one checkpoint file written atomically (state, step, config, data seed);
a resumed run continues the same loss curve (the batch of step s depends only on the data seed
and s); ``metrics.jsonl`` is rewritten on resume so no step is counted twice; Ctrl-C saves; a
checkpoint from another configuration is refused with the fields that differ (these files: `training.workdir`).

Data parallel: the global batch is sharded over all devices (``jax.sharding``, axis ``data``),
parameters and optimizer state are replicated; XLA inserts the gradient all-reduce. For
several hosts, call ``jax.distributed.initialize()`` first (``armear train --distributed``):
``jax.devices()`` then spans the hosts and the same program runs on each.
"""

from __future__ import annotations

import dataclasses
import json
import math
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from armear_jax.mask_net import (MaskNet, init_mask_net, load_mask_net, log_magnitude, normalise_level,
                                 save_mask_net)
from armear_jax.masks import ideal_ratio_mask
from armear_jax.metrics import si_sdr
from armear_jax.stft import SAMPLE_RATE, istft, stft
from training import data as TD
from training.configs import TrainConfig
from training.workdir import (CHECKPOINT, _read_metrics, _write_metrics, card_markdown, load_checkpoint,
                              plot_metrics, save_checkpoint)
from training.workdir import METRICS as METRICS  # re-exported: the metrics log's file name

FIT_PROBE_STEPS = 20  # steps timed (after the compiling one) to fit the schedule to a time limit


class TrainState(struct.PyTreeNode):
    """Everything a step changes: the step count, parameters, batch-norm statistics, optimizer state."""

    step: jax.Array
    params: Any
    batch_stats: Any
    opt_state: Any


def learning_rate_schedule(config: TrainConfig) -> optax.Schedule:
    """Linear warm-up to the peak, cosine decay to 1 % of it at `num_steps`."""
    return optax.warmup_cosine_decay_schedule(0.0, config.learning_rate, config.warmup_steps,
                                              max(config.num_steps, config.warmup_steps + 1),
                                              end_value=0.01 * config.learning_rate)


def make_optimizer(config: TrainConfig) -> optax.GradientTransformation:
    return optax.chain(optax.clip_by_global_norm(config.clip_norm),
                       optax.adamw(learning_rate_schedule(config), weight_decay=config.weight_decay))


def create_train_state(config: TrainConfig) -> TrainState:
    """Step 0: fresh weights (`init_seed`), or those of `init_from` (then its model must be `config.model`)."""
    variables = init_mask_net(config.model, jax.random.PRNGKey(config.init_seed))
    if config.init_from is not None:
        loaded_config, variables = load_mask_net(config.init_from, backend=config.model.backend)
        if loaded_config != config.model:
            raise ValueError(f"`init_from` {config.init_from} holds a {loaded_config}, not this run's "
                             f"{config.model}.")
    opt_state = make_optimizer(config).init(variables["params"])
    return TrainState(jnp.zeros((), jnp.int32), variables["params"], variables["batch_stats"], opt_state)


def _loss(masks: jax.Array, batch: TD.Batch, kind: str) -> jax.Array:
    if kind == "mse":
        return jnp.mean((masks - batch.irm) ** 2)
    return jnp.mean((masks * batch.mag_mixture - batch.mag_speech) ** 2) / jnp.mean(batch.mag_speech**2 + 1e-8)


def train_step(state: TrainState, batch: TD.Batch, config: TrainConfig) -> tuple[TrainState, dict]:
    """One AdamW step on `batch`; returns the new state and ``{"loss", "mse", "grad_norm"}``."""
    model = MaskNet(config.model)

    def loss_fn(params):
        masks, updates = model.apply({"params": params, "batch_stats": state.batch_stats}, batch.features,
                                     train=True, mutable=["batch_stats"])
        return _loss(masks, batch, config.loss), (masks, updates["batch_stats"])

    (loss, (masks, batch_stats)), grads = jax.value_and_grad(loss_fn, has_aux=True)(state.params)
    updates, opt_state = make_optimizer(config).update(grads, state.opt_state, state.params)
    params = optax.apply_updates(state.params, updates)
    metrics = {"loss": loss, "mse": jnp.mean((masks - batch.irm) ** 2), "grad_norm": jnp.sqrt(sum(jnp.sum(g**2) for g in jax.tree_util.tree_leaves(grads)))}
    return TrainState(state.step + 1, params, batch_stats, opt_state), metrics


def eval_step(state: TrainState, batch: TD.Batch, config: TrainConfig) -> dict:
    """Validation loss and mask MSE with running batch statistics."""
    masks = MaskNet(config.model).apply({"params": state.params, "batch_stats": state.batch_stats},
                                        batch.features, train=False)
    return {"loss": _loss(masks, batch, config.loss), "mse": jnp.mean((masks - batch.irm) ** 2)}


def data_parallel(config: TrainConfig):
    """(mesh, replicated sharding, batch sharding) over all devices; the batch must divide evenly."""
    devices = np.array(jax.devices())
    if config.batch_size % len(devices):
        raise ValueError(f"batch_size {config.batch_size} must be a multiple of the {len(devices)} devices.")
    mesh = Mesh(devices, ("data",))
    return mesh, NamedSharding(mesh, P()), NamedSharding(mesh, P("data"))


def _progress(step: int, total: int, loss: float, rate: float) -> None:
    eta = (total - step) / rate if rate > 0 else math.inf
    eta_text = f"{int(eta // 60)}m{int(eta % 60):02d}s" if math.isfinite(eta) else "?"
    bar = "#" * int(30 * step / total)
    print(f"\r[{bar:<30}] {step}/{total} loss {loss:.4f} {rate:.2f} steps/s ETA {eta_text}  ", end="",
          file=sys.stderr, flush=True)


def data_description(config: TrainConfig) -> str:
    """One line on what the run trained on (the card's "data")."""
    from armear_jax import splits

    speech = (f"embedded speech, training speakers {', '.join(splits.SPEAKERS['train'])}" if config.speech_dir is None
              else f"speech of {config.speech_dir}")
    noise = (f"{len(splits.TRAINING_NOISES)} noise families ({', '.join(splits.TRAINING_NOISES)}) at "
             f"{TD.NOISE_SEEDS_PER_KIND['train']} training seeds each" if config.noise_dir is None
             else f"noise of {config.noise_dir}")
    rooms = f"{config.num_rooms} simulated rooms" if config.rir_dir is None else f"RIRs of {config.rir_dir}"
    extras = "; talker tilt, mic high-pass, room tone and self-noise at random levels" if config.realistic else ""
    return f"{speech} x {noise} x {rooms}{extras}"


def augment(config: TrainConfig) -> TD.Augment:
    """The mixture randomisation of `config` (its SNR and level ranges; the rest `TD.Augment`'s defaults)."""
    return TD.Augment(snr_db=tuple(config.snr_db), gain_db=tuple(config.gain_db))


def validation_quality(state: TrainState, config: TrainConfig, banks: TD.Banks, count: int) -> dict:
    """Mask MSE and SI-SDR (dB) of ``istft(M Y)`` against the reverberant speech image, for the
    network's masks and for the oracle IRM, on `count` fixed validation mixtures."""
    segment = int(config.segment_seconds * SAMPLE_RATE)
    keys = jax.random.split(jax.random.PRNGKey(config.data_seed + 1_000_003), count)
    model = MaskNet(config.model)

    @jax.jit
    def one(key):
        x, b = TD.mixture(banks, key, segment, augment(config), config.reverb_probability, config.realistic)
        spec_x, spec_b = stft(x[None]), stft(b[None])
        spec_y = spec_x + spec_b
        irm = ideal_ratio_mask(spec_x, spec_b)
        masks = jnp.swapaxes(model.apply({"params": state.params, "batch_stats": state.batch_stats},
                                         jnp.swapaxes(log_magnitude(normalise_level(spec_y)), 1, 2),
                                         train=False), 1, 2)
        out = lambda m: istft(m.astype(spec_y.dtype) * spec_y, segment)[0]  # noqa: E731
        return (jnp.mean((masks - irm) ** 2), si_sdr(out(masks), x), si_sdr(out(irm), x), si_sdr(x + b, x))

    mse, dnn, oracle, mixture = (np.asarray(v) for v in jax.lax.map(one, keys))
    return {"val_mask_mse": float(mse.mean()), "val_si_sdr_dnn_db": float(dnn.mean()),
            "val_si_sdr_oracle_irm_db": float(oracle.mean()), "val_si_sdr_mixture_db": float(mixture.mean())}


class _DeferredInterrupt:
    """Turn the first SIGINT into a request the loop honours between steps (the step in flight owns
    the donated state, so stopping mid-step would lose it); a second SIGINT interrupts at once."""

    def __enter__(self):
        self.requested = False
        self._previous = None
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
        return False


def fitted_num_steps(config: TrainConfig, step: int, steps_per_s: float, seconds_left: float,
                     margin: float = 0.85) -> int:
    """The schedule length that ends the learning-rate decay inside the time left: `step` plus the steps
    that `steps_per_s` allows in ``margin * seconds_left``, never past ``config.num_steps`` and never
    before the warm-up ends."""
    if not (steps_per_s > 0 and math.isfinite(steps_per_s)):
        raise ValueError(f"`steps_per_s` must be positive and finite; got {steps_per_s}.")
    affordable = step + int(margin * max(seconds_left, 0.0) * steps_per_s)
    return max(min(config.num_steps, affordable), config.warmup_steps + 1, step + 1)


def train_and_evaluate(config: TrainConfig, workdir, quiet: bool = False, time_limit_s: float | None = None,
                       stop_after: int | None = None, fit_to_time: bool = False,
                       clock=time.perf_counter) -> TrainState:
    """Train `config` in `workdir`, resuming from its checkpoint; writes ``mask_net.msgpack`` at the end.

    `time_limit_s` or `stop_after` (steps in this invocation) end the run early but cleanly: the
    checkpoint is saved and the weights written, and a later call with the same config resumes.
    `fit_to_time` (with `time_limit_s`) measures the step rate over the first `FIT_PROBE_STEPS` steps
    after compilation and shortens ``num_steps`` (`fitted_num_steps`) so the cosine decay completes
    within the limit, rather than being cut off at a high learning rate. `clock` (seconds) times both; tests
    pass a simulated one.
    """
    if fit_to_time and time_limit_s is None:
        raise ValueError("`fit_to_time` needs `time_limit_s`.")
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    _, replicated, sharded = data_parallel(config)
    segment = int(config.segment_seconds * SAMPLE_RATE)
    state = create_train_state(config)
    restored = load_checkpoint(workdir, state, config)
    if restored is not None:
        state = restored
    start = int(state.step)
    rows = _read_metrics(workdir, start)
    _write_metrics(workdir, rows)
    if not quiet:
        print(f"{'resuming at step ' + str(start) if start else 'starting'}: {config.name}, "
              f"{jax.device_count()} device(s) ({jax.devices()[0].device_kind}), batch {config.batch_size}",
              file=sys.stderr)
    banks = jax.device_put(TD.build_banks(config.speech_dir, config.noise_dir, config.rir_dir, "train",
                                          config.num_rooms, config.rt60, config.data_seed, segment), replicated)
    val_banks = jax.device_put(TD.build_banks(config.speech_dir, config.noise_dir, config.rir_dir, "validation",
                                              max(config.num_rooms // 8, 4), config.rt60, config.data_seed, segment),
                               replicated)
    batch_args = dict(batch_size=config.batch_size, segment=segment, augment=augment(config),
                      reverb_probability=config.reverb_probability, realistic=config.realistic)
    make = jax.jit(lambda b, k: TD.make_batch(b, k, **batch_args), out_shardings=sharded)
    val_keys = [jax.random.fold_in(jax.random.PRNGKey(config.data_seed + 7_919), i)  # a stream apart from training
                for i in range(max(1, config.val_size // config.batch_size))]
    val_batches = [make(val_banks, k) for k in val_keys]
    state = jax.device_put(state, replicated)
    def compiled_step(cfg: TrainConfig):  # the jitted step of `cfg` (its schedule is baked in)
        return jax.jit(lambda s, b: train_step(s, b, cfg), in_shardings=(replicated, sharded),
                       out_shardings=(replicated, replicated), donate_argnums=0)

    step_fn = compiled_step(config)
    eval_fn = jax.jit(lambda s, b: eval_step(s, b, config), in_shardings=(replicated, sharded))
    data_key = jax.random.PRNGKey(config.data_seed)
    tic, done_since = clock(), 0
    step = start
    probe_from = None  # (step, time) once the first, compiling step is done
    with _DeferredInterrupt() as interrupt:  # Ctrl-C ends the current step, then saves (a second one forces)
        while step < config.num_steps:
            if interrupt.requested or (time_limit_s is not None and clock() - tic > time_limit_s) or (
                    stop_after is not None and step - start >= stop_after):
                save_checkpoint(workdir, state, config)
                _write_metrics(workdir, rows)
                break
            batch = make(banks, jax.random.fold_in(data_key, step))
            state, metrics = step_fn(state, batch)
            step += 1
            done_since += 1
            if fit_to_time and probe_from is None:
                jax.block_until_ready(metrics["loss"])
                probe_from = (step, clock())
            elif fit_to_time and step - probe_from[0] == FIT_PROBE_STEPS:
                jax.block_until_ready(metrics["loss"])
                now = clock()
                rate_now = FIT_PROBE_STEPS / (now - probe_from[1])
                fitted = fitted_num_steps(config, step, rate_now, time_limit_s - (now - tic))
                fit_to_time = False
                if fitted != config.num_steps:
                    config = dataclasses.replace(config, num_steps=fitted)
                    step_fn = compiled_step(config)
                if not quiet:
                    print(f"\n{rate_now:.2f} steps/s: the schedule ends at step {config.num_steps}", file=sys.stderr)
            if step % config.log_every == 0 or step == config.num_steps:
                loss = float(metrics["loss"])
                rate = done_since / (clock() - tic)
                row = {"step": step, "loss": loss, "mse": float(metrics["mse"]),
                       "grad_norm": float(metrics["grad_norm"]),
                       "lr": float(learning_rate_schedule(config)(step - 1)), "steps_per_s": rate}
                if step % config.eval_every == 0 or step == config.num_steps:
                    evals = [eval_fn(state, b) for b in val_batches]
                    row["val_loss"] = float(np.mean([float(e["loss"]) for e in evals]))
                    row["val_mse"] = float(np.mean([float(e["mse"]) for e in evals]))
                rows.append(row)
                _write_metrics(workdir, rows)
                if not quiet:
                    _progress(step, config.num_steps, loss, rate)
            if step % config.checkpoint_every == 0 or step == config.num_steps:
                save_checkpoint(workdir, state, config)
                _write_metrics(workdir, rows)
    if interrupt.requested:
        print(f"\ninterrupted: saved step {int(state.step)} to {workdir / CHECKPOINT}; run again to resume.",
              file=sys.stderr)
        raise KeyboardInterrupt
    if not quiet:
        print(file=sys.stderr)
    elapsed = clock() - tic
    quality = validation_quality(state, config, val_banks, config.val_size)
    card = {"config": config.name, "steps": int(state.step), "train_seconds_this_run": elapsed,
            "devices": f"{jax.device_count()} x {jax.devices()[0].device_kind}",
            "data": data_description(config)
            if config.speech_dir is None and config.noise_dir is None and config.rir_dir is None
            else {"speech": config.speech_dir, "noise": config.noise_dir, "rirs": config.rir_dir},
            "final_train_loss": rows[-1]["loss"] if rows else None, **quality,
            "train_config": {k: v for k, v in config.to_dict().items() if k != "model"}}
    save_mask_net(workdir / "mask_net.msgpack", config.model, {"params": state.params, "batch_stats": state.batch_stats},
                  card)
    (workdir / "model_card.json").write_text(json.dumps(card, indent=2))
    (workdir / "model_card.md").write_text(card_markdown(card, config))
    plot_metrics(workdir, rows)
    if not quiet:
        print(json.dumps(card, indent=2), file=sys.stderr)
    return state


def config_from_args(name: str, overrides: list[str]) -> TrainConfig:
    """`get_config(name)` with ``key=value`` overrides parsed as JSON where possible."""
    from training.configs import get_config

    parsed = {}
    for item in overrides:
        key, _, value = item.partition("=")
        try:
            parsed[key] = json.loads(value)
        except json.JSONDecodeError:
            parsed[key] = value
        if isinstance(parsed[key], list):
            parsed[key] = tuple(parsed[key])
    fields = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(parsed) - fields)
    if unknown:
        raise ValueError(f"unknown config fields {unknown}; known: {sorted(fields)}.")
    return get_config(name, **parsed)
