"""Simulated backends of the pipeline: an arm that follows its trajectories, microphones that render
the room at the arm's pose, and a world that puts the talker's face (MuJoCo poster, seen by the
simulated wrist camera) and mouth (the acoustic source, 5 cm below) in the same place.

The real backends in `hardware/` satisfy the same `pipeline` interfaces.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from armear_jax.arm.safety import Environment
from armear_jax.pipeline import Recording
from armear_jax.room.fields import position_from_doa
from armear_jax.room.realism import IDEAL, Realism
from armear_jax.room.scenes import ArmDevice, NoiseSource, Scene, Talker, render

__all__ = ["MOUTH_BELOW_FACE", "SimulatedArm", "SimulatedMicrophones", "World", "make_world", "world_from_positions",
           "simulated_backends", "Setting", "draw_setting"]

MOUTH_BELOW_FACE = 0.05  # m: the loudspeaker's centre under the face poster's centre (arm.scene's talker_mouth site)


class SimulatedArm:
    """An arm that is wherever its last trajectory ended; `log` keeps every move (times, waypoints)."""

    def __init__(self, q):
        self.q = np.asarray(q, float).copy()
        self.log: list[tuple[np.ndarray, np.ndarray]] = []

    def joint_angles(self) -> np.ndarray:
        return self.q.copy()

    def move(self, times, waypoints, environment=None, margins=None) -> None:
        """Go to the last waypoint; `environment` and `margins` (what the pipeline checked) are not checked again."""
        waypoints = np.asarray(waypoints, float)
        if waypoints.ndim != 2 or waypoints.shape[1] != 7 or not np.allclose(waypoints[0], self.q, atol=1e-6):
            raise ValueError(f"a move must be [K, 7] waypoints starting at the current pose {np.round(self.q, 4)}; "
                             f"got shape {waypoints.shape}.")
        self.log.append((np.asarray(times, float), waypoints))
        self.q = waypoints[-1].copy()

    @property
    def seconds_moving(self) -> float:
        return float(sum(t[-1] for t, _ in self.log))


class SimulatedMicrophones:
    """The 16 arm mics in `scene` with the dry `speech` ``[N]``: each `record(q)` renders the room at pose q
    (the paper's mixing rule: the noise gain sets the SNR on sub-array A, which sits on the base).

    `realism` (`room.realism`: `IDEAL` or `LAB`) sets what the simulated hardware adds: the links' scattering,
    the unit's mic errors, the noise floors, the converter.
    """

    def __init__(self, scene: Scene, speech: np.ndarray, realism: Realism = IDEAL):
        self.scene, self.speech, self.realism = scene, np.asarray(speech, np.float32), realism

    def record(self, q) -> Recording:
        q = np.asarray(q, float)
        rendered = render(self.scene, {"arm": ArmDevice(tuple(q.tolist()))}, self.speech, realism=self.realism)["arm"]
        return Recording(rendered.mixture, q, rendered.speech, rendered.noise)


@dataclasses.dataclass(frozen=True)
class World:
    """A simulated room: the acoustic `scene`, the face centre ``[3]`` the camera can see (None: no poster),
    and the `environment` every motion is checked against (its `talker` is set once the face is found)."""

    scene: Scene
    face: tuple[float, float, float] | None
    environment: Environment = Environment()


def make_world(talker_doa: float, noise_doa: float, noise_kind: str, snr_db: float, seed: int = 0,
               talker_distance: float = 1.5, face_height: float = 0.85, noise_distance: float = 2.0,
               noise_height: float = 0.25, rt60: float = 0.4, size=(5.0, 5.0, 2.75),
               face_doa: float | None = None) -> World:
    """The paper's overall-system setting: a talker (face poster on a loudspeaker) and one industrial-noise
    loudspeaker in a shoebox room, the arm's base at its centre on a 0.75 m table.

    `face_doa` puts the poster elsewhere than the voice (a planted failure: SSL right, no face there).
    """
    face = position_from_doa(talker_doa if face_doa is None else face_doa, talker_distance, face_height)
    mouth = position_from_doa(talker_doa, talker_distance, face_height - MOUTH_BELOW_FACE)
    noise = NoiseSource(noise_kind, tuple(position_from_doa(noise_doa, noise_distance, noise_height)), seed=seed)
    return world_from_positions(face, [noise], snr_db, seed, rt60, size, mouth=mouth)


def world_from_positions(face, noises, snr_db: float, seed: int = 0, rt60: float = 0.4, size=(5.0, 5.0, 2.75),
                         mouth=None) -> World:
    """A `World` from a face centre ``[3]`` (the mouth `MOUTH_BELOW_FACE` under it unless given) and
    `NoiseSource`s, in a `size` shoebox with the base at the centre of its floor plan on a 0.75 m table."""
    face = np.asarray(face, float)
    mouth = face - np.array([0.0, 0.0, MOUTH_BELOW_FACE]) if mouth is None else np.asarray(mouth, float)
    scene = Scene(Talker(tuple(map(float, mouth))), tuple(noises), size=tuple(size), rt60=rt60, snr_db=snr_db,
                  seed=seed)
    half = np.asarray(size, float) / 2
    environment = Environment(room_min=(-half[0], -half[1], -0.75), room_max=(half[0], half[1], size[2] - 0.75))
    return World(scene, tuple(map(float, face)), environment)


@dataclasses.dataclass(frozen=True)
class Setting:
    """One drawn demo setting: DoAs (deg), the noise type, two test utterances of one voice, their speech
    ``[N]`` (0.3 s apart) and the reference text."""

    talker_doa: float
    noise_doa: float
    noise: str
    utterances: tuple
    speech: np.ndarray
    text: str


def draw_setting(seed: int, talker_doa: float | None = None, noise_doa: float | None = None,
                 noise: str | None = None) -> Setting:
    """The `armear demo` / `armear run` setting for `seed`: the talker at a random DoA (or `talker_doa`), the
    noise 60-300 deg away (or `noise_doa`), a random industrial noise (or `noise`), two different shipped test
    sentences read by one voice."""
    from armear_jax.datasets import embedded_speech
    from armear_jax.room.industrial import NOISE_TYPES

    rng = np.random.default_rng(seed)
    talker = float(rng.uniform(0, 360)) if talker_doa is None else talker_doa % 360
    other = (talker + float(rng.uniform(60, 300))) % 360 if noise_doa is None else noise_doa % 360
    kind = noise or NOISE_TYPES[int(rng.integers(len(NOISE_TYPES)))]
    test = embedded_speech("test")
    voices = sorted({u.voice for u in test})
    voice = voices[int(rng.integers(len(voices)))]
    pool = [u for u in test if u.voice == voice]
    picks = tuple(pool[i] for i in rng.choice(len(pool), size=2, replace=False))
    speech = np.concatenate([picks[0].load(), np.zeros(4800, np.float32), picks[1].load()])
    return Setting(talker, other, kind, picks, speech, " ".join(u.text for u in picks))


def simulated_backends(world: World, speech: np.ndarray, q_start, depth_noise=True, seed: int = 0,
                       realism: Realism = IDEAL):
    """``(arm, microphones, camera, model)`` for `run_pipeline`: the camera renders the MuJoCo scene
    (poster at the face, noise loudspeaker box), whose `ArmModel` also serves kinematics and safety."""
    from armear_jax.arm.scene import build_scene
    from armear_jax.vision.camera import DepthNoise, SimulatedCamera

    environment = dataclasses.replace(world.environment, talker=world.face)
    noise = world.scene.noises[0].position if world.scene.noises else None
    model = build_scene(environment, noise_position=noise)
    camera = SimulatedCamera(model, noise=DepthNoise() if depth_noise else None, seed=seed)
    return SimulatedArm(q_start), SimulatedMicrophones(world.scene, speech, realism), camera, model
