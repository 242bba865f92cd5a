"""The paper's experiment grids: the DoAs and SNRs of each experiment, its test cases, and the `Scene` of a case.

`ssl_grid`, `enhancement_grid` and `overall_grid` yield `TestCase`s (degrees, a noise type, dB, a speech
segment); `case_scene` places the talker and the noise loudspeaker of a case around the base (`room.scenes`).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import NamedTuple

from armear_jax.room.fields import position_from_doa
from armear_jax.room.industrial import NOISE_TYPES
from armear_jax.room.scenes import NoiseSource, Scene, Talker

__all__ = [
    "TestCase", "ssl_grid", "enhancement_grid", "overall_grid", "case_scene",
    "SSL_SPEECH_DOAS", "NOISE_DOAS", "ENHANCEMENT_SPEECH_DOAS", "OVERALL_DOA_PAIRS", "SNRS_DB",
]

SSL_SPEECH_DOAS = tuple(range(0, 360, 20))
NOISE_DOAS = tuple(range(10, 360, 20))
ENHANCEMENT_SPEECH_DOAS = (45, 135, 225, 315)
OVERALL_DOA_PAIRS = ((30, 270), (60, 240), (90, 340), (120, 270), (140, 20), (170, 300))
SNRS_DB = (-5.0, 0.0, 5.0, 10.0)


class TestCase(NamedTuple):
    """One mixture of a paper grid: DoAs in degrees, a noise type, the SNR, and the speech segment index."""

    speech_doa: float
    noise_doa: float
    noise_type: str
    snr_db: float
    segment: int


def ssl_grid(snrs=SNRS_DB) -> Iterator[TestCase]:
    """The SSL experiment: 18 speech DoAs x 18 noise DoAs x 6 types per SNR (1,944 each), one segment."""
    for snr in snrs:
        for s in SSL_SPEECH_DOAS:
            for d in NOISE_DOAS:
                for kind in NOISE_TYPES:
                    yield TestCase(float(s), float(d), kind, float(snr), 0)


def enhancement_grid(snrs=SNRS_DB, segments: int = 4) -> Iterator[TestCase]:
    """The enhancement experiment: 4 speech DoAs x 4 segments x 18 noise DoAs x 6 types per SNR (1,728
    per device; the paper's 10,368 "per SNR" is 1,728 x its 6 devices)."""
    for snr in snrs:
        for s in ENHANCEMENT_SPEECH_DOAS:
            for seg in range(segments):
                for d in NOISE_DOAS:
                    for kind in NOISE_TYPES:
                        yield TestCase(float(s), float(d), kind, float(snr), seg)


def overall_grid(snrs=SNRS_DB, segments: int = 4) -> Iterator[TestCase]:
    """The overall-system experiment: the paper's 6 (speech, noise) DoA pairs x 4 segments x 6 types x 4 SNRs."""
    for snr in snrs:
        for s, d in OVERALL_DOA_PAIRS:
            for seg in range(segments):
                for kind in NOISE_TYPES:
                    yield TestCase(float(s), float(d), kind, float(snr), seg)


def case_scene(case: TestCase, speech_distance: float = 1.5, noise_distance: float = 2.0,
               talker_height: float = 0.85, noise_height: float = 0.25, seed: int = 0, **scene) -> Scene:
    """The `Scene` of one grid case: the talker `speech_distance` m from the base at `talker_height`
    (m above the table: a standing talker's face, 1.6 m above the floor, in view of the face-detection pose),
    the noise loudspeaker likewise (1.0 m above the floor); other `Scene` fields via `scene`."""
    talker = Talker(tuple(position_from_doa(case.speech_doa, speech_distance, talker_height)))
    noise = NoiseSource(case.noise_type, tuple(position_from_doa(case.noise_doa, noise_distance, noise_height)),
                        seed=seed * 100 + case.segment)
    return Scene(talker, (noise,), snr_db=case.snr_db, seed=seed, **scene)
