"""The expected-SDR objective: the oracle-mask MVDR's SDR as the renderer and the STFT make it, in closed form.

What the two fast proxies leave out and the rendered metric has (`studies/pose_optimisation`):
- the renderer's room: every image up to its order, faded out beyond the radius where that order is complete,
  and the stochastic diffuse tail that fades in there, with its expected energy (`room.tail_energy`) rather
  than Sabine's steady-state level;
- the STFT: a reflection that arrives δ after the frame's reference time is only partly coherent with it.
  For a source that is locally white within a bin, the frame of a copy delayed by δ correlates with the
  undelayed frame by the analysis window's normalised autocorrelation ``ρ(δ) = Σ_n w(n) w(n + δ) / Σ_n w(n)²``.
  Each path i to mic c (amplitude ``a_fci``, delay ``τ_ci``, ``δ_ci = τ_ci - τ_r0``, the direct path at the
  reference) is split into a coherent part ``ρ(δ_ci) a_fci e^{-j2πfτ_ci}``, summed into the rank-1 transfer
  function ``h_c``, and an incoherent rest of power ``(1 - ρ²) |a|²`` that keeps the path's own spatial
  signature and is uncorrelated with every other path:
  ``Φ(f) = s(f) [h_c h_cᴴ + Σ_i v_i v_iᴴ] + P_tail(f) Γ(f)``, ``v_ci = sqrt(1 - ρ_ci²) a_fci e^{-j2πfτ_ci}``.
  For one direct path and one echo this is the exact frame covariance; for more paths it replaces the
  cross terms ``ρ(δ_i - δ_j)`` by ``ρ(δ_i) ρ(δ_j)``;
- the arm's scattering (coherent, with the direct path) and, under a `Realism` with levels, the floors:
  self-noise white, room tone diffuse.

With ``Φ_XX`` (the talker) and ``Φ_BB`` (every noise, its tail, the floors) the Souden MVDR at the reference
mic leaves distortion ``(w - u)ᴴ Φ_XX (w - u)`` and residual noise ``wᴴ Φ_BB w``; the score is the broadband
``10 log10(Σ_f Φ_XX[r, r] / Σ_f (distortion + noise))``, the expected SDR against the reverberant image at the
reference, which the rendered oracle-mask SI-SDR measures. A C x C solve and an I-path outer product per bin.

Score it on a `PoseScene` of the renderer's order (`EXPECTED_ORDER`, 6; `pose_scene(..., order=EXPECTED_ORDER,
freqs=EXPECTED_BINS, directivity=True)`): at a low order the renderer's tail fades in a few ms after the direct
sound, and this model takes the whole tail as incoherent with the frame, so the tail's share dominates and the score
hardly moves with the pose (`tests/test_pose_optimisation.py` scores the talker's directivity at this order).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax.beamforming import predicted_distortion
from armear_jax.numerics import safe_sqrt
from armear_jax.pose_optimisation.scene import PoseScene
from armear_jax.room.fields import diffuse_coherence
from armear_jax.room.propagation import (
    _TAPER_WIDTH,
    _scattering_correction,
    band_partition,
    highpass_response,
    image_paths,
)
from armear_jax.room.shoebox import complete_radius
from armear_jax.stft import SAMPLE_RATE, StftConfig
from armear_jax.steering import SPEED_OF_SOUND

__all__ = ["window_coherence", "expected_scms", "expected_sdr"]


@functools.lru_cache(maxsize=4)
def _window_autocorrelation(config: StftConfig = StftConfig()) -> np.ndarray:
    """``ρ(δ)`` ``[n_fft + 1]`` at integer lags 0..n_fft: the analysis window's normalised autocorrelation."""
    w = np.asarray(config.window, float)
    full = np.correlate(w, w, mode="full")[w.size - 1:]  # lags 0..n_fft-1
    return np.append(full / full[0], 0.0)


def window_coherence(lag_samples: jax.Array, config: StftConfig = StftConfig()) -> jax.Array:
    """``ρ(|δ|)`` for lags ``[...]`` in samples (fractional, any sign): 1 at 0, 0 from a window length on.

    >>> import jax.numpy as jnp
    >>> rho = window_coherence(jnp.asarray([0.0, 128.0, -128.0, 600.0]))  # sqrt-Hann, 512 samples
    >>> [round(float(r), 3) for r in rho]
    [1.0, 0.755, 0.755, 0.0]
    """
    table = jnp.asarray(_window_autocorrelation(config), lag_samples.dtype)
    grid = jnp.arange(table.shape[0], dtype=lag_samples.dtype)
    return jnp.interp(jnp.abs(lag_samples), grid, table, right=0.0)


def _paths_at_bins(scene: PoseScene, source, axis, pattern, mics, scattering, origin):
    """Coherent transfer functions ``[F, C]`` and incoherent path vectors ``[F, C, I]`` of one source."""
    room, freqs = scene.room, jnp.asarray(scene.freqs, mics.dtype)
    paths = image_paths(room, source, mics, scene.order, source_pattern=pattern, source_axis=axis)
    radius = complete_radius(room, scene.order) - 2.0 * _TAPER_WIDTH
    taper = jax.nn.sigmoid((radius - paths.distance) / (0.25 * _TAPER_WIDTH))  # the renderer's fade-out
    weights = band_partition(freqs, paths.bands)  # [B, F]
    highpass = highpass_response(freqs, sample_rate=SAMPLE_RATE)  # [F]
    amplitude = jnp.einsum("bf,bci->fci", weights, paths.gain * (taper / paths.distance)[None])  # [F, C, I] real
    delay = paths.distance / SPEED_OF_SOUND  # [C, I] s
    rho = window_coherence((delay - origin) * SAMPLE_RATE)  # [C, I]
    phase = -2.0 * jnp.pi * freqs[:, None, None] * delay[None]
    unit = jax.lax.complex(jnp.cos(phase), jnp.sin(phase)) * highpass[:, None, None]  # [F, C, I]
    cast = lambda x: x.astype(unit.dtype)  # noqa: E731  (strict promotion: explicit casts)
    coherent = jnp.sum(cast(amplitude * rho[None]) * unit, axis=-1)  # [F, C]
    incoherent = cast(amplitude * safe_sqrt(jnp.maximum(1.0 - rho**2, 0.0))[None]) * unit  # grad-safe at ρ = 1
    if scattering is not None:
        correction = _scattering_correction(paths, mics, scattering, scene.order, scene.freqs, weights,
                                            SPEED_OF_SOUND)  # [F, C]
        coherent = coherent + correction * highpass[:, None] * cast(rho[None, :, 0])
    return coherent, incoherent


def expected_scms(scene: PoseScene, mics: jax.Array, scattering=None) -> tuple[jax.Array, jax.Array]:
    """The expected frame SCMs ``(Φ_XX, Φ_BB)``, each ``[F, C, C]``, for mics ``[C, 3]`` (module docstring).

    `scattering` (`room.Scatterers`): the arm's links at this pose. The tails' expected powers and the floors
    come from `scene` (`tail_speech`, `tail_noise`, `sensor`).
    """
    mics = mics.astype(scene.talker.dtype)
    dtype = mics.dtype
    direct = jnp.linalg.norm(scene.talker - mics[scene.reference]) / SPEED_OF_SOUND  # the frames' time origin
    gamma = diffuse_coherence(mics, jnp.asarray(scene.freqs, dtype))  # [F, C, C]
    outer = lambda h, v: (jnp.einsum("fc,fd->fcd", h, jnp.conj(h))  # noqa: E731
                          + jnp.einsum("fci,fdi->fcd", v, jnp.conj(v)))
    h, v = _paths_at_bins(scene, scene.talker, scene.talker_axis, scene.talker_pattern, mics, scattering, direct)
    cast = lambda x: x.astype(h.dtype)  # noqa: E731  (strict promotion: explicit casts)
    phi_xx = cast(scene.speech_psd.astype(dtype))[:, None, None] * outer(h, v) + cast(
        scene.tail_speech.astype(dtype)[:, None, None] * gamma)

    def noise_scm(position, axis, psd):
        g, u = _paths_at_bins(scene, position, axis, scene.noise_pattern, mics, scattering, direct)
        return cast(psd.astype(dtype))[:, None, None] * outer(g, u)

    noises = jax.vmap(noise_scm)(scene.noises, scene.noise_axes, scene.noise_psd)  # [K, F, C, C]
    white = scene.sensor.astype(dtype)[:, None, None] * jnp.eye(mics.shape[0], dtype=dtype)[None]
    phi_bb = jnp.sum(noises, axis=0) + cast(scene.tail_noise.astype(dtype)[:, None, None] * gamma + white)
    return phi_xx, phi_bb


def expected_sdr(scene: PoseScene, mics: jax.Array, scattering=None) -> jax.Array:
    """The expected broadband SDR (dB) of the MVDR at the scene's reference mic for mics ``[C, 3]``."""
    target, distortion, noise = predicted_distortion(*expected_scms(scene, mics, scattering), scene.reference)
    return 10.0 * jnp.log10(jnp.sum(target) / (jnp.sum(distortion + noise) + 1e-12 * jnp.sum(target)))
