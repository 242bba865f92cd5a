"""Forward kinematics in MJX: joint angles ``[7]`` -> mic positions ``[C, 3]`` and frames.

`ArmModel` holds the compiled MuJoCo model, its MJX twin and the indices of the mic sites,
tool frames and link capsules. `forward_kinematics` is pure: jit it, vmap it over ``[B, 7]``
and differentiate it; `build_arm(dtype=jnp.float64)` gives float64 when ``jax_enable_x64`` is on.
Close over the `ArmModel` in jitted functions (``jax.jit(lambda q: forward_kinematics(arm, q))``):
the model then compiles as constants, in seconds; passing it as a traced argument under
``vmap``/``jacfwd`` made XLA's CPU compile take minutes in our measurements.
"""

from __future__ import annotations

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from armear_jax._mjx import mjx

from armear_jax import _checks
from armear_jax.arm.gen3 import JOINTS, LINKS, gen3_mjcf
from armear_jax.arm.layout import MicLayout, default_layout

__all__ = ["ArmModel", "ArmFrames", "Chain", "build_arm", "forward_kinematics", "mic_positions", "joint_limits"]


class ArmFrames(NamedTuple):
    """Frames of one pose, all in the base frame (metres; rotation matrices map frame -> base)."""

    mic_positions: jax.Array  # [C, 3]
    mic_axes: jax.Array  # [C, 3] unit port axes
    end_effector_position: jax.Array  # [3]
    end_effector_rotation: jax.Array  # [3, 3]
    color_position: jax.Array  # [3] camera_color_frame (optical: x right, y down, z forward)
    color_rotation: jax.Array  # [3, 3]
    depth_position: jax.Array  # [3]
    depth_rotation: jax.Array  # [3, 3]
    capsule_start: jax.Array  # [L, 3] link capsule end points
    capsule_end: jax.Array  # [L, 3]


class Chain(eqx.Module):
    """The MuJoCo model's kinematic tree as arrays (bodies in MuJoCo's topological order).

    Attributes:
      body_pos: ``[nbody, 3]`` and body_rot ``[nbody, 3, 3]``: each body in its parent.
      site_pos: ``[nsite, 3]`` and site_rot ``[nsite, 3, 3]``: each site in its body.
      geom_pos: ``[ngeom, 3]`` and geom_rot ``[ngeom, 3, 3]``: each geom in its body.
      body_parent, body_qpos, site_body, geom_body: index tuples (static; -1 = no joint).
    """

    body_pos: jax.Array
    body_rot: jax.Array
    site_pos: jax.Array
    site_rot: jax.Array
    geom_pos: jax.Array
    geom_rot: jax.Array
    body_parent: tuple[int, ...] = eqx.field(static=True)
    body_qpos: tuple[int, ...] = eqx.field(static=True)
    site_body: tuple[int, ...] = eqx.field(static=True)
    geom_body: tuple[int, ...] = eqx.field(static=True)


def _chain(mj_model: mujoco.MjModel, dtype) -> Chain:
    def rotations(quats):
        out = np.zeros((len(quats), 9))
        for i, quat in enumerate(quats):
            mujoco.mju_quat2Mat(out[i], quat)
        return jnp.asarray(out.reshape(-1, 3, 3), dtype)

    body_qpos = []
    for b in range(mj_model.nbody):
        joints = [j for j in range(mj_model.njnt) if mj_model.jnt_bodyid[j] == b]
        if joints:
            (j,) = joints
            if mj_model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE or not np.allclose(mj_model.jnt_axis[j], [0, 0, 1]) \
                    or not np.allclose(mj_model.jnt_pos[j], 0):
                raise NotImplementedError("the chain kinematics supports hinge joints about z at the body origin only")
            body_qpos.append(int(mj_model.jnt_qposadr[j]))
        else:
            body_qpos.append(-1)
    return Chain(
        body_pos=jnp.asarray(mj_model.body_pos, dtype), body_rot=rotations(mj_model.body_quat),
        site_pos=jnp.asarray(mj_model.site_pos, dtype), site_rot=rotations(mj_model.site_quat),
        geom_pos=jnp.asarray(mj_model.geom_pos, dtype), geom_rot=rotations(mj_model.geom_quat),
        body_parent=tuple(int(p) for p in mj_model.body_parentid), body_qpos=tuple(body_qpos),
        site_body=tuple(int(b) for b in mj_model.site_bodyid), geom_body=tuple(int(b) for b in mj_model.geom_bodyid),
    )


def _rot_z(angle: jax.Array) -> jax.Array:
    c, s = jnp.cos(angle), jnp.sin(angle)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, -s, zero]), jnp.stack([s, c, zero]), jnp.stack([zero, zero, one])])


def _chain_kinematics(chain: Chain, q: jax.Array):
    """Body, site and geom frames ``(pos [n, 3], rot [n, 3, 3])`` of the serial tree at `q` (unrolled)."""
    positions, rotations = [jnp.zeros(3, q.dtype)], [jnp.eye(3, dtype=q.dtype)]
    for b in range(1, len(chain.body_parent)):
        parent = chain.body_parent[b]
        rot = rotations[parent] @ chain.body_rot[b]
        if chain.body_qpos[b] >= 0:
            rot = rot @ _rot_z(q[chain.body_qpos[b]])
        positions.append(positions[parent] + rotations[parent] @ chain.body_pos[b])
        rotations.append(rot)
    body_pos, body_rot = jnp.stack(positions), jnp.stack(rotations)

    def attached(bodies, pos, rot):
        idx = np.asarray(bodies)
        return body_pos[idx] + jnp.einsum("nij,nj->ni", body_rot[idx], pos), jnp.einsum("nij,njk->nik", body_rot[idx], rot)

    return attached(chain.site_body, chain.site_pos, chain.site_rot), attached(chain.geom_body, chain.geom_pos,
                                                                               chain.geom_rot)


class ArmModel(eqx.Module):
    """The Gen3 with a mic layout, as MuJoCo (host), MJX and chain (traced) models.

    Attributes:
      mjx_model: the `mjx.Model` (a pytree).
      chain: the same model's kinematic tree as arrays (`Chain`), for the fast path.
      mj_model: the C `mujoco.MjModel` (static; rendering, C-side checks).
      layout: the `MicLayout` (static).
      mic_sites, tool_sites, capsule_geoms: site and geom indices (static tuples).
      capsule_radius: ``[L]`` capsule radii in metres (static numpy).
    """

    mjx_model: mjx.Model
    chain: "Chain"
    mj_model: mujoco.MjModel = eqx.field(static=True)
    layout: MicLayout = eqx.field(static=True)
    mic_sites: tuple[int, ...] = eqx.field(static=True)
    tool_sites: tuple[int, int, int] = eqx.field(static=True)
    capsule_geoms: tuple[int, ...] = eqx.field(static=True)

    @property
    def capsule_radius(self) -> np.ndarray:
        return np.asarray(self.mj_model.geom_size[list(self.capsule_geoms), 0])


def _mic_site_xml(layout: MicLayout) -> dict[str, list[str]]:
    extras: dict[str, list[str]] = {}
    for i, (link, offset, axis) in enumerate(zip(layout.links, layout.offsets, layout.axes, strict=True)):
        extras.setdefault(link, []).append(
            f'<site name="mic_{i + 1:02d}" pos="{offset[0]:.17g} {offset[1]:.17g} {offset[2]:.17g}" '
            f'zaxis="{axis[0]:.17g} {axis[1]:.17g} {axis[2]:.17g}" size="0.006" rgba="1 0.3 0.1 1" group="1"/>'
        )
    return extras


def build_arm(layout: MicLayout | None = None, world_extras: list[str] | None = None, dtype=jnp.float32,
              asset_extras: list[str] | None = None, assets: dict[str, bytes] | None = None) -> ArmModel:
    """Compile the Gen3 model with a mic layout (default: `default_layout`) and optional scene XML
    (`world_extras` in the worldbody, `asset_extras` in ``<asset>``, `assets` the files they name)."""
    layout = default_layout() if layout is None else layout
    mj_model = mujoco.MjModel.from_xml_string(gen3_mjcf(_mic_site_xml(layout), world_extras,
                                                        asset_extras=asset_extras), assets or {})
    mjx_model = mjx.put_model(mj_model)
    mjx_model = jax.tree_util.tree_map(
        lambda x: x.astype(dtype) if isinstance(x, jax.Array) and jnp.issubdtype(x.dtype, jnp.floating) else x,
        mjx_model,
    )
    site = lambda name: mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_SITE, name)  # noqa: E731
    geom = lambda name: mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
    return ArmModel(
        mjx_model=mjx_model,
        chain=_chain(mj_model, dtype),
        mj_model=mj_model,
        layout=layout,
        mic_sites=tuple(site(f"mic_{i + 1:02d}") for i in range(layout.num_mics)),
        tool_sites=(site("end_effector_link"), site("camera_color_frame"), site("camera_depth_frame")),
        capsule_geoms=tuple(geom(f"{link.name}_capsule") for link in LINKS),
    )


def joint_limits(dtype=np.float64) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper position limits ``[7]`` in radians (±inf for the continuous joints).

    >>> lower, upper = joint_limits()
    >>> lower.shape, [bool(limited) for limited in np.isfinite(upper)]  # joints 2, 4 and 6 are limited
    ((7,), [False, True, False, True, False, True, False])
    """
    upper = np.array([np.inf if j.limit is None else j.limit for j in JOINTS], dtype)
    return -upper, upper


def forward_kinematics(arm: ArmModel, q: jax.Array, backend: str = "chain") -> ArmFrames:
    """Frames of the arm at joint angles `q` ``[7]`` (radians): mics, tool, cameras, capsules.

    Args:
      arm: the `ArmModel`.
      q: ``[7]`` joint angles in radians.
      backend: ``"mjx"`` runs `mjx.kinematics` on the MJX model; ``"chain"`` (default) runs the
        same model's tree as one unrolled chain of 3x3 products. Both read the one compiled
        model and agree with C MuJoCo to float precision (tested). On this 2-core CPU, MJX costs
        13-20 ms per pose and 1.3 s per Jacobian (it is built for accelerators); the chain costs
        tens of microseconds, which IK and pose optimisation need.

    Raises:
      ValueError: `q` is not ``[7]`` (batch with `jax.vmap`), or an unknown backend.

    >>> import jax.numpy as jnp, numpy as np
    >>> arm = build_arm()
    >>> q = jnp.asarray(np.random.default_rng(0).uniform(-1.0, 1.0, 7), jnp.float32)
    >>> frames = forward_kinematics(arm, q)
    >>> frames.mic_positions.shape, frames.end_effector_rotation.shape, frames.capsule_start.shape[1:]
    ((16, 3), (3, 3), (3,))
    >>> rotation = frames.end_effector_rotation
    >>> bool(jnp.allclose(rotation @ rotation.T, jnp.eye(3, dtype=rotation.dtype), atol=1e-5))  # a rotation
    True
    """
    _checks.check_rank(q, 1, "q", "[7] joint angles in radians (use jax.vmap for [B, 7])")
    _checks.check_axis(q, 0, 7, "q", "[7]", "Gen3 joints")
    m = arm.mjx_model
    q = q.astype(m.body_pos.dtype)
    if backend == "mjx":
        data = mjx.kinematics(m, mjx.make_data(m).replace(qpos=q))
        site_xpos, site_xmat, geom_xpos, geom_xmat = data.site_xpos, data.site_xmat, data.geom_xpos, data.geom_xmat
    elif backend == "chain":
        (site_xpos, site_xmat), (geom_xpos, geom_xmat) = _chain_kinematics(arm.chain, q)
    else:
        raise ValueError(f"unknown backend {backend!r}; expected 'chain' or 'mjx'.")
    sites = np.asarray(arm.mic_sites)
    ee, color, depth = arm.tool_sites
    geoms = np.asarray(arm.capsule_geoms)
    half = m.geom_size[geoms, 1][:, None]
    axis = geom_xmat[geoms][:, :, 2]
    centre = geom_xpos[geoms]
    return ArmFrames(
        mic_positions=site_xpos[sites],
        mic_axes=site_xmat[sites][:, :, 2],
        end_effector_position=site_xpos[ee],
        end_effector_rotation=site_xmat[ee],
        color_position=site_xpos[color],
        color_rotation=site_xmat[color],
        depth_position=site_xpos[depth],
        depth_rotation=site_xmat[depth],
        capsule_start=centre - half * axis,
        capsule_end=centre + half * axis,
    )


def mic_positions(arm: ArmModel, q: jax.Array) -> jax.Array:
    """Mic positions ``[C, 3]`` in the base frame at joint angles `q` ``[7]``.

    >>> import jax.numpy as jnp, numpy as np
    >>> arm = build_arm()
    >>> q = jnp.asarray(np.random.default_rng(0).uniform(-1.0, 1.0, 7), jnp.float32)
    >>> mics = mic_positions(arm, q)
    >>> mics.shape
    (16, 3)
    >>> turned = mic_positions(arm, q.at[0].add(0.5))  # the base joint turns the arm about z
    >>> bool(jnp.allclose(turned[:, 2], mics[:, 2], atol=1e-5))  # mic heights stay
    True
    """
    return forward_kinematics(arm, q).mic_positions
