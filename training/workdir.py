"""A training run's files in its workdir: the checkpoint (state, step, config; written atomically), the
metrics log ``metrics.jsonl`` and its plot, and the model card's Markdown. `training.train` re-exports them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import jax
from flax import serialization

from training.configs import RESUMABLE_CHANGES, TrainConfig

if TYPE_CHECKING:
    from training.train import TrainState

__all__ = ["CHECKPOINT", "METRICS", "save_checkpoint", "load_checkpoint", "plot_metrics", "card_markdown"]

CHECKPOINT = "checkpoint.msgpack"
METRICS = "metrics.jsonl"


def _meta(config: TrainConfig) -> dict:
    return {"config": config.to_dict(), "data_seed": config.data_seed}


def save_checkpoint(workdir: Path, state: TrainState, config: TrainConfig) -> None:
    """Write state, step and config to one file, atomically (a kill mid-write leaves the old one)."""
    payload = {"state": serialization.to_state_dict(jax.device_get(state)), "meta": json.dumps(_meta(config))}
    tmp = workdir / (CHECKPOINT + ".tmp")
    tmp.write_bytes(serialization.msgpack_serialize(payload))
    os.replace(tmp, workdir / CHECKPOINT)


def load_checkpoint(workdir: Path, template: TrainState, config: TrainConfig) -> TrainState | None:
    """The saved state, or None; refuses a checkpoint written by a different configuration."""
    path = workdir / CHECKPOINT
    if not path.exists():
        return None
    payload = serialization.msgpack_restore(path.read_bytes())
    saved = json.loads(payload["meta"])["config"]
    wanted = config.to_dict()
    differ = sorted(k for k in wanted if k not in RESUMABLE_CHANGES and json.dumps(saved.get(k)) != json.dumps(wanted[k]))
    if differ:
        lines = ", ".join(f"{k}: checkpoint {saved.get(k)!r} vs now {wanted[k]!r}" for k in differ)
        raise ValueError(f"{path} was written by another configuration ({lines}); use a new --workdir or the "
                         "same configuration.")
    return serialization.from_state_dict(template, payload["state"])


def _read_metrics(workdir: Path, up_to_step: int) -> list[dict]:
    path = workdir / METRICS
    if not path.exists():
        return []
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return [r for r in rows if r["step"] <= up_to_step]


def _write_metrics(workdir: Path, rows: list[dict]) -> None:
    tmp = workdir / (METRICS + ".tmp")
    tmp.write_text("".join(json.dumps(r) + "\n" for r in rows))
    os.replace(tmp, workdir / METRICS)


def plot_metrics(workdir: Path, rows: list[dict]) -> Path | None:
    """Plot the train and validation loss of `rows` to ``metrics.png`` in `workdir`; None without matplotlib."""
    try:
        import matplotlib
    except ImportError:  # e.g. a bare GPU host; metrics.jsonl has everything
        return None

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    train = [(r["step"], r["loss"]) for r in rows if "loss" in r]
    val = [(r["step"], r["val_loss"]) for r in rows if "val_loss" in r]
    if train:
        ax.plot(*zip(*train), label="train loss", lw=0.8)
    if val:
        ax.plot(*zip(*val), "o-", label="validation loss")
    ax.set(xlabel="step", ylabel="loss", yscale="log", title=workdir.name)
    ax.legend()
    fig.tight_layout()
    path = workdir / "metrics.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def card_markdown(card: dict, config: TrainConfig) -> str:
    """The model card as Markdown: what was trained on what, for how long, and how well."""
    m = config.model
    kind = f"{m.layers} x {'B' if m.bidirectional else ''}LSTM {m.hidden}"
    gain = card["val_si_sdr_dnn_db"] - card["val_si_sdr_mixture_db"]
    return "\n".join([
        f"# Mask network `{config.name}` ({kind}, {m.bins} bins)", "",
        f"- Data: {card['data']}; SNR {config.snr_db[0]:g} to {config.snr_db[1]:g} dB, level jitter "
        f"{config.gain_db[0]:g} to {config.gain_db[1]:g} dB, {config.reverb_probability:.0%} reverberant "
        f"(RT60 {config.rt60[0]:g}-{config.rt60[1]:g} s); target: IRM of eq. 1 with the reverberant speech image.",
        f"- Training: {card['steps']} steps of {config.batch_size} x {config.segment_seconds:g} s, AdamW peak "
        f"{config.learning_rate:g}, {config.loss} loss, on {card['devices']}; {card['train_seconds_this_run']:.0f} s "
        "in the last run.",
        f"- Validation ({config.val_size} fixed mixtures of the validation split: an unseen speaker, unseen texts, "
        f"unseen noise seeds, other rooms): mask MSE {card['val_mask_mse']:.4f}; SI-SDR of the mixture {card['val_si_sdr_mixture_db']:.2f} dB, "
        f"of DNN-masked speech {card['val_si_sdr_dnn_db']:.2f} dB ({gain:+.2f} dB), of oracle-IRM-masked speech "
        f"{card['val_si_sdr_oracle_irm_db']:.2f} dB.",
        f"- Final training loss {card['final_train_loss']:.4f}.", ""])
