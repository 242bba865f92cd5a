"""The scenes the expected-SDR objective was developed on, and the held-out scenes it is judged on.

Disjoint by construction:
- **development** (`development_scenes`): the studies' room (5 x 5 x 2.75 m, RT60 0.4 s), the paper's talker
  DoAs, one noise loudspeaker of the first three paper noise types (vacuum pump, drill, engine), noise
  realisations 0-999. Everything about the objective (its image order, bins, the window-coherence model) was
  chosen on these.
- **held out** (`heldout_scenes`): rooms drawn from 3.5-9 x 3.5-8 x 2.5-4 m with RT60 0.25-0.9 s, none within
  ±0.75 m in every dimension and ±0.15 s of the development room; talker and noise directions uniform; the
  talker 0.8-2.8 m away (inside and beyond the arm's reach), face 0.55-1.15 m above the table; one or two
  noise loudspeakers of the other three paper noise types (electric, compressed air, mine), 1.2-3 m away,
  0.1-1.4 m high; noise realisations from 50 000 on.

`check_disjoint` asserts it (rooms, noise types, realisations); `tests/test_pose_scenes.py` runs it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from armear_jax.room.industrial import NOISE_TYPES

__all__ = ["PoseStudyScene", "development_scenes", "heldout_scenes", "check_disjoint", "DEVELOPMENT_NOISES",
           "HELDOUT_NOISES", "DEVELOPMENT_ROOM"]

DEVELOPMENT_NOISES = NOISE_TYPES[:3]
HELDOUT_NOISES = NOISE_TYPES[3:]
DEVELOPMENT_ROOM = ((5.0, 5.0, 2.75), 0.4)
_HELDOUT_SEED0 = 50_000  # noise realisations of the held-out scenes start here; development's stay below 1000
_TABLE = 0.75  # the base sits on a 0.75 m table at the room's centre


@dataclasses.dataclass(frozen=True)
class PoseStudyScene:
    """One scene: room `size` (m) and `rt60` (s); the `face` ``(x, y, z)`` in the base frame; `noises`, each
    ``(kind, (x, y, z), seed)``; `split` "development" or "heldout"; `index` within its split."""

    split: str
    index: int
    size: tuple[float, float, float]
    rt60: float
    face: tuple[float, float, float]
    noises: tuple[tuple[str, tuple[float, float, float], int], ...]

    @property
    def name(self) -> str:
        return f"{self.split[0]}{self.index:03d}"

    @property
    def distance(self) -> float:
        """The face's horizontal distance from the base (m)."""
        return float(np.hypot(self.face[0], self.face[1]))

    def world(self, snr_db: float = 0.0):
        """The `simulation.World` of this scene at `snr_db` (seed: the first noise's realisation)."""
        from armear_jax.room.scenes import NoiseSource
        from armear_jax.simulation import world_from_positions

        sources = [NoiseSource(kind, position, seed=seed) for kind, position, seed in self.noises]
        return world_from_positions(self.face, sources, snr_db, seed=self.noises[0][2], rt60=self.rt60,
                                    size=self.size)


def _polar(doa_deg: float, distance: float, height: float) -> tuple[float, float, float]:
    a = np.deg2rad(doa_deg)
    return (float(distance * np.cos(a)), float(distance * np.sin(a)), float(height))


def development_scenes(count: int = 16) -> list[PoseStudyScene]:
    """The development scenes: the paper's DoAs x distances 1-2.5 m in the studies' room (module docstring)."""
    size, rt60 = DEVELOPMENT_ROOM
    out = []
    for k in range(count):
        doa = (45.0, 135.0, 225.0, 315.0)[k % 4]
        distance = (1.0, 1.5, 2.0, 2.5)[(k // 4) % 4]
        height = (0.85, 0.65, 1.05)[(k // 16) % 3]
        noise_doa = (doa + (90.0, 200.0, 130.0, 270.0)[k % 4]) % 360
        noise = (DEVELOPMENT_NOISES[k % 3], _polar(noise_doa, 2.0, 0.25), k)
        out.append(PoseStudyScene("development", k, size, rt60, _polar(doa, distance, height), (noise,)))
    return out


def _room_far_from_development(size, rt60: float) -> bool:
    dev_size, dev_rt60 = DEVELOPMENT_ROOM
    return not (np.all(np.abs(np.asarray(size) - np.asarray(dev_size)) < 0.75) and abs(rt60 - dev_rt60) < 0.15)


def _inside(point, size, margin: float = 0.4) -> bool:
    half = np.asarray(size[:2]) / 2 - margin
    z = point[2] + _TABLE
    return bool(np.all(np.abs(point[:2]) <= half) and margin <= z <= size[2] - margin)


def heldout_scenes(count: int = 24, seed: int = 0) -> list[PoseStudyScene]:
    """`count` held-out scenes drawn from `seed` (module docstring); the same arguments give the same scenes."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 25]))
    out = []
    while len(out) < count:
        size = (float(rng.uniform(3.5, 9.0)), float(rng.uniform(3.5, 8.0)), float(rng.uniform(2.5, 4.0)))
        rt60 = float(rng.uniform(0.25, 0.9))
        if not _room_far_from_development(size, rt60):
            continue
        face = _polar(rng.uniform(0, 360), rng.uniform(0.8, 2.8), rng.uniform(0.55, 1.15))
        count_noises = int(rng.integers(1, 3))
        noises = tuple((HELDOUT_NOISES[int(rng.integers(len(HELDOUT_NOISES)))],
                        _polar(rng.uniform(0, 360), rng.uniform(1.2, 3.0), rng.uniform(0.1, 1.4)),
                        _HELDOUT_SEED0 + 10 * len(out) + j) for j in range(count_noises))
        points = [face] + [n[1] for n in noises]
        far_apart = all(np.linalg.norm(np.subtract(face, n[1])) > 0.8 for n in noises)
        if not (far_apart and all(_inside(p, size) for p in points)):
            continue
        out.append(PoseStudyScene("heldout", len(out), size, rt60, face, noises))
    return out


def check_disjoint(development, heldout) -> None:
    """Raise AssertionError if a held-out scene shares a room, a noise type or a noise realisation with
    development."""
    dev_kinds = {n[0] for s in development for n in s.noises}
    dev_seeds = {n[2] for s in development for n in s.noises}
    for s in heldout:
        if not _room_far_from_development(s.size, s.rt60):
            raise AssertionError(f"{s.name}: room {s.size}, RT60 {s.rt60} is near the development room")
        for kind, _, seed in s.noises:
            if kind in dev_kinds or seed in dev_seeds:
                raise AssertionError(f"{s.name}: noise {kind!r} realisation {seed} is also in development")
