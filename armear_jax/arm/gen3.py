"""Our own MuJoCo model of the Kinova Gen3 7-DoF with the vision module.

Written from the facts in ``docs/gen3.md`` (official URDF V12 kinematics, Kortex hard
limits, link masses and centres of mass), not copied from the URDF or MuJoCo Menagerie; the
tests check it against both. Every revolute axis is the child frame's z. Joint origins are
``Trans(xyz) * Rx(r)`` with r in {π, ±π/2} (the URDF rounds these to 3.1416 and 1.5708).

Frames kept as bodies without joints: ``end_effector_link`` (the Kortex tool frame with no
tool), ``camera_color_frame`` and ``camera_depth_frame`` (optical frames: x right, y down, z
forward). The MuJoCo camera ``wrist_color`` looks along -z with y up, so its frame is the
colour frame turned by diag(1, -1, -1). Collision geometry is one capsule per link, sized like
the real actuators; inertias are those of solid cylinders of the capsule size (the URDF's
tensors are not in docs/gen3.md; kinematics do not depend on them).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["LINKS", "JOINTS", "Joint", "Link", "COLOR_INTRINSICS_640", "DEPTH_INTRINSICS_480", "NAMED_POSES_DEG",
           "SHOULDER", "gen3_mjcf"]

PI = math.pi


@dataclasses.dataclass(frozen=True)
class Joint:
    name: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    roll: float  # Rx of the joint origin, radians
    limit: float | None  # symmetric position limit in rad; None = continuous
    velocity: float  # rad/s


@dataclasses.dataclass(frozen=True)
class Link:
    name: str
    mass: float
    com: tuple[float, float, float]
    capsule_to: tuple[float, float, float]  # capsule from the link origin to this point (link frame)
    radius: float


# docs/gen3.md §1: origins, Kortex hard limits for joints 2/4/6 (128.9°, 147.8°, 120.3°), URDF velocities.
JOINTS = (
    Joint("joint_1", "base_link", "shoulder_link", (0.0, 0.0, 0.15643), PI, None, 1.3963),
    Joint("joint_2", "shoulder_link", "half_arm_1_link", (0.0, 0.005375, -0.12838), PI / 2, math.radians(128.9), 1.3963),
    Joint("joint_3", "half_arm_1_link", "half_arm_2_link", (0.0, -0.21038, -0.006375), -PI / 2, None, 1.3963),
    Joint("joint_4", "half_arm_2_link", "forearm_link", (0.0, 0.006375, -0.21038), PI / 2, math.radians(147.8), 1.3963),
    Joint("joint_5", "forearm_link", "spherical_wrist_1_link", (0.0, -0.20843, -0.006375), -PI / 2, None, 1.2218),
    Joint("joint_6", "spherical_wrist_1_link", "spherical_wrist_2_link", (0.0, 0.00017505, -0.10593), PI / 2,
          math.radians(120.3), 1.2218),
    Joint("joint_7", "spherical_wrist_2_link", "bracelet_link", (0.0, -0.10593, -0.00017505), -PI / 2, None, 1.2218),
)

# docs/gen3.md §1 link inertials (V12 vision URDF); capsules run from each link origin toward its child joint.
LINKS = (
    Link("base_link", 1.697, (-0.000648, -0.000166, 0.084487), (0.0, 0.0, 0.13), 0.055),
    Link("shoulder_link", 1.3773, (-2.3e-05, -0.010364, -0.07336), (0.0, 0.005375, -0.12838), 0.05),
    Link("half_arm_1_link", 1.1636, (-4.4e-05, -0.09958, -0.013278), (0.0, -0.21038, -0.006375), 0.045),
    Link("half_arm_2_link", 1.1636, (-4.4e-05, -0.006641, -0.117892), (0.0, 0.006375, -0.21038), 0.045),
    Link("forearm_link", 0.9302, (-1.8e-05, -0.075478, -0.015006), (0.0, -0.20843, -0.006375), 0.045),
    Link("spherical_wrist_1_link", 0.6781, (1e-06, -0.009432, -0.063883), (0.0, 0.00017505, -0.10593), 0.037),
    Link("spherical_wrist_2_link", 0.6781, (1e-06, -0.045483, -0.00965), (0.0, -0.10593, -0.00017505), 0.037),
    Link("bracelet_link", 0.5006, (-0.000281, -0.011402, -0.029798), (0.0, 0.0, -0.045), 0.045),
)

# joint 2's axis meets joint 1's at this point of the base frame (the arm's reach is measured from it)
SHOULDER = (0.0, 0.0, JOINTS[0].xyz[2] - JOINTS[1].xyz[2])
END_EFFECTOR = (0.0, 0.0, -0.061525)  # in bracelet_link, rotated Rx(π)
COLOR_IN_EE = (0.0, 0.05639, -0.00305)  # camera_color_frame in end_effector_link, rotated Rz(π)
DEPTH_IN_EE = (0.0275, 0.066, -0.00305)

# docs/gen3.md §4 default intrinsics (ros_kortex_vision): fx, fy, cx, cy, width, height.
COLOR_INTRINSICS_640 = (653.68229, 651.855994, 311.753415, 232.400954, 640, 480)
DEPTH_INTRINSICS_480 = (360.01333, 360.013366699, 243.87228, 137.9218444, 480, 270)


def _quat_rx(angle: float) -> str:
    return f"{math.cos(angle / 2):.17g} {math.sin(angle / 2):.17g} 0 0"


def _vec(v) -> str:
    return " ".join(f"{x:.17g}" for x in v)


def _inertial(link: Link) -> str:
    start, end = np.zeros(3), np.asarray(link.capsule_to)
    length = float(np.linalg.norm(end - start)) + 2 * link.radius
    r = link.radius
    axial = 0.5 * link.mass * r * r
    transverse = link.mass * (3 * r * r + length * length) / 12.0
    direction = (end - start) / max(np.linalg.norm(end - start), 1e-9)
    # diagonal inertia of a cylinder along `direction`, expressed in the link frame
    tensor = transverse * np.eye(3) + (axial - transverse) * np.outer(direction, direction)
    full = [tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2]]
    return f'<inertial pos="{_vec(link.com)}" mass="{link.mass}" fullinertia="{_vec(full)}"/>'


def _capsule(link: Link) -> str:
    return (f'<geom name="{link.name}_capsule" type="capsule" fromto="0 0 0 {_vec(link.capsule_to)}" '
            f'size="{link.radius}" class="collision"/>')


def _body(joint: Joint, link: Link, inner: str, extras: dict[str, list[str]]) -> str:
    limited = (f'limited="true" range="{-joint.limit:.17g} {joint.limit:.17g}"' if joint.limit is not None
               else 'limited="false"')
    return (f'<body name="{link.name}" pos="{_vec(joint.xyz)}" quat="{_quat_rx(joint.roll)}">'
            f'{_inertial(link)}<joint name="{joint.name}" axis="0 0 1" {limited}/>'
            f'{_capsule(link)}{"".join(extras.get(link.name, []))}{inner}</body>')


def _camera(name: str, intrinsics) -> str:
    """A MuJoCo camera with the pinhole `intrinsics` (fx, fy, cx, cy, W, H) of an optical frame."""
    fx, fy, cx, cy, width, height = intrinsics
    pitch = 6e-6  # nominal pixel pitch in m; MuJoCo needs a sensor size, only focal/pitch ratios matter
    # principal point as an offset from the image centre in MuJoCo's camera frame (x right, y up);
    # the image-row coordinate cy grows downward, hence H/2 - cy.
    return (f'<camera name="{name}" quat="0 1 0 0" resolution="{width} {height}" '
            f'sensorsize="{width * pitch:.9g} {height * pitch:.9g}" focalpixel="{fx} {fy}" '
            f'principalpixel="{width / 2 - cx:.9g} {height / 2 - cy:.9g}"/>')


def _tool_frames(extras: dict[str, list[str]]) -> str:
    camera = _camera("wrist_color", COLOR_INTRINSICS_640)
    color = (f'<body name="camera_color_frame" pos="{_vec(COLOR_IN_EE)}" quat="0 0 0 1">'
             f'<site name="camera_color_frame" size="0.005"/>{camera}{"".join(extras.get("camera_color_frame", []))}'
             f'</body>')
    depth = (f'<body name="camera_depth_frame" pos="{_vec(DEPTH_IN_EE)}" quat="0 0 0 1">'
             f'<site name="camera_depth_frame" size="0.005"/>{_camera("wrist_depth", DEPTH_INTRINSICS_480)}'
             f'{"".join(extras.get("camera_depth_frame", []))}</body>')
    return (f'<body name="end_effector_link" pos="{_vec(END_EFFECTOR)}" quat="0 1 0 0">'
            f'<site name="end_effector_link" size="0.005"/>{"".join(extras.get("end_effector_link", []))}'
            f'{color}{depth}</body>')


def gen3_mjcf(body_extras: dict[str, list[str]] | None = None, world_extras: list[str] | None = None,
              name: str = "armear_gen3", asset_extras: list[str] | None = None) -> str:
    """MJCF text of the arm.

    Args:
      body_extras: XML fragments to place inside a named body (any link, ``end_effector_link``
        or a camera frame), e.g. microphone sites.
      world_extras: XML fragments for the worldbody (floor, table, walls, loudspeakers).
      name: model name.
      asset_extras: XML fragments for the ``<asset>`` section (textures, materials).

    Returns:
      A complete MJCF document with the named poses Home, Retract and Vertical as keyframes.
    """
    extras = body_extras or {}
    unknown = set(extras) - {link.name for link in LINKS} - {"end_effector_link", "camera_color_frame",
                                                             "camera_depth_frame"}
    if unknown:
        raise ValueError(f"unknown bodies {sorted(unknown)}; expected link names of the Gen3 model.")
    inner = _tool_frames(extras)
    for joint, link in reversed(list(zip(JOINTS, LINKS[1:], strict=True))):
        inner = _body(joint, link, inner, extras)
    base = LINKS[0]
    world = "".join(world_extras or [])
    keyframes = "".join(
        f'<key name="{pose}" qpos="{_vec(np.deg2rad(deg))}"/>' for pose, deg in NAMED_POSES_DEG.items()
    )
    velocity = " ".join(f"{j.velocity}" for j in JOINTS)
    return f"""<mujoco model="{name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <custom><numeric name="joint_velocity_limit" data="{velocity}"/></custom>
  <default>
    <default class="collision"><geom contype="1" conaffinity="1" group="3" rgba="0.55 0.57 0.6 1"/></default>
  </default>
  <visual><global offwidth="1280" offheight="960"/><headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/></visual>
  <asset>{"".join(asset_extras or [])}</asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    {world}
    <body name="base_link">{_inertial(base)}{_capsule(base)}{"".join(extras.get(base.name, []))}{inner}</body>
  </worldbody>
  <keyframe>{keyframes}</keyframe>
</mujoco>"""


# docs/gen3.md §3: SRDF / Menagerie named poses, degrees.
NAMED_POSES_DEG = {
    "home": (0.0, 15.0, 180.0, -130.0, 0.0, 55.0, 90.0),
    "retract": (0.0, -20.0, 180.0, -146.0, 0.0, -50.0, 90.0),
    "vertical": (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
}
