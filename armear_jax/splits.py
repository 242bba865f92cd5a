"""Train / validation / test splits, disjoint by construction in voices, texts, noise, rooms and array units.

One table owns every split so that no study can evaluate on what the masker trained on:

* **voices**: whole speakers are held out. A speaker may have several synthetic voices (CMU ARCTIC's slt is
  both flite's ``slt`` and festival's HTS voice; kal is three voices): the split is by speaker.
* **texts**: each text of the embedded set is spoken in one split only (`training.texts`).
* **noise realisations**: every noise signal is `room.industrial_noise(kind, n, seed)`; the seed ranges of
  the splits do not overlap (`noise_seed`). The noise *family* "alarm" is never trained on: it is the
  out-of-domain family of the masker's card.
* **rooms**: training rooms are random shoeboxes that keep out of a neighbourhood of every evaluation room
  (`room_allowed_for_training`).
* **array units**: studies use the simulated units of `UNIT_SEEDS["test"]` (the `lab` preset's unit 0 is
  one); training draws its own random mic responses per mixture and no unit at all.

`check_speech` verifies the embedded set's files against this table; ``python -m training.splits --check``
verifies every study's test items against the masker's training items.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from armear_jax.room.industrial import NOISE_TYPES

__all__ = [
    "SPLITS", "SPEAKERS", "VOICES", "speaker_of", "split_of_voice", "NOISE_SEEDS", "noise_seed",
    "split_of_noise_seed", "PAPER_NOISES", "TRAINING_NOISES", "HELD_OUT_NOISES", "UNIT_SEEDS",
    "EvaluationRoom", "EVALUATION_ROOMS", "room_allowed_for_training", "Overlap", "check_speech",
]

SPLITS = ("train", "validation", "test")

# Speaker -> its voices ("engine:voice"). espeak-ng's formant voices train only (their clean WER is poor).
_SPEAKER_VOICES = {
    "kal": ("flite:kal", "flite:kal16", "festival:kal_diphone"),
    "ked": ("festival:ked_diphone",),
    "espeak": ("espeak-ng:en-us+m3", "espeak-ng:en-gb+f2", "espeak-ng:en-gb-scotland+m1", "espeak-ng:en-029+f4",
               "espeak-ng:en-gb-x-rp+m7", "espeak-ng:en-us+f3"),
    "rms": ("flite:rms",),
    "slt": ("festival:cmu_us_slt_arctic_hts", "flite:slt"),
    "awb": ("flite:awb",),
}
SPEAKERS = {"train": ("kal", "ked", "espeak"), "validation": ("rms",), "test": ("slt", "awb")}
VOICES = {split: tuple(v for s in speakers for v in _SPEAKER_VOICES[s]) for split, speakers in SPEAKERS.items()}

# Noise seeds: one million per split.
NOISE_SEEDS = {"train": range(0, 10**6), "validation": range(10**6, 2 * 10**6), "test": range(2 * 10**6, 3 * 10**6)}
# The paper's six types are the evaluation set; training adds families; "alarm" is out-of-domain only.
PAPER_NOISES = NOISE_TYPES  # the evaluation set, named where it is generated
TRAINING_NOISES = PAPER_NOISES + ("babble", "music", "ventilation", "impulsive", "coloured")
HELD_OUT_NOISES = ("alarm",)
# Simulated array units (`room.realism.draw_unit`): the studies' unit 0 (the lab preset) is a test unit.
UNIT_SEEDS = {"test": range(0, 1000), "validation": range(1000, 2000), "train": range(10**6, 2 * 10**6)}


def _check_split(split: str) -> None:
    if split not in SPLITS:
        raise ValueError(f"`split` must be one of {SPLITS}; got {split!r}.")


def speaker_of(voice: str) -> str:
    """The speaker behind ``engine:voice``; raises ValueError for a voice the table does not know."""
    for speaker, voices in _SPEAKER_VOICES.items():
        if voice in voices:
            return speaker
    raise ValueError(f"voice {voice!r} is in no split; known voices: {sorted(v for s in VOICES.values() for v in s)}.")


def split_of_voice(voice: str) -> str:
    speaker = speaker_of(voice)
    return next(split for split, speakers in SPEAKERS.items() if speaker in speakers)


def noise_seed(split: str, index: int) -> int:
    """The `index`-th noise seed of `split` (index 0 .. 999,999)."""
    _check_split(split)
    if not 0 <= int(index) < len(NOISE_SEEDS[split]):
        raise ValueError(f"noise seed index must be in [0, {len(NOISE_SEEDS[split])}); got {index}.")
    return NOISE_SEEDS[split][int(index)]


def split_of_noise_seed(seed: int) -> str:
    for split, seeds in NOISE_SEEDS.items():
        if int(seed) in seeds:
            return split
    raise ValueError(f"noise seed {seed} is outside every split's range {dict(NOISE_SEEDS)}.")


@dataclasses.dataclass(frozen=True)
class EvaluationRoom:
    """A room some evaluation uses: shoebox `size` (m) and RT60 (s)."""

    name: str
    size: tuple[float, float, float]
    rt60: float


EVALUATION_ROOMS = (
    EvaluationRoom("studies", (5.0, 5.0, 2.75), 0.4),  # every study's room (room.Scene's default)
    EvaluationRoom("unseen", (11.0, 9.0, 4.5), 1.3),  # the masker card's out-of-domain room
)
ROOM_EXCLUSION_M, ROOM_EXCLUSION_RT60_S = 0.75, 0.15


def room_allowed_for_training(size, rt60: float) -> bool:
    """False when a shoebox of `size` ``[3]`` m and `rt60` s lies within ±0.75 m in every dimension and
    ±0.15 s of an evaluation room (training redraws it)."""
    size = np.asarray(size, float)
    return not any(np.all(np.abs(size - np.asarray(r.size)) < ROOM_EXCLUSION_M)
                   and abs(float(rt60) - r.rt60) < ROOM_EXCLUSION_RT60_S for r in EVALUATION_ROOMS)


@dataclasses.dataclass(frozen=True)
class Overlap:
    """One violation of the splits: what (`kind`), which item, and the two places it was found."""

    kind: str
    item: str
    first: str
    second: str

    def __str__(self) -> str:
        return f"{self.kind} {self.item!r} is in both {self.first} and {self.second}"


def _normalised(text: str) -> str:
    from armear_jax.metrics import normalise_text

    return normalise_text(text)


def check_speech(utterances) -> list[Overlap]:
    """Violations in a list of `datasets.Utterance`: a voice in the wrong split (or in none), a text spoken in
    two splits. Empty when the set follows the table."""
    problems, text_split = [], {}
    for u in utterances:
        try:
            expected = split_of_voice(u.voice)
        except ValueError:
            problems.append(Overlap("voice", u.voice, f"{u.id} ({u.split})", "no split of armear_jax.splits"))
            continue
        if u.split != expected:
            problems.append(Overlap("voice", u.voice, f"{u.id} ({u.split})", f"the {expected} speakers"))
        key = _normalised(u.text)
        first = text_split.setdefault(key, (u.split, u.id))
        if first[0] != u.split:
            problems.append(Overlap("text", u.text, f"{first[1]} ({first[0]})", f"{u.id} ({u.split})"))
    return problems
