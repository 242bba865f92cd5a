"""The scene a pose is scored against: `PoseScene` and `pose_scene` (from a `room.Scene`).

A `PoseScene` holds what the proxies need and does not change with the pose: the room, the sources'
positions, axes and patterns, the talker's and noises' power per bin (noise at the paper's SNR on sub-array A,
which sits on the base and does not move) and the floors: the noises' late reverberation, taken as spatially
white with Sabine's diffuse power ``16π/R`` per unit source power (room constant ``R = S ᾱ / (1 - ᾱ)``, in the
units where the direct path at 1 m has power 1), plus a sensor floor a fixed share below the noise on sub-array A.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from armear_jax.arm.kinematics import forward_kinematics
from armear_jax.beamforming import REFERENCE_MIC
from armear_jax.room import realism as _realism
from armear_jax.room.directivity import OMNI, Directivity
from armear_jax.room.propagation import transfer_function
from armear_jax.room.scenes import arm_scatterers
from armear_jax.room.shoebox import Room
from armear_jax.stft import SAMPLE_RATE

__all__ = ["PoseScene", "pose_scene", "tail_power", "SCORE_FREQUENCIES", "EXPECTED_BINS", "EXPECTED_ORDER"]

SCORE_FREQUENCIES = tuple(float(f) for f in np.arange(125.0, 4001.0, 125.0))  # 32 bins, 125 Hz-4 kHz
EXPECTED_BINS = tuple(float(f) for f in np.arange(125.0, 8000.0, 250.0))  # 32 bins over the whole band
EXPECTED_ORDER = 6  # the renderer's image order (`room.Scene.order`)


class PoseScene(eqx.Module):
    """What a pose is scored against (base frame, metres).

    Attributes:
      room: the `Room`.
      talker: ``[3]`` the talker's mouth; noises ``[K, 3]`` the noise sources.
      speech_psd: ``[F]`` the talker's power per bin; noise_psd ``[K, F]`` each noise's, both at the
        sources and scaled so that the paper's SNR holds on sub-array A.
      floor: ``[F]`` spatially white noise power per mic and bin: the noises' late reverberation plus sensor noise
        (the SINR proxy's ε).
      sensor: ``[F]`` the sensor noise alone (the SDR proxy's σ²).
      late_speech, late_noise: ``[F]`` the talker's and the noises' diffuse late power per mic (λ s(f) and
        λ Σ_k n_k(f), λ with each pattern's mean-square gain), the room tone in `late_noise`.
      tail_speech, tail_noise: ``[F]`` the same from the renderer's stochastic tail (`tail_power`: the expected
        energy of the images beyond `order`, as `room.room_impulse_response` fades it in), the room tone in
        `tail_noise`; the expected-SDR objective's diffuse parts.
      talker_axis ``[3]``, noise_axes ``[K, 3]``: the sources' on-axis directions.
      talker_pattern, noise_pattern: their `Directivity` (static; one pattern for all noises).
      freqs: the bins (Hz), a concrete tuple; order: image-source order; reference: the 0-based reference
        mic of the SDR proxy (default mic 16).
      realism: the `room.Realism` the scene was built under: with its `scattering` the arm's links scatter the
        direct paths and first-order images; its floors (capsule self-noise, room tone) are in `sensor`,
        `floor` and `late_noise` at their physical levels.
    """

    room: Room
    talker: jax.Array
    noises: jax.Array
    speech_psd: jax.Array
    noise_psd: jax.Array
    floor: jax.Array
    sensor: jax.Array
    late_speech: jax.Array
    late_noise: jax.Array
    tail_speech: jax.Array
    tail_noise: jax.Array
    talker_axis: jax.Array
    noise_axes: jax.Array
    talker_pattern: Directivity = eqx.field(static=True)
    noise_pattern: Directivity = eqx.field(static=True)
    freqs: tuple[float, ...] = eqx.field(static=True)
    order: int = eqx.field(static=True)
    reference: int = eqx.field(static=True, default=REFERENCE_MIC)
    realism: _realism.Realism = eqx.field(static=True, default=_realism.IDEAL)


def _band_power(signal: np.ndarray, freqs, sample_rate: float) -> np.ndarray:
    from scipy.signal import welch

    f, p = welch(np.asarray(signal, np.float64), sample_rate, nperseg=512)
    return np.interp(np.asarray(freqs), f, p)


def pose_scene(scene, speech: np.ndarray | None = None, freqs=SCORE_FREQUENCIES, order: int = 2,
               floor_db: float = -30.0, sample_rate: float = SAMPLE_RATE, directivity: bool = False,
               realism: _realism.Realism = _realism.IDEAL) -> PoseScene:
    """A `PoseScene` from a `room.Scene` (talker, point noise sources, SNR on sub-array A).

    `speech` ``[N]`` gives the talker's spectrum (default: ten training utterances); each noise's comes
    from its `evaluation_noise` (as `room.render`). The noise level follows the paper's rule at sub-array A (on
    the base, so the same for every pose); the sensor floor is `floor_db` below that noise power.
    Noise only as a `NoiseSource` with a position (a diffuse source is refused). `directivity` scores the
    sources with their patterns (the renderer's loudspeakers); off by default: it made the SINR optimisation
    about 4x slower (16 x 200 steps: 9.1 s against about 2 s) and did not change how well either proxy ranks
    rendered poses in `studies/pose_optimisation` (agreement 56 → 53 % and 47 → 47 %).
    `realism` (`room.Realism`) adds what can be known when planning: the links' scattering, the loudspeakers'
    responses, the talker's absolute level and the physical floors (self-noise white, room tone diffuse); not the
    unit's random mic errors, which no planner knows.
    """
    from armear_jax.arm.kinematics import build_arm, mic_positions
    from armear_jax.room.scenes import dry_noise, dry_speech
    from armear_jax.arm.poses import named_pose
    from armear_jax.room.industrial import evaluation_noise

    if any(n.position is None for n in scene.noises):
        raise ValueError("`pose_scene` scores point noise sources; a diffuse NoiseSource (position None) is not "
                         "supported yet.")
    if directivity and len({n.pattern for n in scene.noises}) > 1:
        raise ValueError(f"`pose_scene` needs one directivity for all noises; got "
                         f"{[n.pattern for n in scene.noises]}.")
    if speech is None:
        from armear_jax.datasets import embedded_speech

        # training speech: the objective's spectra never come from a test speaker
        speech = np.concatenate([u.load() for u in embedded_speech("train")[:10]])
    f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    room = scene.room()
    talker, talker_axis = f32(scene.talker.position), f32(scene.talker.facing())
    noises = f32([n.position for n in scene.noises]).reshape(-1, 3)
    noise_axes = f32([n.facing() for n in scene.noises]).reshape(-1, 3)
    talker_pattern, noise_pattern = (scene.talker.pattern, scene.noises[0].pattern) if directivity else (OMNI, OMNI)
    speech_psd = _band_power(dry_speech(speech, realism, sample_rate), freqs, sample_rate)
    noise_psd = np.stack([_band_power(dry_noise(evaluation_noise(n.kind, 8 * int(sample_rate), n.seed, sample_rate),
                                                realism, sample_rate), freqs, sample_rate) for n in scene.noises])
    arm = build_arm()
    home = forward_kinematics(arm, jnp.asarray(named_pose("home"), jnp.float32))
    array_a = home.mic_positions[:4]
    links = {"scattering": arm_scatterers(arm, home, dtype=jnp.float32)} if realism.scattering else {}
    h = np.asarray(transfer_function(room, talker, array_a, freqs, order, source_pattern=talker_pattern,
                                     source_axis=talker_axis, **links))  # [F, 4]
    g = np.stack([np.asarray(transfer_function(room, p, array_a, freqs, order, source_pattern=noise_pattern,
                                               source_axis=a, **links)) for p, a in zip(noises, noise_axes)])
    speech_power = float(np.sum(speech_psd[:, None] * np.abs(h) ** 2))
    noise_power = float(np.sum(noise_psd[:, :, None] * np.abs(g) ** 2))
    noise_psd = noise_psd * speech_power / noise_power / 10 ** (scene.snr_db / 10)
    sensor = np.sum(noise_psd[:, :, None] * np.abs(g) ** 2, axis=(0, 2)) / 4 * 10 ** (floor_db / 10)
    late = _diffuse_power(room)
    late_speech = late * _mean_square_gain(talker_pattern, freqs) * speech_psd
    late_noise = late * _mean_square_gain(noise_pattern, freqs) * np.sum(noise_psd, axis=0)
    length = int(np.ceil((0.05 + scene.rt60) * sample_rate))  # the renderer's RIR length
    tail_speech = tail_power(room, freqs, order, length, talker_pattern) * speech_psd
    tail_noise = tail_power(room, freqs, order, length, noise_pattern) * np.sum(noise_psd, axis=0)
    if realism.talker_level_dba_1m is not None:  # the floors are in Pa²/Hz: they need the absolute level
        sensor = sensor + realism.mic_self_noise_psd
        if realism.room_tone_rc is not None:
            tone = _realism.room_tone_psd(realism.room_tone_rc, np.asarray(freqs), realism.room_tone_f_min_hz)
            late_noise, tail_noise = late_noise + tone, tail_noise + tone
    return PoseScene(room, talker, noises, f32(speech_psd), f32(noise_psd), f32(sensor + late_noise), f32(sensor),
                     f32(late_speech), f32(late_noise), f32(tail_speech), f32(tail_noise), talker_axis, noise_axes,
                     talker_pattern, noise_pattern, tuple(float(f) for f in freqs), int(order), realism=realism)


def tail_power(room: Room, freqs, order: int, length: int, pattern: Directivity = OMNI,
               sample_rate: float = SAMPLE_RATE) -> np.ndarray:
    """Expected power ``[F]`` per unit source power of the renderer's stochastic tail at `freqs` (Hz).

    `room.room_impulse_response` adds ``Σ_b w_b(f) sqrt(E_b(t)) fade(t) z(t)`` to the images (E: `tail_energy`
    per band b, fade: its fade-in past the radius where `order` is complete, z: unit white noise shared by the
    bands), so the tail's expected power at f is ``Σ_t (Σ_b w_b(f) sqrt(E_b(t)) fade(t))²`` over the `length`
    samples, times the high-pass. The same units as the transfer functions' ``|h|²`` (direct path at 1 m: 1).
    """
    from armear_jax.room.propagation import _TAPER_WIDTH, _bands, band_partition, highpass_response, tail_energy
    from armear_jax.room.shoebox import complete_radius
    from armear_jax.steering import SPEED_OF_SOUND

    times = jnp.arange(length, dtype=jnp.float32) / sample_rate
    bands = _bands(room, pattern, OMNI)
    energy = np.asarray(tail_energy(room, times, bands, pattern, OMNI, sample_rate, SPEED_OF_SOUND), float)
    radius = float(complete_radius(room, order)) - 2.0 * _TAPER_WIDTH
    fade = 1.0 / (1.0 + np.exp(-(SPEED_OF_SOUND * np.asarray(times, float) - radius) / (0.25 * _TAPER_WIDTH)))
    weights = np.asarray(band_partition(jnp.asarray(freqs, jnp.float32), bands), float)  # [B, F]
    amplitude = np.einsum("bf,bt->ft", weights, np.sqrt(energy) * fade[None])
    highpass = np.abs(np.asarray(highpass_response(jnp.asarray(freqs, jnp.float32)), complex)) ** 2
    return np.sum(amplitude**2, axis=-1) * highpass


def _mean_square_gain(pattern: Directivity, freqs) -> np.ndarray:
    """A pattern's power gain averaged over the sphere ``[F]`` (1 for omni; 1/Q for a directivity factor Q)."""
    cos_theta = jnp.asarray(np.linspace(-1.0, 1.0, 401)[:-1] + 1.0 / 400, jnp.float32)  # midpoints in cos θ
    return np.mean(np.asarray(pattern.gain(cos_theta, jnp.asarray(freqs, jnp.float32)), float) ** 2, axis=-1)


def _diffuse_power(room: Room) -> float:
    """Sabine's reverberant power ``16π / R`` per unit source power (direct path at 1 m = 1)."""
    areas = np.asarray(room.wall_areas, float)
    alpha = np.asarray(room.absorption, float).reshape(6, -1).mean(axis=1)
    mean = float(np.sum(areas * alpha) / np.sum(areas))
    return float(16 * np.pi * (1 - mean) / (np.sum(areas) * mean))
