"""Typed training configurations (after flax's gemma `train_cfg.py`): one dataclass, named variants.

`get_config("small")` is the shipped model's recipe; `paper` is the paper's 1024-unit BLSTM;
`causal` the streaming one; `tiny` a seconds-long CPU run for tests.
"""

from __future__ import annotations

import dataclasses

from armear_jax.mask_net import MASK_NET_CONFIGS, MaskNetConfig


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything that defines a training run; stored in each checkpoint and compared on resume."""

    name: str = "small"
    model: MaskNetConfig = MASK_NET_CONFIGS["small"]
    batch_size: int = 32  # mixtures per step (global: split across devices)
    segment_seconds: float = 3.0  # mixture length (the paper's SSL segments are 3 s)
    num_steps: int = 4000
    learning_rate: float = 1e-3  # peak, after linear warm-up; cosine decay to 1 % of it
    warmup_steps: int = 200
    weight_decay: float = 1e-4  # AdamW
    clip_norm: float = 1.0  # global gradient norm
    loss: str = "mse"  # "mse" on the mask, or "msa" (magnitude spectrum approximation |M Y| ~ |X|)
    snr_db: tuple[float, float] = (-10.0, 20.0)  # uniform SNR range of the training mixtures
    gain_db: tuple[float, float] = (-30.0, 30.0)  # overall input level
    realistic: bool = True  # talker and mic responses, room tone and self-noise at random levels (data.mixture)
    reverb_probability: float = 0.9  # share of mixtures with reverberation (else dry)
    num_rooms: int = 256  # simulated RIR pairs (talker, noise -> one mic) when no SLR28 folder is given
    rt60: tuple[float, float] = (0.2, 1.0)
    data_seed: int = 0
    init_seed: int = 0
    val_size: int = 64  # fixed validation mixtures (validation speaker, texts, noise seeds, rooms)
    eval_every: int = 250
    checkpoint_every: int = 250
    log_every: int = 25
    speech_dir: str | None = None  # LibriSpeech / DNS clean / plain folder (default: the embedded set)
    noise_dir: str | None = None  # DNS noise folder or plain wavs (default: the six industrial types)
    rir_dir: str | None = None  # SLR28 RIRS_NOISES (default: simulated rooms)
    init_from: str | None = None  # mask_net.msgpack to start from (fine-tuning; its model must be `model`)

    def __post_init__(self):
        if self.loss not in ("mse", "msa"):
            raise ValueError(f"`loss` must be 'mse' or 'msa'; got {self.loss!r}.")
        if self.batch_size < 1 or self.num_steps < 1:
            raise ValueError("`batch_size` and `num_steps` must be positive.")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "TrainConfig":
        data = dict(data)
        data["model"] = MaskNetConfig(**data["model"])
        for key in ("snr_db", "gain_db", "rt60"):
            data[key] = tuple(data[key])
        return cls(**data)


CONFIGS = {
    "small": TrainConfig(),
    "paper": TrainConfig(name="paper", model=MASK_NET_CONFIGS["paper"], batch_size=64, learning_rate=5e-4),
    "causal": TrainConfig(name="causal", model=MASK_NET_CONFIGS["causal"]),
    "tiny": TrainConfig(name="tiny", model=MaskNetConfig(hidden=16), batch_size=4, segment_seconds=0.5,
                        num_steps=20, warmup_steps=2, num_rooms=8, val_size=4, eval_every=10,
                        checkpoint_every=10, log_every=5),
}

# Fields a resumed run may change: how long it runs and how often it reports.
RESUMABLE_CHANGES = ("num_steps", "eval_every", "checkpoint_every", "log_every")


def get_config(name: str, **overrides) -> TrainConfig:
    """A named configuration with optional field overrides (e.g. ``num_steps=100``)."""
    if name not in CONFIGS:
        raise ValueError(f"unknown config {name!r}; choose one of {sorted(CONFIGS)}.")
    return dataclasses.replace(CONFIGS[name], **overrides)
