"""What the studies evaluate on: the test split of `armear_jax.splits` (held-out speakers, test texts, test noise
realisations through `room.evaluation_noise`), in segments long enough for WER to mean something.

A *segment* is consecutive test sentences of one test voice, 0.3 s apart, at least `SEGMENT_WORDS` words
(about 25 s). Segment k is voice ``k % 3``'s ``(k // 3)``-th block, so consecutive segments rotate the voices
and no two segments share an utterance.
"""

from __future__ import annotations

import functools

import numpy as np

from armear_jax import splits

__all__ = ["TEST_VOICES", "SEGMENT_WORDS", "segment", "segment_ids", "num_segments", "voice_speech"]

TEST_VOICES = splits.VOICES["test"]
SEGMENT_WORDS = 70
_GAP = np.zeros(4800, np.float32)


@functools.lru_cache(maxsize=1)
def _blocks() -> dict[str, list[list]]:
    """Per test voice, its utterances in blocks of at least `SEGMENT_WORDS` words (a short remainder dropped)."""
    from armear_jax import datasets as D

    test = D.embedded_speech("test")
    blocks = {}
    for voice in TEST_VOICES:
        current, words, out = [], 0, []
        for u in (u for u in test if u.voice == voice):
            current.append(u)
            words += len(u.text.split())
            if words >= SEGMENT_WORDS:
                out.append(current)
                current, words = [], 0
        blocks[voice] = out
    return blocks


def num_segments() -> int:
    return len(TEST_VOICES) * min(len(b) for b in _blocks().values())


def _utterances(k: int) -> list:
    if not 0 <= k < num_segments():
        raise ValueError(f"segment must be in [0, {num_segments()}); got {k}.")
    return _blocks()[TEST_VOICES[k % len(TEST_VOICES)]][k // len(TEST_VOICES)]


def segment_ids(k: int) -> tuple[str, ...]:
    """The utterance ids of segment `k` (for the split check)."""
    return tuple(u.id for u in _utterances(k))


@functools.lru_cache(maxsize=64)
def segment(k: int) -> tuple[np.ndarray, str]:
    """Segment `k`: ``(speech [N] float32, its transcript)``."""
    utterances = _utterances(k)
    parts = []
    for u in utterances:
        parts += [u.load(), _GAP]
    return np.concatenate(parts[:-1]), " ".join(u.text for u in utterances)


def voice_speech(index: int, seconds: float) -> tuple[np.ndarray, tuple[str, ...]]:
    """At least `seconds` of test voice ``index % 3`` (its first utterances back to back, 0.3 s apart), cut to
    `seconds`; and the ids used. For studies that need speech but no transcript (SSL)."""
    from armear_jax import datasets as D

    voice = TEST_VOICES[index % len(TEST_VOICES)]
    parts, ids, total = [], [], 0
    for u in (u for u in D.embedded_speech("test") if u.voice == voice):
        audio = u.load()
        parts += [audio, _GAP]
        ids.append(u.id)
        total += len(audio) + len(_GAP)
        if total >= seconds * 16000:
            break
    return np.concatenate(parts)[: int(seconds * 16000)], tuple(ids)
