"""Scene XML for the arm's world: floor, table, walls, a talker loudspeaker with a face poster,
a noise loudspeaker, and a fixed overview camera for pictures. Frames: the base frame."""

from __future__ import annotations

import numpy as np

from armear_jax.arm.safety import Environment

__all__ = ["scene_xml", "scene_assets", "build_scene", "OVERVIEW_CAMERA"]

# Overview camera: position, look-at point, vertical field of view (degrees).
OVERVIEW_CAMERA = ((1.5, -1.2, 1.1), (0.2, 0.0, 0.45), 45.0)


def _camera_xml() -> str:
    position, target, fovy = (np.asarray(v, float) if i < 2 else v for i, v in enumerate(OVERVIEW_CAMERA))
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    xy = " ".join(f"{v:.6f}" for v in np.concatenate([right, up]))
    return f'<camera name="overview" pos="{" ".join(f"{v:.6f}" for v in position)}" xyaxes="{xy}" fovy="{fovy}"/>'


def scene_xml(environment: Environment = Environment(), talker_yaw_deg: float | None = None,
              noise_position: tuple[float, float, float] | None = None, table_size=(0.6, 0.45)) -> list[str]:
    """World XML fragments for `build_arm(world_extras=...)`.

    The table top is at ``environment.table_z`` with the base at its centre; the talker's
    loudspeaker stands with its face poster centred on ``environment.talker``, facing
    `talker_yaw_deg` (default: toward the base); the noise loudspeaker is a box at `noise_position`.
    """
    e = environment
    table_height = e.table_z - e.floor_z
    parts = [
        f'<geom name="floor" type="plane" pos="0 0 {e.floor_z}" size="5 5 0.05" rgba="0.82 0.8 0.76 1"/>',
        f'<geom name="table" type="box" pos="0 0 {e.table_z - table_height / 2}" '
        f'size="{table_size[0]} {table_size[1]} {table_height / 2}" rgba="0.55 0.4 0.28 1"/>',
        _camera_xml(),
    ]
    (x0, y0, z0), (x1, y1, z1) = e.room_min, e.room_max
    cx, cy, cz = (x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2
    for name, pos, size in [("wall_-x", (x0 - 0.05, cy, cz), (0.05, (y1 - y0) / 2, (z1 - z0) / 2)),
                            ("wall_+x", (x1 + 0.05, cy, cz), (0.05, (y1 - y0) / 2, (z1 - z0) / 2)),
                            ("wall_-y", (cx, y0 - 0.05, cz), ((x1 - x0) / 2, 0.05, (z1 - z0) / 2)),
                            ("wall_+y", (cx, y1 + 0.05, cz), ((x1 - x0) / 2, 0.05, (z1 - z0) / 2))]:
        parts.append(f'<geom name="{name}" type="box" pos="{pos[0]} {pos[1]} {pos[2]}" '
                     f'size="{size[0]} {size[1]} {size[2]}" rgba="0.9 0.9 0.92 0.15" group="4"/>')
    if e.talker is not None:
        tx, ty, tz = e.talker
        yaw = np.arctan2(-ty, -tx) if talker_yaw_deg is None else np.deg2rad(talker_yaw_deg)
        stand = tz - e.floor_z
        parts.append(
            f'<body name="talker" pos="{tx} {ty} {tz}" euler="0 0 {yaw}">'
            f'<geom name="talker_speaker" type="box" pos="-0.08 0 -0.05" size="0.07 0.1 0.14" rgba="0.15 0.15 0.17 1"/>'
            f'<geom name="talker_stand" type="cylinder" pos="-0.08 0 {-stand / 2}" size="0.015 {stand / 2}" '
            f'rgba="0.3 0.3 0.3 1"/>'
            f'<geom name="face_poster" type="box" pos="0.0 0 0" size="0.005 0.105 0.14" material="talker_face"/>'
            f'<site name="talker_mouth" pos="0.01 0 -0.05" size="0.01" rgba="1 0 0 1" group="5"/></body>')
    if noise_position is not None:
        nx, ny, nz = noise_position
        parts.append(f'<body name="noise_source" pos="{nx} {ny} {nz}"><geom name="noise_speaker" type="box" '
                     f'size="0.12 0.12 0.2" rgba="0.6 0.1 0.1 1"/></body>')
    return parts


def scene_assets() -> tuple[list[str], dict[str, bytes]]:
    """``<asset>`` fragments and files for `scene_xml`: the talker's face poster (`studies.make_talker_poster`)."""
    from importlib import resources

    png = (resources.files("armear_jax") / "data" / "talker_face.png").read_bytes()
    xml = ['<texture name="talker_face" type="2d" file="talker_face.png"/>',
           '<material name="talker_face" texture="talker_face" texuniform="false" texrepeat="1 1"/>']
    return xml, {"talker_face.png": png}


def build_scene(environment: Environment = Environment(), talker_yaw_deg: float | None = None,
                noise_position=None, layout=None, distractors: list[str] | None = None):
    """The arm (`build_arm`) in its scene: floor, table, walls, the talker with its face poster, noise
    loudspeaker; `distractors` are extra worldbody XML fragments (e.g. boxes)."""
    from armear_jax.arm.kinematics import build_arm

    asset_xml, files = scene_assets()
    world = scene_xml(environment, talker_yaw_deg, noise_position) + list(distractors or [])
    return build_arm(layout, world, asset_extras=asset_xml, assets=files)
