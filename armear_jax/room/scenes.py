"""Declarative scenes, the devices the paper compares and the paper's mixing rule (its grids: `room.experiments`).

A `Scene` says what is in the room (size, RT60, a talker, noise sources by type and
position or diffuse); a device says where the mics are (the arm in a pose, a fixed array,
the shotgun mic). `render` turns a scene and its devices into per-device mixtures with
the speech and noise images kept per channel. Mixing follows the paper: the noise gain
makes the SNR on the first four mics of the reference device (sub-array A of the optimised
array) equal the target, and that same gain is applied to every device of the test case.
Frames: the robot base frame, metres; the default room has the base at the centre of
its floor plan on a 0.75 m table, as `arm.Environment`.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax.room import realism as _realism
from armear_jax.room.directivity import LOUDSPEAKER, SHOTGUN, Directivity
from armear_jax.room.fields import diffuse_noise
from armear_jax.room.industrial import NOISE_TYPES, evaluation_noise
from armear_jax.room.propagation import check_geometry, convolve, room_impulse_response
from armear_jax.room.scattering import Scatterers
from armear_jax.room.shoebox import Room, shoebox
from armear_jax.stft import SAMPLE_RATE

__all__ = [
    "Talker", "NoiseSource", "Scene", "ArmDevice", "FixedArray", "ShotgunMic", "Rendered",
    "device_geometry", "device_unit", "record", "ego_noise_image", "arm_scatterers", "dry_speech", "dry_noise",
    "square_array", "render", "render_images", "noise_gain",
]


def _facing_base(position) -> tuple[float, float, float]:
    p = np.asarray(position, float)
    d = -np.array([p[0], p[1], 0.0])
    return tuple(d / max(np.linalg.norm(d), 1e-9))


@dataclasses.dataclass(frozen=True)
class Talker:
    """The talker's mouth (the loudspeaker) at `position`, facing `axis` (default: toward the base)."""

    position: tuple[float, float, float]
    axis: tuple[float, float, float] | None = None
    pattern: Directivity = LOUDSPEAKER

    def facing(self) -> tuple[float, float, float]:
        return self.axis if self.axis is not None else _facing_base(self.position)


@dataclasses.dataclass(frozen=True)
class NoiseSource:
    """An industrial noise `kind` from a loudspeaker at `position`, or a diffuse field if None."""

    kind: str
    position: tuple[float, float, float] | None = None
    seed: int = 0
    axis: tuple[float, float, float] | None = None
    pattern: Directivity = LOUDSPEAKER

    def facing(self) -> tuple[float, float, float]:
        """The loudspeaker's axis: `axis`, or toward the base (a point source only)."""
        return self.axis if self.axis is not None else _facing_base(self.position)

    def __post_init__(self):
        if self.kind not in NOISE_TYPES:
            raise ValueError(f"`kind` must be one of {NOISE_TYPES}; got {self.kind!r}.")


@dataclasses.dataclass(frozen=True)
class Scene:
    """A room with a talker and noises. `corner` None puts the base at the centre, 0.75 m up."""

    talker: Talker
    noises: tuple[NoiseSource, ...]
    size: tuple[float, float, float] = (5.0, 5.0, 2.75)
    rt60: float = 0.4
    corner: tuple[float, float, float] | None = None
    snr_db: float = 0.0
    order: int = 6
    tail: bool = True
    seed: int = 0

    def room(self, dtype=jnp.float32) -> Room:
        return shoebox(self.size, rt60=self.rt60, corner=self.corner, dtype=dtype)


@dataclasses.dataclass(frozen=True)
class ArmDevice:
    """The 16 arm mics with the arm at joint angles `q` ``[7]`` (rad); with `scattering` the links scatter the
    direct path and the images up to `scattering_order` (`room.scattering`)."""

    q: tuple[float, ...]
    scattering: bool = False
    scattering_order: int = 1


@dataclasses.dataclass(frozen=True)
class FixedArray:
    """Omni mics at fixed base-frame `positions` ``[C, 3]``."""

    positions: tuple[tuple[float, float, float], ...]


@dataclasses.dataclass(frozen=True)
class ShotgunMic:
    """One directional mic at `position` aimed at `target` (the paper mounts it near the end effector)."""

    position: tuple[float, float, float]
    target: tuple[float, float, float]
    pattern: Directivity = SHOTGUN


def square_array(centre=(-0.35, 0.0, 0.35), pitch: float = 0.08) -> FixedArray:
    """The paper's Stat. 4: a conventional 16-mic 4 x 4 planar square (`pitch` m), horizontal, not on the arm.

    The paper gives no geometry; we place it on a mast behind the base, clear of the arm.
    """
    offsets = (np.arange(4) - 1.5) * pitch
    grid = [(centre[0] + x, centre[1] + y, centre[2]) for x in offsets for y in offsets]
    return FixedArray(tuple(grid))


_UNIT_SALTS = {"ArmDevice": 0, "FixedArray": 1, "ShotgunMic": 2}  # one simulated unit of each kind


@functools.lru_cache(maxsize=1)
def _arm():
    from armear_jax.arm import build_arm

    return build_arm()


@functools.lru_cache(maxsize=4)
def _true_arm(unit_seed: int, position_sigma_m: float):
    """The arm as built: every mic displaced in its link's frame by the unit's drawn position error."""
    from armear_jax.arm import build_arm

    nominal = _arm().layout
    unit = _realism.draw_unit(_realism.Realism(mic_position_sigma_m=position_sigma_m, unit_seed=unit_seed),
                              nominal.num_mics, _UNIT_SALTS["ArmDevice"])
    return build_arm(dataclasses.replace(nominal, offsets=nominal.offsets + unit.position_error_m))


def _num_mics(device) -> int:
    if isinstance(device, ArmDevice):
        return _arm().layout.num_mics
    return len(device.positions) if isinstance(device, FixedArray) else 1


def device_unit(device, realism: _realism.Realism = _realism.IDEAL) -> _realism.MicUnit:
    """The simulated unit (`room.realism.draw_unit`) of a device's mics: one per kind of device and
    `realism.unit_seed`, the same through a whole study (the arm's stays with the arm in every pose)."""
    return _realism.draw_unit(realism, _num_mics(device), _UNIT_SALTS[type(device).__name__])


def arm_scatterers(arm, frames, order: int = 1, dtype=jnp.float32) -> Scatterers:
    """The arm's links at `frames` (`arm.forward_kinematics`) as `Scatterers` (capsule axes and radii)."""
    return Scatterers(frames.capsule_start.astype(dtype), frames.capsule_end.astype(dtype),
                      jnp.asarray(arm.capsule_radius, dtype), order, float(np.max(arm.capsule_radius)))


def device_geometry(device, dtype=jnp.float32, realism: _realism.Realism = _realism.IDEAL) -> tuple[jax.Array, dict]:
    """Mic positions ``[C, 3]`` and the `image_paths` pattern arguments of a device, as built under `realism`:
    the mics where the unit's position errors put them (processing keeps the nominal ones), the links
    scattering when `realism.scattering` or the device asks for it."""
    if not isinstance(device, (ArmDevice, FixedArray, ShotgunMic)):
        raise TypeError(f"`device` must be an ArmDevice, FixedArray or ShotgunMic; got {type(device).__name__}.")
    error = device_unit(device, realism).position_error_m if realism.mic_position_sigma_m > 0 else None
    if isinstance(device, ArmDevice):
        from armear_jax.arm import forward_kinematics

        arm = _arm() if error is None else _true_arm(realism.unit_seed, realism.mic_position_sigma_m)
        frames = forward_kinematics(arm, jnp.asarray(device.q, jnp.float32))
        patterns = {}
        if device.scattering or realism.scattering:
            order = device.scattering_order if device.scattering else realism.scattering_order
            patterns["scattering"] = arm_scatterers(arm, frames, order, dtype)
        return frames.mic_positions.astype(dtype), patterns
    if isinstance(device, FixedArray):
        positions = np.asarray(device.positions, float)
        return jnp.asarray(positions if error is None else positions + error, dtype), {}
    p, t = np.asarray(device.position, float), np.asarray(device.target, float)
    axis = (t - p) / np.linalg.norm(t - p)
    p = p if error is None else p + error[0]
    return jnp.asarray(p[None], dtype), {"mic_pattern": device.pattern, "mic_axes": jnp.asarray(axis[None], dtype)}


def dry_speech(speech: np.ndarray, realism: _realism.Realism = _realism.IDEAL,
               sample_rate: float = SAMPLE_RATE) -> np.ndarray:
    """The talker loudspeaker's output ``[N]``: `speech` through its low-frequency limit (4th order), then
    scaled to `realism.talker_level_dba_1m` (the free field is 1/r, so the dry signal is the pressure at 1 m)."""
    speech = np.asarray(speech, np.float32)
    if realism.talker_speaker_f_low_hz > 0:
        speech = np.asarray(_realism.apply_speaker(jnp.asarray(speech)[None], realism.talker_speaker_f_low_hz, 4,
                                                   sample_rate))[0]
    if realism.talker_level_dba_1m is not None:
        speech = np.asarray(_realism.calibrate_speech(speech, realism.talker_level_dba_1m, sample_rate), np.float32)
    return speech


def dry_noise(signal: np.ndarray, realism: _realism.Realism = _realism.IDEAL,
              sample_rate: float = SAMPLE_RATE) -> np.ndarray:
    """A noise loudspeaker's output ``[..., N]``: `signal` through its low-frequency limit (the SNR rule sets
    its level)."""
    signal = np.asarray(signal, np.float32)
    if realism.noise_speaker_f_low_hz <= 0:
        return signal
    flat = signal.reshape(-1, signal.shape[-1])
    out = _realism.apply_speaker(jnp.asarray(flat), realism.noise_speaker_f_low_hz, realism.noise_speaker_order,
                                 sample_rate)
    return np.asarray(out).reshape(signal.shape)


def record(device, speech: np.ndarray, noise: np.ndarray, key: jax.Array,
           realism: _realism.Realism = _realism.IDEAL, sample_rate: float = SAMPLE_RATE) -> tuple[np.ndarray, np.ndarray]:
    """What `device` records of the pressure images `speech` and `noise` ``[C, N]`` (Pa, the noise already at its
    SNR): ``(speech_rec, noise_rec)`` by `room.realism.capture` with the device's unit and true mic positions;
    the inputs unchanged under an ideal `realism`."""
    if realism.ideal:
        return np.asarray(speech), np.asarray(noise)
    mics, _ = device_geometry(device, realism=realism)
    out = _realism.capture(realism, device_unit(device, realism), key, jnp.asarray(speech, jnp.float32),
                           jnp.asarray(noise, jnp.float32), mics, sample_rate, shotgun=isinstance(device, ShotgunMic))
    return tuple(np.asarray(x) for x in out)


def ego_noise_image(room: Room, device: ArmDevice, realism: _realism.Realism, key, n: int, rir_length: int,
                    order: int = 6, tail: bool = True, sample_rate: float = SAMPLE_RATE) -> np.ndarray:
    """The arm's own noise ``[C, N]`` (Pa) at its mics while it holds `device.q`: sources at the 7 joints and the
    base electronics (`room.realism.ego_noise_signals`, all assumed levels), rendered like any source."""
    from armear_jax.arm import forward_kinematics

    mics, patterns = device_geometry(device, realism=realism)
    frames = forward_kinematics(_arm(), jnp.asarray(device.q, jnp.float32))
    joints = np.asarray(frames.capsule_start)  # link origins: the base, then joints 1-7
    sources = np.concatenate([joints[1:8], joints[:1] + np.array([[0.0, 0.0, 0.08]])])  # [8, 3]
    k_signal, k_render = jax.random.split(key)
    signals = _realism.ego_noise_signals(k_signal, realism, n, sample_rate, num_sources=len(sources))
    image = jnp.zeros((mics.shape[0], n), jnp.float32)
    for source, signal, k in zip(sources, signals, jax.random.split(k_render, len(sources))):
        image = image + render_images(room, jnp.asarray(source, jnp.float32), mics, signal, k, rir_length, order,
                                      tail, **patterns)
    return np.asarray(image)


def render_images(room: Room, source: jax.Array, mics: jax.Array, signal: jax.Array, key: jax.Array,
                  rir_length: int, order: int = 6, tail: bool = True, **patterns) -> jax.Array:
    """Image ``[C, N]`` of `signal` ``[N]`` from `source` ``[3]`` at `mics` ``[C, 3]``: pure JAX, vmap over sources.

    The geometry is checked here, then the rendering runs jitted (the lengths, order and directivity patterns
    static): eagerly, the image method's few hundred small operations each compiled on first use, which took
    about 20 s per new scene."""
    check_geometry(room, source, mics)
    return _render_images(room, source, mics, signal, key, rir_length, order, tail, **patterns)


@functools.partial(jax.jit, static_argnames=("rir_length", "order", "tail", "source_pattern", "mic_pattern"))
def _render_images(room, source, mics, signal, key, rir_length, order, tail, **patterns):
    rirs = room_impulse_response(room, source, mics, rir_length, order, tail=tail, key=key, **patterns)
    return convolve(signal, rirs)


class Rendered(NamedTuple):
    """One device's signals: `mixture` = `speech` + `noise`, each ``[C, N]``; `gain` applied to the noise."""

    mixture: np.ndarray
    speech: np.ndarray
    noise: np.ndarray
    gain: float


def noise_gain(speech_a: np.ndarray, noise_a: np.ndarray, snr_db: float) -> float:
    """Gain on `noise_a` ``[4, N]`` that makes ``10 log10(Σ speech² / Σ (g noise)²)`` equal `snr_db`."""
    ratio = np.sum(np.asarray(speech_a, np.float64) ** 2) / max(np.sum(np.asarray(noise_a, np.float64) ** 2), 1e-30)
    return float(np.sqrt(ratio / 10 ** (snr_db / 10)))


def render(scene: Scene, devices: Mapping[str, object], speech: np.ndarray, reference: str | None = None,
           sample_rate: float = SAMPLE_RATE, realism: _realism.Realism = _realism.IDEAL) -> dict[str, Rendered]:
    """Render `scene` for each device with the dry `speech` ``[N]``; returns ``{name: Rendered}``.

    The noise gain comes from the first four mics of `reference` (default: the first device)
    and serves every device. Noise signals are `evaluation_noise` (test-split realisations) of each source's kind and
    seed; a diffuse source mixes one independent signal per mic with the sinc coherence.
    `realism` (`room.realism`) sets what the simulated hardware adds: the loudspeakers' responses and the
    talker's level, the mics' true positions and the links' scattering, then per device what its unit records
    (`room.realism.capture`: room tone, mic responses, self-noise, the converter) and, for the arm, its own
    noise. The SNR rule is applied to the sources' images; the floors and the ego-noise come on top, at their
    physical levels, in `noise`.
    """
    if not devices:
        raise ValueError("`devices` is empty; give at least one device to render.")
    reference = next(iter(devices)) if reference is None else reference
    if reference not in devices:
        raise ValueError(f"`reference` {reference!r} is not one of the devices {list(devices)}.")
    room = scene.room()
    n = int(np.asarray(speech).shape[-1])
    rir_length = int(np.ceil((0.05 + scene.rt60) * sample_rate))
    key = jax.random.PRNGKey(scene.seed)
    talker_axis = jnp.asarray(scene.talker.facing(), jnp.float32)
    speech = jnp.asarray(dry_speech(speech, realism, sample_rate))
    images, extras = {}, {}
    for index, (name, device) in enumerate(devices.items()):
        mics, patterns = device_geometry(device, realism=realism)
        k_speech, *k_noise = jax.random.split(key, 1 + len(scene.noises))
        speech_image = render_images(room, jnp.asarray(scene.talker.position, jnp.float32), mics, speech,
                                     k_speech, rir_length, scene.order, scene.tail,
                                     source_pattern=scene.talker.pattern, source_axis=talker_axis, **patterns)
        noise_image = jnp.zeros_like(speech_image)
        for source, k in zip(scene.noises, k_noise):
            if source.position is None:
                signals = np.stack([evaluation_noise(source.kind, n, source.seed * 1000 + c, sample_rate)
                                    for c in range(mics.shape[0])])
                noise_image = noise_image + diffuse_noise(k, mics, n, sample_rate,
                                                          signals=jnp.asarray(dry_noise(signals, realism)))
            else:
                axis = jnp.asarray(source.facing(), jnp.float32)
                signal = jnp.asarray(dry_noise(evaluation_noise(source.kind, n, source.seed, sample_rate), realism))
                noise_image = noise_image + render_images(
                    room, jnp.asarray(source.position, jnp.float32), mics, signal, k, rir_length, scene.order,
                    scene.tail, source_pattern=source.pattern, source_axis=axis, **patterns)
        k_device = jax.random.fold_in(key, 1000 + index)
        if realism.ego_noise and isinstance(device, ArmDevice):
            extras[name] = ego_noise_image(room, device, realism, jax.random.fold_in(k_device, 1), n, rir_length,
                                           scene.order, scene.tail, sample_rate)
        images[name] = (np.asarray(speech_image), np.asarray(noise_image), mics, k_device)
    ref_speech, ref_noise = images[reference][:2]
    if ref_speech.shape[0] < 4:
        raise ValueError(f"the reference device {reference!r} has {ref_speech.shape[0]} mics; the SNR rule needs "
                         "its first four (sub-array A).")
    gain = noise_gain(ref_speech[:4], ref_noise[:4], scene.snr_db)
    out = {}
    for name, (s, b, mics, k_device) in images.items():
        noise = gain * b + (np.asarray(extras[name]) if name in extras else 0.0)
        s, noise = record(devices[name], s, noise, k_device, realism, sample_rate)
        out[name] = Rendered(s + noise, s, noise, gain)
    return out
