"""The two proxy objectives: a pose's predicted MVDR quality in dB from model SCMs (`score_pose`).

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
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from armear_jax.arm.kinematics import ArmModel, forward_kinematics
from armear_jax.beamforming import predicted_distortion
from armear_jax.numerics import safe_norm, solve_hermitian_pd
from armear_jax.pose_optimisation.expected import expected_sdr
from armear_jax.pose_optimisation.scene import PoseScene
from armear_jax.room.propagation import transfer_function
from armear_jax.room.scenes import arm_scatterers
from armear_jax.steering import SPEED_OF_SOUND

__all__ = ["score_pose", "score_poses", "proxy_of_positions", "OBJECTIVES"]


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


OBJECTIVES = ("sinr", "sdr", "expected")


def proxy_of_positions(mics: jax.Array, scene: PoseScene, objective: str = "sinr", **patterns) -> jax.Array:
    """The same score for any omni mics ``[C, 3]`` (e.g. a fixed array), in dB."""
    mics = mics.astype(scene.talker.dtype)
    if objective == "sinr":
        sinr = _sinr(scene, mics, **patterns)
        return jnp.sum(scene.speech_psd / jnp.sum(scene.speech_psd) * 10.0 * jnp.log10(sinr + 1e-12))
    if objective == "sdr":
        target, distortion, noise = predicted_distortion(*_model_scms(scene, mics, **patterns), scene.reference)
        return 10.0 * jnp.log10(jnp.sum(target) / (jnp.sum(distortion + noise) + 1e-12 * jnp.sum(target)))
    if objective == "expected":
        return expected_sdr(scene, mics, patterns.get("scattering"))
    raise ValueError(f"`objective` must be one of {OBJECTIVES}; got {objective!r}.")


def score_poses(arm: ArmModel, qs: jax.Array, scene: PoseScene, objective: str = "sinr") -> jax.Array:
    """`score_pose` of a batch ``[S, 7] -> [S]`` (vmapped, jitted)."""
    return _score_batch(arm, jnp.asarray(qs, arm.chain.body_pos.dtype), scene, objective)


@functools.partial(jax.jit, static_argnames=("objective",))
def _score_batch(arm, qs, scene, objective):
    return jax.vmap(lambda q: score_pose(arm, q, scene, objective=objective))(qs)
