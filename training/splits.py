"""The split check: no study evaluates on anything the masker trains or validates on.

    python -m training.splits --check      # exit 1 and list every overlap; 0 when the splits hold

Training items come from `training.data` with the shipped configuration (`training.configs`): the utterances of
the training and validation speech banks, the (kind, seed) pairs of the noise banks and the simulated rooms.
Test items come from each study's own grid (`studies.evaluation_data`, the studies' `groups`/`cases`) under the
`lab` preset. Compared: utterance ids, speakers, normalised texts, noise realisations, rooms (every training
room must lie outside the exclusion box of every evaluation room) and array units (studies use test units).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np

from armear_jax import splits


@dataclasses.dataclass
class Items:
    """What one side uses: utterances (id -> (voice, text)), noise realisations, rooms, unit seeds."""

    utterances: dict[str, tuple[str, str]] = dataclasses.field(default_factory=dict)
    noises: set[tuple[str, int]] = dataclasses.field(default_factory=set)
    rooms: list[tuple[tuple[float, float, float], float]] = dataclasses.field(default_factory=list)
    units: set[int] = dataclasses.field(default_factory=set)

    def add_utterances(self, ids) -> None:
        from armear_jax import datasets as D

        known = {u.id: (u.voice, u.text) for u in D.embedded_speech()}
        self.utterances.update({i: known[i] for i in ids})


def training_items(config_names=("small", "causal")) -> Items:
    """The training and validation items of the shipped configurations (built-in data only)."""
    from armear_jax import datasets as D
    from training import configs, data

    items = Items()
    for name in config_names:
        config = configs.get_config(name)
        for split in ("train", "validation"):
            items.add_utterances(u.id for u in D.embedded_speech(split))
            items.noises.update(data.noise_items(split))
            count = config.num_rooms if split == "train" else max(config.num_rooms // 8, 4)
            rooms = data.draw_rooms(data.rir_seed(config.data_seed, split), count, config.rt60)
            items.rooms += [(tuple(s), float(t)) for s, t in zip(rooms.sizes, rooms.rt60)]
    return items


def _studies_room() -> tuple[tuple[float, float, float], float]:
    from armear_jax import room as R

    scene = R.Scene(R.Talker((1.0, 0.0, 0.0)), ())
    return tuple(float(v) for v in np.asarray(scene.size)), float(scene.rt60)


def study_items() -> dict[str, Items]:
    """Each study's test items on its paper grid (the quick grids are subsets)."""
    from armear_jax.room.realism import LAB
    from studies import evaluation_data as E
    from studies.enhancement import run as enhancement
    from studies.overall import run as overall
    from studies.ssl import run as ssl

    room = _studies_room()
    out = {}
    ssl_items = Items(rooms=[room], units={LAB.unit_seed})
    for k in range(len(E.TEST_VOICES)):
        ssl_items.add_utterances(E.voice_speech(k, ssl.SECONDS)[1])
    ssl_items.noises = {(kind, splits.noise_seed("test", 0)) for kind in ssl.GRIDS["paper"]["kinds"]}
    out["ssl"] = ssl_items
    enh = Items(rooms=[room], units={LAB.unit_seed})
    for group in enhancement.groups("paper") + enhancement.groups("wer"):  # the quick grid's are the paper's
        for segment in group.segments:
            enh.add_utterances(E.segment_ids(segment))
        enh.noises.add((group.noise, splits.noise_seed("test", 0)))
    out["enhancement"] = out["min_wer"] = enh
    whole = Items(rooms=[room], units={LAB.unit_seed})
    for number, _, _, kind, segment, _ in overall.cases("paper"):
        whole.add_utterances(E.segment_ids(segment))
        whole.noises.add((kind, splits.noise_seed("test", number * 100 + segment)))  # scenes.render's index
    out["overall"] = whole
    return out


def overlaps(train: Items, test: Items, name: str) -> list[str]:
    """Every way `test` (study `name`) touches `train`, one line each."""
    problems = []
    for uid in sorted(set(train.utterances) & set(test.utterances)):
        problems.append(f"{name}: utterance {uid} is also a training/validation utterance")
    train_speakers = {splits.speaker_of(v) for v, _ in train.utterances.values()}
    for speaker in sorted(train_speakers & {splits.speaker_of(v) for v, _ in test.utterances.values()}):
        problems.append(f"{name}: speaker {speaker!r} is also a training/validation speaker")
    from armear_jax.metrics import normalise_text

    train_texts = {normalise_text(t) for _, t in train.utterances.values()}
    for voice, text in sorted(test.utterances.values()):
        if normalise_text(text) in train_texts:
            problems.append(f"{name}: text {text!r} is also a training/validation text")
    for kind, seed in sorted(train.noises & test.noises):
        problems.append(f"{name}: noise {kind} seed {seed} is also a training/validation realisation")
    for kind, seed in sorted(test.noises):
        if splits.split_of_noise_seed(seed) != "test":
            problems.append(f"{name}: noise {kind} seed {seed} is not a test-split seed")
    for size, rt60 in test.rooms:
        close = [r for r in train.rooms if np.all(np.abs(np.subtract(r[0], size)) < splits.ROOM_EXCLUSION_M)
                 and abs(r[1] - rt60) < splits.ROOM_EXCLUSION_RT60_S]
        if close:
            problems.append(f"{name}: {len(close)} training rooms lie within the exclusion box of room {size}, "
                            f"RT60 {rt60} s (e.g. {close[0]})")
        if splits.room_allowed_for_training(size, rt60):
            problems.append(f"{name}: room {size}, RT60 {rt60} s is not an evaluation room of armear_jax.splits")
    for unit in sorted(test.units):
        if unit not in splits.UNIT_SEEDS["test"]:
            problems.append(f"{name}: array unit {unit} is not a test unit")
    return problems


def check() -> list[str]:
    """Every violation: the embedded set against the split table, then each study against training."""
    from armear_jax import datasets as D

    problems = [str(p) for p in splits.check_speech(D.embedded_speech())]
    train = training_items()
    for name, items in study_items().items():
        problems += overlaps(train, items, name)
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="check the splits (the only action)")
    args = parser.parse_args(argv)
    if not args.check:
        parser.print_help()
        return 2
    problems = check()
    train, tests = training_items(), study_items()
    print(f"training/validation: {len(train.utterances)} utterances, {len(train.noises)} noise realisations, "
          f"{len(train.rooms)} rooms")
    for name, items in tests.items():
        print(f"{name}: {len(items.utterances)} utterances "
              f"({len({splits.speaker_of(v) for v, _ in items.utterances.values()})} speakers), "
              f"{len(items.noises)} noise realisations, {len(items.rooms)} room(s), units {sorted(items.units)}")
    for line in problems:
        print("OVERLAP:", line, file=sys.stderr)
    print("splits: OK, no overlap" if not problems else f"splits: {len(problems)} overlap(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
