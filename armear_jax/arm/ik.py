"""Inverse kinematics on the MJX model: batched multi-start Levenberg-Marquardt.

The residual of a target frame (the end effector, or any mic site) is
``r(q) = [p(q) - p*, w (R(q) x-axes alignment)]``: position in metres and an orientation term in
metres per radian (``orientation_weight``). ``orientation="full"`` matches the whole rotation,
``"axis"`` only the frame's z-axis (mic 16's port axis or the tool axis, leaving the roll about
it free), ``"none"`` position only. Each step is
``Δq = -(JᵀJ + λ diag(JᵀJ + 1))⁻¹ Jᵀ r`` with J from `jax.jacfwd`, λ adapted on success, then
kept at λ ≥ 1e-4 (the 7-DoF arm is redundant, so JᵀJ is singular and float32 needs the floor), then
projected onto the joint limits (shrunk by `margin`) and the continuous joints wrapped to [-π, π).
Starts run in parallel with `jax.vmap`; the best is returned with a status, never an exception.
"""

from __future__ import annotations

import enum
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax.arm.gen3 import SHOULDER
from armear_jax.arm.kinematics import ArmModel, forward_kinematics, joint_limits

__all__ = ["IkStatus", "IkResult", "IkTarget", "solve_ik", "MAX_REACH"]

MAX_REACH = 1.03  # m: the shoulder (joint 2) to end-effector distance at full stretch (Vertical), plus the bracelet


class IkStatus(enum.IntEnum):
    """Outcome of `solve_ik`; the text says what to do."""

    SUCCESS = 0  # within tolerance
    NOT_CONVERGED = 1  # reachable in principle; try more starts, iterations or a better guess
    UNREACHABLE = 2  # beyond the arm's reach from the shoulder; move the target or the base


class IkTarget(NamedTuple):
    """Where the chosen frame should go (base frame)."""

    position: jax.Array  # [3] metres
    rotation: jax.Array  # [3, 3] (only its z column is used with orientation="axis")


class IkResult(NamedTuple):
    q: jax.Array  # [7] radians
    position_error: jax.Array  # [] metres
    rotation_error: jax.Array  # [] radians (angle between z-axes for "axis")
    status: jax.Array  # [] int, an IkStatus
    start: jax.Array  # [] index of the winning start


def _frame(arm: ArmModel, q: jax.Array, frame: str):
    frames = forward_kinematics(arm, q)
    if frame == "end_effector":
        return frames.end_effector_position, frames.end_effector_rotation
    if frame.startswith("mic_"):
        index = int(frame[4:]) - 1
        axis = frames.mic_axes[index]
        return frames.mic_positions[index], jnp.stack([jnp.zeros_like(axis), jnp.zeros_like(axis), axis], axis=1)
    raise ValueError(f"unknown IK frame {frame!r}; expected 'end_effector' or 'mic_NN' (1-based, e.g. 'mic_16').")


def _errors(position, rotation, target: IkTarget, orientation: str):
    position_error = jnp.linalg.norm(position - target.position)
    if orientation == "none":
        return position_error, jnp.zeros_like(position_error)
    if orientation == "axis":
        cosine = jnp.clip(jnp.dot(rotation[:, 2], target.rotation[:, 2]), -1.0, 1.0)
    else:
        cosine = jnp.clip((jnp.trace(target.rotation.T @ rotation) - 1.0) / 2.0, -1.0, 1.0)
    return position_error, jnp.arccos(cosine)


def _residual(arm, q, target: IkTarget, frame: str, orientation: str, weight: float) -> jax.Array:
    position, rotation = _frame(arm, q, frame)
    parts = [position - target.position]
    if orientation == "axis":
        parts.append(weight * (rotation[:, 2] - target.rotation[:, 2]))
    elif orientation == "full":
        parts.append(weight * (rotation - target.rotation).reshape(-1))
    return jnp.concatenate(parts)


def _project(q, lower, upper, continuous):
    wrapped = jnp.mod(q + jnp.pi, 2 * jnp.pi) - jnp.pi
    return jnp.where(continuous, wrapped, jnp.clip(q, lower, upper))


def solve_ik(
    arm: ArmModel,
    target: IkTarget,
    starts: jax.Array,
    frame: str = "end_effector",
    orientation: str = "full",
    orientation_weight: float = 0.1,
    iterations: int = 60,
    margin: float = 0.0,
    position_tolerance: float = 1e-3,
    rotation_tolerance: float = float(np.deg2rad(1.0)),
) -> IkResult:
    """Solve IK from several starts ``[S, 7]`` (the first is usually the caller's guess).

    Args:
      arm: the `ArmModel`.
      target: `IkTarget` in the base frame.
      starts: ``[S, 7]`` initial joint angles (radians), e.g. the paper's measured guess plus
        random reachable poses; they run in parallel.
      frame: ``"end_effector"`` or ``"mic_NN"``.
      orientation: ``"full"``, ``"axis"`` or ``"none"``.
      orientation_weight: metres per radian trading orientation against position.
      iterations: LM steps per start.
      margin: radians kept inside the joint limits.
      position_tolerance, rotation_tolerance: success thresholds (m, rad).

    Returns:
      `IkResult` of the best start; `status` says SUCCESS, NOT_CONVERGED or UNREACHABLE.
    """
    if orientation not in ("full", "axis", "none"):
        raise ValueError(f"`orientation` must be 'full', 'axis' or 'none'; got {orientation!r}.")
    starts = jnp.atleast_2d(starts)
    if starts.shape[-1] != 7:
        raise ValueError(f"`starts` must be [S, 7] joint angles; got shape {tuple(starts.shape)}.")
    _frame(arm, starts[0], frame)  # validates the frame name eagerly
    dtype = arm.chain.body_pos.dtype
    starts = starts.astype(dtype)
    target = IkTarget(jnp.asarray(target.position, dtype), jnp.asarray(target.rotation, dtype))
    lower, upper = joint_limits()
    continuous = jnp.asarray(~np.isfinite(upper))
    lower = jnp.asarray(np.where(np.isfinite(lower), lower + margin, -np.pi), dtype)
    upper = jnp.asarray(np.where(np.isfinite(upper), upper - margin, np.pi), dtype)
    residual = lambda q: _residual(arm, q, target, frame, orientation, orientation_weight)  # noqa: E731

    def one_start(q0):
        def step(carry, _):
            q, damping, cost = carry
            r = residual(q)
            jac = jax.jacfwd(residual)(q)
            hessian = jac.T @ jac
            scaled = hessian + damping * (jnp.diag(jnp.diag(hessian)) + jnp.eye(7, dtype=q.dtype))
            candidate = _project(q - jnp.linalg.solve(scaled, jac.T @ r), lower, upper, continuous)
            new_cost = jnp.sum(residual(candidate) ** 2)
            better = new_cost < cost
            q = jnp.where(better, candidate, q)
            damping = jnp.where(better, damping * 0.3, damping * 4.0)
            return (q, jnp.clip(damping, 1e-4, 1e6), jnp.where(better, new_cost, cost)), None

        q0 = _project(q0, lower, upper, continuous)
        init = (q0, jnp.asarray(1e-2, dtype), jnp.sum(residual(q0) ** 2))
        (q, _, cost), _ = jax.lax.scan(step, init, None, length=iterations)
        position, rotation = _frame(arm, q, frame)
        position_error, rotation_error = _errors(position, rotation, target, orientation)
        return q, cost, position_error, rotation_error

    qs, costs, position_errors, rotation_errors = jax.vmap(one_start)(starts)
    best = jnp.argmin(costs)
    shoulder = jnp.asarray(SHOULDER, dtype)
    reach = jnp.linalg.norm(target.position - shoulder)
    converged = (position_errors[best] <= float(position_tolerance)) & (
        rotation_errors[best] <= float(rotation_tolerance))
    status = jnp.where(converged, IkStatus.SUCCESS,
                       jnp.where(reach > MAX_REACH, IkStatus.UNREACHABLE, IkStatus.NOT_CONVERGED))
    return IkResult(qs[best], position_errors[best], rotation_errors[best], status, best)
