"""Beyond the paper: score an arm pose by its predicted MVDR output SINR and optimise it by gradient.

joint angles ``q [7]`` → mic positions (MJX forward kinematics, `arm.mic_positions`) → transfer
functions ``[F, C]`` of the talker and each noise source (`room.transfer_function`, image sources;
optionally with the sources' directivity patterns and axes as the renderer has them)
→ oracle SCMs ``Φ_XX = s(f) h hᴴ``, ``Φ_BB = Σ_k n_k(f) g_k g_kᴴ + ε(f) I`` → the MVDR's
narrow-band output SINR. ``ε`` is the noises' late reverberation, taken as spatially white (Sabine's
diffuse power ``16π/R`` per unit source power, room constant ``R = S ᾱ / (1 - ᾱ)``, in the units where
the direct path at 1 m has power 1), plus a sensor floor; white rather than sinc-coherent keeps each
bin a K x K solve (Woodbury), which makes the proxy optimistic at low frequencies for close mics. For a rank-1 speech SCM the Souden MVDR at any reference reaches
``SINR(f) = s(f) hᴴ Φ_BB⁻¹ h``; the score is its speech-weighted mean in dB,
``Σ_f w_f 10 log10 SINR(f)`` with ``w_f ∝ s(f)`` (the talker's long-term spectrum at the reference).
The sensor floor ε is a fixed share of the noise power on sub-array A, which sits on the base and
does not move, so a pose cannot "win" by leaving the noise behind at every mic.

A second, distortion-aware proxy (``objective="sdr"``) models what limits the rendered MVDR: the late
reverberant speech, which no 32 ms filter can keep distortionless. Its speech SCM is
``Φ_XX = s(f) (h hᴴ + λ Γ)`` and its noise SCM ``Φ_BB = Σ_k n_k(f) g_k g_kᴴ + λ Σ_k n_k(f) Γ + σ² I``, with
λ Sabine's diffuse power times the source pattern's mean-square gain over the sphere, Γ the diffuse (sinc)
coherence of the mics and σ² the sensor floor. The Souden MVDR ``w`` of these SCMs at the reference mic
then leaves speech distortion ``(w - u)ᴴ Φ_XX (w - u)`` and residual noise ``wᴴ Φ_BB w`` (u: the reference's
unit vector); the score is the broadband ratio of the reference's speech power to their sum, in dB, the
model's SDR against the reverberant image at the reference (what SI-SDR measures). It takes a C x C solve
per bin.

The third objective, `rendered_si_sdr`, is the metric itself on a short utterance: RIRs (images plus the
renderer's diffuse tail in R fixed realisations), oracle-mask Souden MVDR in the STFT domain, SI-SDR at the
reference, averaged over the realisations. It is about a second per pose and gradient on the CPU, so it
refines a few poses the proxies found rather than searching from random starts.

`optimise_pose` runs Adam on ``-score + penalties`` from several starts at once (`jax.vmap`):
joint limits by reparametrisation (``q = mid + half tanh z``), squared-hinge penalties on the
`arm.clearances` (self-collision, table, walls, floor, stand-off to the face, workspace) and,
optionally, on the face leaving the wrist camera's view. Each start keeps its best iterate with zero
penalty; the best of those that passes `arm.check_pose` is returned; never an unsafe pose.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from armear_jax.arm.kinematics import ArmModel, forward_kinematics, joint_limits
from armear_jax.arm.safety import Environment, Margins, SafetyReport, check_pose, clearances
from armear_jax.beamforming import REFERENCE_MIC, mvdr_weights, predicted_distortion
from armear_jax.numerics import safe_norm, solve_hermitian_pd
from armear_jax.room import realism as _realism
from armear_jax.room.directivity import OMNI, Directivity
from armear_jax.room.propagation import transfer_function
from armear_jax.room.scattering import Scatterers
from armear_jax.room.scenes import arm_scatterers
from armear_jax.room.shoebox import Room
from armear_jax.steering import SPEED_OF_SOUND
from armear_jax.stft import SAMPLE_RATE

__all__ = ["PoseScene", "pose_scene", "score_pose", "score_poses", "RenderedObjective", "rendered_objective",
           "rendered_si_sdr", "rendered_si_sdr_of_positions", "proxy_of_positions", "predicted_distortion",
           "OBJECTIVES", "OPTIMISER_OBJECTIVES", "OptimiseConfig", "OptimisedPose", "optimise_pose",
           "SCORE_FREQUENCIES"]

SCORE_FREQUENCIES = tuple(float(f) for f in np.arange(125.0, 4001.0, 125.0))  # 32 bins, 125 Hz-4 kHz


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
        λ Σ_k n_k(f), λ with each pattern's mean-square gain).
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
    if realism.talker_level_dba_1m is not None:  # the floors are in Pa²/Hz: they need the absolute level
        sensor = sensor + realism.mic_self_noise_psd
        if realism.room_tone_rc is not None:
            late_noise = late_noise + _realism.room_tone_psd(realism.room_tone_rc, np.asarray(freqs),
                                                             realism.room_tone_f_min_hz)
    return PoseScene(room, talker, noises, f32(speech_psd), f32(noise_psd), f32(sensor + late_noise), f32(sensor),
                     f32(late_speech), f32(late_noise), talker_axis, noise_axes, talker_pattern, noise_pattern,
                     tuple(float(f) for f in freqs), int(order), realism=realism)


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


def _transfer_functions(scene: PoseScene, mics: jax.Array, **patterns) -> tuple[jax.Array, jax.Array]:
    """The talker's ``h [F, C]`` and the noises' ``g [K, F, C]`` at mics ``[C, 3]``, with the sources' patterns."""
    h = transfer_function(scene.room, scene.talker, mics, scene.freqs, scene.order,
                          source_pattern=scene.talker_pattern, source_axis=scene.talker_axis, **patterns)
    g = jax.vmap(lambda p, a: transfer_function(scene.room, p, mics, scene.freqs, scene.order,
                                                source_pattern=scene.noise_pattern, source_axis=a, **patterns))(
        scene.noises, scene.noise_axes)
    return h, g


def _sinr(scene: PoseScene, mics: jax.Array, **patterns) -> jax.Array:
    """Narrow-band MVDR output SINR ``[F]`` for mics ``[C, 3]`` (`patterns`: e.g. ``scattering=``).

    ``Φ_BB = ε I + G D Gᴴ`` (G ``[C, K]`` noise transfer functions, D their powers), so by Woodbury
    ``hᴴ Φ_BB⁻¹ h = (|h|² - uᴴ (ε D⁻¹ + GᴴG)⁻¹ u) / ε`` with ``u = Gᴴ h``: a K x K solve per bin.
    """
    h, g = _transfer_functions(scene, mics, **patterns)
    g = jnp.swapaxes(g, 0, 1)  # [F, K, C]
    floor = scene.floor.astype(h.real.dtype)  # [F]
    u = jnp.einsum("fkc,fc->fk", jnp.conj(g), h)[..., None]  # [F, K, 1]
    gram = jnp.einsum("fkc,fjc->fkj", jnp.conj(g), g)  # [F, K, K]
    ratio = floor[:, None, None] / scene.noise_psd.T.astype(floor.dtype)[:, :, None]  # ε D⁻¹ on the diagonal
    inner = gram + (jnp.eye(g.shape[1], dtype=floor.dtype)[None] * ratio).astype(gram.dtype)
    correction = jnp.real(jnp.sum(jnp.conj(u) * solve_hermitian_pd(inner, u), axis=(-2, -1)))  # [F]
    energy = jnp.sum(jnp.real(h) ** 2 + jnp.imag(h) ** 2, axis=-1)
    return scene.speech_psd.astype(floor.dtype) * jnp.maximum(energy - correction, 0.0) / floor


def _diffuse_coherence(mics: jax.Array, freqs) -> jax.Array:
    """Spherically diffuse coherence ``Γ_cd(f) = sinc(2 f |r_c - r_d| / c)``: ``[C, 3] -> [F, C, C]`` (grad-safe)."""
    distance = safe_norm(mics[:, None, :] - mics[None, :, :], axis=-1)  # [C, C]
    f = jnp.asarray(freqs, mics.dtype)
    return jnp.sinc(2.0 * f[:, None, None] * distance[None] / SPEED_OF_SOUND)


def _model_scms(scene: PoseScene, mics: jax.Array, **patterns) -> tuple[jax.Array, jax.Array]:
    """The SDR proxy's model SCMs ``(Φ_XX, Φ_BB)``, each ``[F, C, C]`` (see the module docstring)."""
    h, g = _transfer_functions(scene, mics, **patterns)
    dtype, cast = h.real.dtype, (lambda x: x.astype(h.dtype))  # noqa: E731  (strict promotion: explicit casts)
    gamma = _diffuse_coherence(mics, scene.freqs).astype(dtype)  # [F, C, C] real
    speech, noise = scene.speech_psd.astype(dtype), scene.noise_psd.astype(dtype)  # [F], [K, F]
    late_speech, late_noise = scene.late_speech.astype(dtype), scene.late_noise.astype(dtype)
    phi_xx = cast(speech)[:, None, None] * jnp.einsum("fc,fd->fcd", h, jnp.conj(h)) + cast(
        late_speech[:, None, None] * gamma)
    direct = jnp.einsum("kf,kfc,kfd->fcd", cast(noise), g, jnp.conj(g))
    white = scene.sensor.astype(dtype)[:, None, None] * jnp.eye(mics.shape[0], dtype=dtype)[None]
    phi_bb = direct + cast(late_noise[:, None, None] * gamma + white)
    return phi_xx, phi_bb


def score_pose(arm: ArmModel, q: jax.Array, scene: PoseScene, scattering: bool = False,
               objective: str = "sinr") -> jax.Array:
    """A pose's predicted MVDR quality in dB for joint angles `q` ``[7]``; differentiable.

    `objective` "sinr": the speech-weighted mean narrow-band output SINR (rank-1 speech); "sdr": the
    distortion-aware broadband SDR at the scene's reference mic (late speech modelled). `scattering` (or the
    scene's `realism`) lets the arm's own links at `q` scatter the direct paths and first-order images
    (`room.scattering`).
    """
    frames = forward_kinematics(arm, q)
    patterns = {}
    if scattering or scene.realism.scattering:
        patterns["scattering"] = arm_scatterers(arm, frames, dtype=scene.talker.dtype)
    return proxy_of_positions(frames.mic_positions, scene, objective, **patterns)


OBJECTIVES = ("sinr", "sdr")
OPTIMISER_OBJECTIVES = (*OBJECTIVES, "rendered")


def proxy_of_positions(mics: jax.Array, scene: PoseScene, objective: str = "sinr", **patterns) -> jax.Array:
    """The same score for any omni mics ``[C, 3]`` (e.g. a fixed array), in dB."""
    mics = mics.astype(scene.talker.dtype)
    if objective == "sinr":
        sinr = _sinr(scene, mics, **patterns)
        return jnp.sum(scene.speech_psd / jnp.sum(scene.speech_psd) * 10.0 * jnp.log10(sinr + 1e-12))
    if objective == "sdr":
        target, distortion, noise = predicted_distortion(*_model_scms(scene, mics, **patterns), scene.reference)
        return 10.0 * jnp.log10(jnp.sum(target) / (jnp.sum(distortion + noise) + 1e-12 * jnp.sum(target)))
    raise ValueError(f"`objective` must be one of {OBJECTIVES}; got {objective!r}.")


def score_poses(arm: ArmModel, qs: jax.Array, scene: PoseScene, objective: str = "sinr") -> jax.Array:
    """`score_pose` of a batch ``[S, 7] -> [S]`` (vmapped, jitted)."""
    return _score_batch(arm, jnp.asarray(qs, arm.chain.body_pos.dtype), scene, objective)


@functools.partial(jax.jit, static_argnames=("objective",))
def _score_batch(arm, qs, scene, objective):
    return jax.vmap(lambda q: score_pose(arm, q, scene, objective=objective))(qs)


class RenderedObjective(eqx.Module):
    """The second objective's inputs: `scene` (room, sources, noise levels), the dry talker signal
    `speech` ``[N]`` and the noise signals `noises` ``[K, N]`` (already at the paper's level), the RIR
    `length` and image `order`, and `keys` ``[R, 2]``: the PRNG keys of R fixed realisations of the diffuse
    tail, over which the SI-SDR is averaged (None: images only). The scene's `realism` adds the links'
    scattering and the floors (self-noise, room tone: fixed realisations). Deterministic, and differentiable in
    the mic positions."""

    scene: PoseScene
    speech: jax.Array
    noises: jax.Array
    keys: jax.Array | None
    length: int = eqx.field(static=True)
    order: int = eqx.field(static=True)


def rendered_objective(world_scene, pose: PoseScene, speech: np.ndarray, seconds: float = 1.5,
                       order: int = 6, tail: bool = True, seed: int = 0, realisations: int = 1) -> RenderedObjective:
    """A `RenderedObjective` for a `room.Scene`: `seconds` of `speech`, its noises from `evaluation_noise` (as
    `room.render`), the noise gain by the paper's rule on sub-array A (rendered the same way, first realisation).

    With `tail` the RIRs are as long as the room's RT60 (+ 50 ms) and the images beyond `order` fade into
    the renderer's diffuse stochastic tail, in `realisations` draws from PRNG keys ``seed, seed + 1, ...``
    (`room.render` draws one from ``scene.seed``); without it, 0.2 s of images. One realisation ranks poses
    only as well as another realisation would (`studies/pose_optimisation`): average several to aim at the
    expected SI-SDR.
    """
    from armear_jax.arm.kinematics import build_arm
    from armear_jax.arm.poses import named_pose
    from armear_jax.room.industrial import evaluation_noise
    from armear_jax.room.scenes import dry_noise, dry_speech

    n = int(seconds * SAMPLE_RATE)
    speech = np.asarray(speech, np.float32)[:n]
    if speech.shape[0] < n:
        raise ValueError(f"`speech` must have at least {n} samples ({seconds} s); got {speech.shape[0]}.")
    speech = jnp.asarray(dry_speech(speech, pose.realism))
    noises = jnp.asarray(np.stack([dry_noise(evaluation_noise(s.kind, n, s.seed), pose.realism)
                                   for s in world_scene.noises]), jnp.float32)
    length = int(np.ceil((0.05 + world_scene.rt60) * SAMPLE_RATE)) if tail else int(0.2 * SAMPLE_RATE)
    if realisations < 1:
        raise ValueError(f"`realisations` must be at least 1; got {realisations}.")
    keys = jnp.stack([jax.random.PRNGKey(seed + r) for r in range(realisations)]) if tail else None
    arm = build_arm()
    home = forward_kinematics(arm, jnp.asarray(named_pose("home"), jnp.float32))
    links = arm_scatterers(arm, home, dtype=jnp.float32) if pose.realism.scattering else None
    unscaled = RenderedObjective(pose, speech, noises, keys, length, order)
    speech_a, noise_a = (float(jnp.sum(x**2)) for x in _rendered_images(  # no floors: the sources' SNR
        unscaled, home.mic_positions[:4], None if keys is None else keys[0], links, floors=False))
    gain = np.sqrt(speech_a / noise_a / 10 ** (world_scene.snr_db / 10))
    return dataclasses.replace(unscaled, noises=noises * jnp.float32(gain))


def _rendered_images(objective: RenderedObjective, mics: jax.Array, key: jax.Array | None,
                     scattering: Scatterers | None = None, floors: bool = True) -> tuple[jax.Array, jax.Array]:
    """Speech and summed noise images ``[C, N]`` at mics ``[C, 3]`` for `objective`'s dry signals (the sources'
    patterns, the links' `scattering`; with a `key`, the tail's realisation split per source as `room.render`
    splits it; with `floors`, the realism's self-noise and room tone in the noise)."""
    from armear_jax.room.propagation import convolve, room_impulse_response

    scene, tail = objective.scene, key is not None
    keys = jax.random.split(key, 1 + scene.noises.shape[0]) if tail else [None] * (1 + scene.noises.shape[0])
    links = {} if scattering is None else {"scattering": scattering}

    def image(source, axis, pattern, signal, key):
        return convolve(signal, room_impulse_response(scene.room, source, mics, objective.length, objective.order,
                                                      tail=tail, key=key, source_pattern=pattern, source_axis=axis,
                                                      **links))

    noise = sum(image(p, a, scene.noise_pattern, x, k)
                for p, a, x, k in zip(scene.noises, scene.noise_axes, objective.noises, keys[1:]))
    realism = scene.realism
    if floors and realism.talker_level_dba_1m is not None:
        k_floor = jax.random.fold_in(jax.random.PRNGKey(0) if key is None else key, 7)
        k_self, k_tone = jax.random.split(k_floor)
        c, n = mics.shape[0], objective.speech.shape[0]
        if realism.mic_self_noise_psd > 0:
            noise = noise + _realism.self_noise(k_self, realism.mic_self_noise_psd, c, n, dtype=mics.dtype)
        if realism.room_tone_rc is not None:
            noise = noise + _realism.room_tone(k_tone, realism, mics, n)
    return image(scene.talker, scene.talker_axis, scene.talker_pattern, objective.speech, keys[0]), noise


def rendered_si_sdr(arm: ArmModel, q: jax.Array, objective: RenderedObjective,
                    reference: int = REFERENCE_MIC) -> jax.Array:
    """SI-SDR (dB) of the oracle-mask MVDR output at `reference` for a short rendered utterance at pose `q`.

    Pure JAX (RIRs of `objective.order` images with the sources' patterns and the fixed tail realisations,
    oracle IRMs, Souden MVDR, SI-SDR against the speech image at the reference, averaged over the realisations):
    jit, vmap over poses and grad all apply.
    """
    frames = forward_kinematics(arm, q)
    links = arm_scatterers(arm, frames, dtype=objective.speech.dtype) if objective.scene.realism.scattering else None
    return rendered_si_sdr_of_positions(frames.mic_positions, objective, reference, links)


def rendered_si_sdr_of_positions(mics: jax.Array, objective: RenderedObjective, reference: int = REFERENCE_MIC,
                                 scattering: Scatterers | None = None) -> jax.Array:
    """`rendered_si_sdr` for any omni mics ``[C, 3]`` (e.g. a fixed array; `scattering` the bodies around them),
    in dB (the mean over the tail's realisations)."""
    mics = mics.astype(objective.speech.dtype)
    if objective.keys is None:
        return _rendered_si_sdr_once(mics, objective, None, reference, scattering)
    return jnp.mean(jax.vmap(lambda key: _rendered_si_sdr_once(mics, objective, key, reference, scattering))(
        objective.keys))


def _rendered_si_sdr_once(mics: jax.Array, objective: RenderedObjective, key: jax.Array | None,
                          reference: int, scattering: Scatterers | None = None) -> jax.Array:
    from armear_jax.beamforming import apply_weights
    from armear_jax.covariance import masked_scms
    from armear_jax.masks import ideal_ratio_mask
    from armear_jax.metrics import si_sdr
    from armear_jax.stft import istft, stft

    speech, noise = _rendered_images(objective, mics, key, scattering)
    spec_x, spec_b = stft(speech), stft(noise)
    spec_y = spec_x + spec_b
    phi_xx, phi_bb = masked_scms(spec_y, ideal_ratio_mask(spec_x, spec_b))
    output = istft(apply_weights(mvdr_weights(phi_xx, phi_bb, reference), spec_y)[None], speech.shape[-1])[0]
    return si_sdr(output, speech[reference])


@dataclasses.dataclass(frozen=True)
class OptimiseConfig:
    """Multi-start Adam on ``-score + penalty_weight Σ hinge²`` (penalties in metres or radians).

    Attributes:
      starts: number of starts (the given ones first, then random poses within the limits).
      steps: Adam steps; learning_rate: on the unconstrained angles.
      penalty_weight: on squared clearance violations (m², rad²), against a score in dB.
      slack: extra clearance the penalties ask for beyond `Margins`, so the final check passes.
      face_in_view_deg: if set, the face must stay within this angle of the wrist camera's axis.
      seed: random starts.
      objective: the score maximised: "sinr" or "sdr" (`score_pose` on a `PoseScene`) or "rendered"
        (`rendered_si_sdr` on a `RenderedObjective`; slower, so usually a refinement from a few given starts).
    """

    starts: int = 16
    steps: int = 200
    learning_rate: float = 0.05
    penalty_weight: float = 3e4
    slack: float = 0.02
    face_in_view_deg: float | None = None
    seed: int = 0
    objective: str = "sinr"

    def __post_init__(self):
        if self.objective not in OPTIMISER_OBJECTIVES:
            raise ValueError(f"`objective` must be one of {OPTIMISER_OBJECTIVES}; got {self.objective!r}.")


class OptimisedPose(NamedTuple):
    """`q` ``[7]`` (None if no start ended safe), its `score` (dB), the `start` index, every start's final
    score and safety, the `trace` ``[steps, S]`` of scores, and the winner's `report`."""

    q: np.ndarray | None
    score: float
    start: int
    final_scores: np.ndarray
    safe: np.ndarray
    trace: np.ndarray
    report: SafetyReport | None


def _objective_score(arm: ArmModel, q: jax.Array, target, objective: str) -> jax.Array:
    """`score_pose` (a `PoseScene` target) or `rendered_si_sdr` (a `RenderedObjective`) at `q` ``[7]``."""
    if objective == "rendered":
        return rendered_si_sdr(arm, q, target, target.scene.reference)
    return score_pose(arm, q, target, objective=objective)


def _check_target(target, objective: str) -> None:
    wanted = RenderedObjective if objective == "rendered" else PoseScene
    if not isinstance(target, wanted):
        raise TypeError(f"objective {objective!r} scores a {wanted.__name__}; got a {type(target).__name__}.")


def _bounds(margin: float):
    lower, upper = joint_limits()
    limited = np.isfinite(lower)
    lower, upper = np.where(limited, lower, -1.0), np.where(limited, upper, 1.0)
    mid = np.where(limited, (lower + upper) / 2, 0.0)
    half = np.where(limited, (upper - lower) / 2 - margin, 1.0)
    return jnp.asarray(limited), jnp.asarray(mid, jnp.float32), jnp.asarray(half, jnp.float32)


def _to_q(z, limited, mid, half):
    return jnp.where(limited, mid + half * jnp.tanh(z), z)


def _to_z(q, limited, mid, half):
    return jnp.where(limited, jnp.arctanh(jnp.clip((q - mid) / half, -0.999, 0.999)), q)


def _penalty(arm, q, environment: Environment, margins: Margins, slack: float, face_cos: float | None):
    values = clearances(arm, q, environment)
    required = {"self": margins.self_collision, "table": margins.table, "walls": margins.walls,
                "standoff": margins.standoff, "workspace": 0.0}
    total = 0.0
    for kind, need in required.items():
        if kind in values:
            total = total + jnp.sum(jax.nn.relu(need + slack - values[kind]) ** 2)
    if face_cos is not None and environment.talker is not None:
        frames = forward_kinematics(arm, q)
        toward = jnp.asarray(environment.talker, q.dtype) - frames.color_position
        cosine = jnp.dot(frames.color_rotation[:, 2], toward) / jnp.linalg.norm(toward)
        total = total + jax.nn.relu(face_cos - cosine) ** 2
    return total


def optimise_pose(arm: ArmModel, scene, environment: Environment, initial=None,
                  margins: Margins = Margins(), config: OptimiseConfig = OptimiseConfig()) -> OptimisedPose:
    """Maximise `config.objective` from `initial` ``[S0, 7]`` poses (e.g. the paper's IK pose) plus random ones.

    `scene` is a `PoseScene` for the proxies or a `RenderedObjective` for "rendered". `environment.talker`
    should be the face (the stand-off is kept from it). Each start keeps its best iterate that meets every
    penalised clearance with the slack (its last one if none does); the best of those that pass `check_pose`
    is returned, `q` None when none does (then nothing may be deployed).
    """
    _check_target(scene, config.objective)
    limited, mid, half = _bounds(margins.joint + config.slack)
    initial = np.zeros((0, 7)) if initial is None else np.atleast_2d(np.asarray(initial, float))
    if initial.shape[1:] != (7,):
        raise ValueError(f"`initial` must be [S, 7] joint angles; got shape {initial.shape}.")
    extra = max(config.starts - initial.shape[0], 0)
    lower, upper = joint_limits()
    random = np.random.default_rng(config.seed).uniform(np.where(np.isfinite(lower), lower, -np.pi),
                                                         np.where(np.isfinite(upper), upper, np.pi), (extra, 7))
    starts = jnp.asarray(np.concatenate([initial, random])[: max(config.starts, initial.shape[0])], jnp.float32)
    face_cos = None if config.face_in_view_deg is None else float(np.cos(np.deg2rad(config.face_in_view_deg)))
    z0 = jax.vmap(lambda q: _to_z(q, limited, mid, half))(starts)
    with jax.numpy_dtype_promotion("standard"):  # optax mixes Python floats and int32 step counts
        zs, final, trace = _run_adam(arm, scene, environment, margins, config.slack, face_cos, config.learning_rate,
                                     config.penalty_weight, config.steps, config.objective, z0, limited, mid, half)
    qs = np.asarray(jax.vmap(lambda z: _to_q(z, limited, mid, half))(zs), float)
    final = np.asarray(final, float)
    reports = [check_pose(arm, q, environment, margins) for q in qs]
    safe = np.array([r.ok for r in reports])
    trace = np.asarray(trace)
    if not safe.any():
        return OptimisedPose(None, float("nan"), -1, final, safe, trace, None)
    best = int(np.argmax(np.where(safe, final, -np.inf)))
    return OptimisedPose(qs[best], float(final[best]), best, final, safe, trace, reports[best])


@functools.partial(jax.jit, static_argnames=("margins", "slack", "face_cos", "learning_rate",
                                             "penalty_weight", "steps", "objective"))
def _run_adam(arm, scene, environment, margins, slack, face_cos, learning_rate, penalty_weight, steps, objective, z0,
              limited, mid, half):
    """Adam from each start ``z0 [S, 7]``; returns each start's kept ``z [S, 7]`` and its score ``[S]`` (the best
    iterate with zero penalty, else the last), and the trace ``[steps, S]`` of scores."""
    optimiser = optax.adam(learning_rate)

    def loss(z):
        q = _to_q(z, limited, mid, half)
        score = _objective_score(arm, q, scene, objective)
        penalty = _penalty(arm, q, environment, margins, slack, face_cos)
        return -score + penalty_weight * penalty, (score, penalty)

    def keep(kept, z, score, ok):  # the best zero-penalty iterate so far; until one is seen, the latest
        kept_z, kept_score, feasible = kept
        take = ~feasible | (ok & (score > kept_score))
        return jnp.where(take, z, kept_z), jnp.where(take, score, kept_score), feasible | ok

    def one_start(z):
        def step(carry, _):
            z, state, kept = carry
            (_, (score, penalty)), grad = jax.value_and_grad(loss, has_aux=True)(z)
            kept = keep(kept, z, score, penalty == 0.0)
            grad = jnp.where(jnp.isfinite(grad), grad, 0.0)
            updates, state = optimiser.update(grad, state, z)
            return (optax.apply_updates(z, updates), state, kept), score

        kept = (z, jnp.asarray(-jnp.inf, z.dtype), jnp.asarray(False))
        (z, _, kept), scores = jax.lax.scan(step, (z, optimiser.init(z), kept), None, length=steps)
        _, (score, penalty) = loss(z)  # the last update's result, never evaluated in the loop
        kept_z, kept_score, _ = keep(kept, z, score, penalty == 0.0)
        return kept_z, kept_score, scores

    zs, final, traces = jax.vmap(one_start)(z0)
    return zs, final, traces.T
