"""The rendered objective: `rendered_si_sdr`, the metric itself on a short utterance.

RIRs (images plus the renderer's diffuse tail in R fixed realisations), oracle-mask Souden MVDR in the STFT
domain, SI-SDR at the reference, averaged over the realisations. It is about a second per pose and gradient on
the CPU, so it refines a few poses the proxies found rather than searching from random starts.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from armear_jax.arm.kinematics import ArmModel, forward_kinematics
from armear_jax.beamforming import REFERENCE_MIC, mvdr_weights
from armear_jax.pose_optimisation.scene import PoseScene
from armear_jax.room import realism as _realism
from armear_jax.room.scattering import Scatterers
from armear_jax.room.scenes import arm_scatterers
from armear_jax.stft import SAMPLE_RATE

__all__ = ["RenderedObjective", "rendered_objective", "rendered_si_sdr", "rendered_si_sdr_of_positions"]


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
                       order: int = 6, tail: bool = True, seed: int = 0, realisations: int = 1,
                       noise_seed: int | None = None) -> RenderedObjective:
    """A `RenderedObjective` for a `room.Scene`: `seconds` of `speech`, its noises from `evaluation_noise` (each
    source's own realisation, as `room.render`; with `noise_seed`, realisation ``noise_seed + k`` of source k's
    kind instead, a sample of the noise that is not the one evaluated), the noise gain by the paper's rule on
    sub-array A (rendered the same way, first realisation).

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
    seeds = [s.seed if noise_seed is None else noise_seed + k for k, s in enumerate(world_scene.noises)]
    noises = jnp.asarray(np.stack([dry_noise(evaluation_noise(s.kind, n, seed), pose.realism)
                                   for s, seed in zip(world_scene.noises, seeds)]), jnp.float32)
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
