"""Search, then check by rendering: `search_pose`, `select_pose` and `perturbed_poses`.

No closed-form objective ranks held-out poses as the rendered SI-SDR does (`studies/pose_optimisation`), while
the rendered SI-SDR itself, averaged over a few late-reverberation draws, does. It is too slow to search with
(about 0.2 s per pose and draw on a 2-core CPU, and its gradient overfits the draws it sees), but fast enough to
*choose* among a few dozen candidates. So:

1. `optimise_pose` searches on the expected SDR (`EXPECTED_CONFIG`) from the paper's pose and random starts;
2. the candidates are the given poses (the paper's), every start's final pose and `perturbed_poses` around the
   given ones and the optimum: safe random neighbours, N(0, `scale`) rad per joint;
3. `select_pose` renders every candidate with the same `RenderedObjective` (R draws of the tail, a speech
   sample and a noise realisation of its own) and keeps the best safe one.

The given poses are always candidates, so the choice loses to them only by the objective's own sampling error.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax.arm.kinematics import ArmModel, forward_kinematics
from armear_jax.arm.safety import Environment, Margins, SafetyReport, check_pose
from armear_jax.pose_optimisation.optimiser import (
    EXPECTED_CONFIG,
    OptimiseConfig,
    optimise_pose,
)
from armear_jax.pose_optimisation.rendered import (
    RenderedObjective,
    rendered_objective,
    rendered_si_sdr,
)
from armear_jax.pose_optimisation.scene import PoseScene
from armear_jax.stft import SAMPLE_RATE

__all__ = [
    "SEARCH_PERTURBATIONS",
    "SEARCH_SCALE_RAD",
    "SELECTION_DRAWS",
    "SELECTION_SECONDS",
    "SelectedPose",
    "perturbed_poses",
    "search_pose",
    "select_pose",
    "selection_objective",
]

SEARCH_PERTURBATIONS = 24
"""Random neighbours `search_pose` adds (half around the given poses, half around the optimum)."""
SEARCH_SCALE_RAD = 0.35
"""Their spread per joint (rad)."""
SELECTION_DRAWS = 4
"""Late-reverberation draws the selection's rendered SI-SDR averages (4 draws of the tail rank held-out poses
as another 4 do with Spearman 0.90, `studies/pose_optimisation`)."""
SELECTION_SECONDS = 1.5
"""Seconds of speech the selection renders."""


def selection_objective(world_scene, pose: PoseScene, realisations: int = SELECTION_DRAWS,
                        seconds: float = SELECTION_SECONDS, seed: int = 0) -> RenderedObjective:
    """The `RenderedObjective` `select_pose` ranks with, for a `room.Scene`: `seconds` of *validation* speech
    (voices and texts no evaluation plays), a realisation of each noise kind that the scene does not play
    (``90_000 + 16 seed + k``), and `realisations` tail draws from PRNG keys ``80_000 + 100 seed + r``; the
    scene's order, tail, floors and scattering (`pose.realism`). Deterministic in `seed`."""
    from armear_jax.datasets import embedded_speech

    need, parts = int(seconds * SAMPLE_RATE), []
    for utterance in embedded_speech("validation"):
        parts.append(utterance.load())
        if sum(p.shape[0] for p in parts) >= need:
            break
    speech = np.concatenate(parts)
    return rendered_objective(world_scene, pose, speech, seconds=seconds, order=world_scene.order,
                              seed=80_000 + 100 * seed, realisations=realisations, noise_seed=90_000 + 16 * seed)


class SelectedPose(NamedTuple):
    """The chosen `q` ``[7]`` (None if no candidate is safe), its rendered `score` (dB), its `index` into
    `candidates` ``[M, 7]``, every candidate's `scores` ``[M]`` (NaN where unsafe and so not rendered), `safe`
    ``[M]``, the `labels` ``[M]`` saying where each came from ("given", "start", "perturbed"), and the
    winner's safety `report`."""

    q: np.ndarray | None
    score: float
    index: int
    candidates: np.ndarray
    scores: np.ndarray
    safe: np.ndarray
    labels: tuple[str, ...]
    report: SafetyReport | None


def face_in_view(arm: ArmModel, q, talker, max_deg: float | None) -> bool:
    """Whether the face `talker` ``[3]`` is within `max_deg` of the wrist camera's axis at pose `q` ``[7]``
    (True when either is None)."""
    if max_deg is None or talker is None:
        return True
    frames = forward_kinematics(arm, jnp.asarray(q, arm.chain.body_pos.dtype))
    toward = np.asarray(talker, float) - np.asarray(frames.color_position, float)
    axis = np.asarray(frames.color_rotation, float)[:, 2]
    return float(axis @ toward / np.linalg.norm(toward)) >= np.cos(np.deg2rad(max_deg))


def perturbed_poses(arm: ArmModel, centres, environment: Environment, count: int,
                    scale: float = SEARCH_SCALE_RAD, seed: int = 0, margins: Margins = Margins(),
                    face_in_view_deg: float | None = None, tries: int = 40) -> np.ndarray:
    """Up to `count` safe random neighbours ``[M, 7]`` of `centres` ``[S, 7]`` (radians), taken round-robin
    over the centres: each is a centre plus N(0, `scale`) per joint that passes `check_pose` (and keeps the
    face in view when `face_in_view_deg` is set), at most `tries` draws per neighbour. The same arguments give
    the same poses."""
    centres = np.atleast_2d(np.asarray(centres, float))
    if centres.ndim != 2 or centres.shape[1] != 7:
        raise ValueError(f"`centres` must be [S, 7] joint angles; got shape {centres.shape}.")
    if count < 0 or scale <= 0:
        raise ValueError(f"`count` must be >= 0 and `scale` > 0; got {count} and {scale}.")
    rng, out = np.random.default_rng(seed), []
    for _ in range(count * tries):
        if len(out) == count:
            break
        candidate = centres[len(out) % len(centres)] + rng.normal(0.0, scale, 7)
        if check_pose(arm, candidate, environment, margins).ok and face_in_view(
                arm, candidate, environment.talker, face_in_view_deg):
            out.append(candidate)
    return np.asarray(out, float).reshape(-1, 7)


def select_pose(arm: ArmModel, candidates, objective: RenderedObjective, environment: Environment,
                margins: Margins = Margins(), labels=None, batch: int = 8,
                face_in_view_deg: float | None = None) -> SelectedPose:
    """The best safe pose of `candidates` ``[M, 7]`` by `rendered_si_sdr` on `objective` (its mean over the
    objective's tail draws), rendered `batch` poses at a time. Unsafe candidates (and, with `face_in_view_deg`,
    those that lose the face) are not rendered; `q` is None when none is left."""
    candidates = np.atleast_2d(np.asarray(candidates, float))
    if candidates.ndim != 2 or candidates.shape[1] != 7 or candidates.shape[0] == 0:
        raise ValueError(f"`candidates` must be [M, 7] joint angles with M >= 1; got shape {candidates.shape}.")
    if not isinstance(objective, RenderedObjective):
        raise TypeError(f"`objective` must be a RenderedObjective; got a {type(objective).__name__}.")
    labels = tuple(labels) if labels is not None else ("given",) * len(candidates)
    if len(labels) != len(candidates):
        raise ValueError(f"`labels` must have one entry per candidate ({len(candidates)}); got {len(labels)}.")
    reports = [check_pose(arm, q, environment, margins) for q in candidates]
    safe = np.array([r.ok and face_in_view(arm, q, environment.talker, face_in_view_deg)
                     for r, q in zip(reports, candidates)])
    scores = np.full(len(candidates), np.nan)
    chosen = np.flatnonzero(safe)
    if chosen.size == 0:
        return SelectedPose(None, float("nan"), -1, candidates, scores, safe, labels, None)
    score = _rendered_batch()
    dtype = arm.chain.body_pos.dtype
    for lo in range(0, chosen.size, batch):
        index = chosen[lo:lo + batch]
        qs = np.concatenate([candidates[index], np.repeat(candidates[index[-1:]], batch - index.size, 0)])
        scores[index] = np.asarray(score(arm, jnp.asarray(qs, dtype), objective))[: index.size]
    best = int(chosen[np.argmax(scores[chosen])])
    return SelectedPose(candidates[best], float(scores[best]), best, candidates, scores, safe, labels, reports[best])


@functools.cache
def _rendered_batch():
    """`rendered_si_sdr` over a fixed-size batch of poses ``[B, 7] -> [B]``, jitted (one compilation per scene
    shape: padding the last batch keeps it)."""
    return jax.jit(jax.vmap(rendered_si_sdr, in_axes=(None, 0, None)))


def search_pose(arm: ArmModel, scene: PoseScene, objective: RenderedObjective, environment: Environment,
                initial=None, margins: Margins = Margins(), config: OptimiseConfig = EXPECTED_CONFIG,
                perturbations: int = SEARCH_PERTURBATIONS, scale: float = SEARCH_SCALE_RAD,
                seed: int = 0) -> tuple[SelectedPose, object]:
    """`optimise_pose` on `scene` (`config`, from `initial` ``[S0, 7]`` and random starts), then `select_pose`
    on `objective` among `initial`, every start's final pose and `perturbations` neighbours of `initial` and
    the optimum (module docstring). Returns the `SelectedPose` and the search's `OptimisedPose`."""
    initial = np.zeros((0, 7)) if initial is None else np.atleast_2d(np.asarray(initial, float))
    search = optimise_pose(arm, scene, environment, initial, margins, config)
    centres = [*initial] + ([] if search.q is None else [search.q])
    around = (perturbed_poses(arm, np.stack(centres), environment, perturbations, scale, seed, margins,
                              config.face_in_view_deg) if centres and perturbations else np.zeros((0, 7)))
    finals = search.finals[search.safe]
    candidates = np.concatenate([initial, finals, around])
    labels = ("given",) * len(initial) + ("start",) * len(finals) + ("perturbed",) * len(around)
    if len(candidates) == 0:
        return SelectedPose(None, float("nan"), -1, candidates.reshape(0, 7), np.zeros(0), np.zeros(0, bool), (),
                            None), search
    chosen = select_pose(arm, candidates, objective, environment, margins, labels,
                         face_in_view_deg=config.face_in_view_deg)
    return chosen, search
