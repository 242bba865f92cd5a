"""The safe multi-start pose optimiser: `optimise_pose`.

`optimise_pose` runs Adam on ``-score + penalties`` from several starts at once (`jax.vmap`):
joint limits by reparametrisation (``q = mid + half tanh z``), squared-hinge penalties on the
`arm.clearances` (self-collision, table, walls, floor, stand-off to the face, workspace) and,
optionally, on the face leaving the wrist camera's view. Each start keeps its best iterate with zero
penalty; the best of those that passes `arm.check_pose` is returned; never an unsafe pose. The score is a
proxy (`score_pose` on a `PoseScene`) or the rendered SI-SDR (`rendered_si_sdr` on a `RenderedObjective`).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from armear_jax.arm.kinematics import ArmModel, forward_kinematics, joint_limits
from armear_jax.arm.safety import Environment, Margins, SafetyReport, check_pose, clearances
from armear_jax.pose_optimisation.proxies import OBJECTIVES, score_pose
from armear_jax.pose_optimisation.rendered import RenderedObjective, rendered_si_sdr
from armear_jax.pose_optimisation.scene import PoseScene

__all__ = ["OPTIMISER_OBJECTIVES", "OptimiseConfig", "EXPECTED_CONFIG", "OptimisedPose", "optimise_pose"]

OPTIMISER_OBJECTIVES = (*OBJECTIVES, "rendered")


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


EXPECTED_CONFIG = OptimiseConfig(starts=8, steps=60, learning_rate=0.05, objective="expected")
"""The expected-SDR search: about 20x the cost of a proxy step, so fewer starts and steps (60 s on a 2-core CPU)."""


class OptimisedPose(NamedTuple):
    """`q` ``[7]`` (None if no start ended safe), its `score` (dB), the `start` index, every start's final
    score and safety, the `trace` ``[steps, S]`` of scores, the winner's `report`, and every start's kept
    pose `finals` ``[S, 7]``."""

    q: np.ndarray | None
    score: float
    start: int
    final_scores: np.ndarray
    safe: np.ndarray
    trace: np.ndarray
    report: SafetyReport | None
    finals: np.ndarray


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
        return OptimisedPose(None, float("nan"), -1, final, safe, trace, None, qs)
    best = int(np.argmax(np.where(safe, final, -np.inf)))
    return OptimisedPose(qs[best], float(final[best]), best, final, safe, trace, reports[best], qs)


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
