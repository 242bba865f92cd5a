"""The enhancement study's grid: the devices, the paper's speech and noise DoAs, noise types and SNRs, the
distances, and the mixture groups of each grid (`groups`: "paper", "quick", "wer")."""

from __future__ import annotations

import dataclasses

from armear_jax.room.industrial import NOISE_TYPES

ARRAYS = ("optim", "stat_1", "stat_2", "stat_3", "stat_4")
DEVICES = ARRAYS + ("shotgun",)
NOISES = NOISE_TYPES  # the paper's six, in one place: armear_jax.room.industrial
SPEECH_DOAS = (45.0, 135.0, 225.0, 315.0)
NOISE_DOAS = tuple(float(d) for d in range(10, 360, 20))
SNRS = (-5.0, 0.0, 5.0, 10.0)
SPEECH_DISTANCE, NOISE_DISTANCE, FACE_HEIGHT, NOISE_HEIGHT = 1.5, 2.0, 0.85, 0.25


@dataclasses.dataclass(frozen=True)
class Group:
    """The mixtures that share one speech DoA, noise DoA and noise type (all segments and SNRs)."""

    speech_doa: float
    noise_doa: float
    noise: str
    segments: tuple[int, ...]
    snrs: tuple[float, ...]


# The quick grid: every speech DoA and every noise type once, noise 85-195 deg from the speech (6 groups).
QUICK = ((45.0, 230.0, "drill"), (135.0, 230.0, "engine"), (135.0, 330.0, "electric_noise"),
         (225.0, 310.0, "compressed_air"), (225.0, 50.0, "mine_noise"), (315.0, 50.0, "vacuum_pump"))


def _wer_groups() -> list[Group]:
    """The WER grid: each speech DoA x each noise type once (24 groups, 4 per noise type: the stratum of its
    intervals), each with its own segment (16..39, apart from the paper grid's 0..15) and a noise DoA that walks
    the paper's 18 (steps of 7, so the 24 cover them all); ordered speech DoA first, so every prefix of 6k
    groups holds each noise type k times."""
    out = []
    for i, speech_doa in enumerate(SPEECH_DOAS):
        for j, noise in enumerate(NOISES):
            k = i * len(NOISES) + j
            out.append(Group(speech_doa, NOISE_DOAS[(7 * k) % len(NOISE_DOAS)], noise, (16 + k,), SNRS))
    return out


def groups(grid: str) -> list[Group]:
    """"paper": 4 speech DoAs x 18 noise DoAs x 6 types, 4 segments and 4 SNRs each (6,912 mixtures; speech
    DoA i speaks segments 4i..4i+3); "quick": the six `QUICK` groups, each its own segment (so a table cell
    holds six segments, about 450 words), 4 SNRs (24 mixtures); "wer": the stratified WER grid of
    `_wer_groups` (96 mixtures; about 1,800 words per cell)."""
    if grid == "paper":
        return [Group(s, d, k, tuple(range(4 * i, 4 * i + 4)), SNRS) for i, s in enumerate(SPEECH_DOAS)
                for d in NOISE_DOAS for k in NOISES]
    if grid == "quick":
        return [Group(s, d, k, (i,), SNRS) for i, (s, d, k) in enumerate(QUICK)]
    if grid == "wer":
        return _wer_groups()
    raise ValueError(f"`grid` must be one of {GRIDS}; got {grid!r}.")


GRIDS = ("quick", "paper", "wer")
