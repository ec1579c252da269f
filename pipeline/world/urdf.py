"""A URDF of a MuJoCo model, so that MCAP viewers draw the robot and the objects.

Every MuJoCo body becomes a URDF link named after the body, attached to its parent body's link
(hinge → revolute, slide → prismatic, free/ball/several joints → floating, none → fixed). Geoms
become visuals (box, sphere, cylinder; a capsule is a cylinder with two spheres; a mesh its
bounding box; a plane a thin box). The recorder publishes parent→child transforms on /tf for the
bodies it samples and on /tf_static for the rest, using `RobotDescription.parents`.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from pipeline.poses import quat_to_rpy
from pipeline.types import WORLD_FRAME, RobotDescription

_HIDDEN_GEOM_GROUP = 3  # MuJoCo's viewer hides geom groups >= 3 by default
_PLANE_HALF_EXTENT = 1.0  # metres, for infinite planes
_PLANE_THICKNESS = 0.002


def body_name(model: mujoco.MjModel, body_id: int) -> str:
    """The body's MJCF name; the world body is WORLD_FRAME and unnamed bodies get `body<id>`."""
    if body_id == 0:
        return WORLD_FRAME
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body_id) or f"body{body_id}"


def _origin(position: np.ndarray, quaternion: np.ndarray) -> str:
    roll, pitch, yaw = quat_to_rpy(np.asarray(quaternion, dtype=float))
    x, y, z = (float(v) for v in position)
    return f'<origin xyz="{x:.6g} {y:.6g} {z:.6g}" rpy="{roll:.6g} {pitch:.6g} {yaw:.6g}"/>'


def _geometry_shapes(model: mujoco.MjModel, geom_id: int) -> list[tuple[str, np.ndarray]]:
    """URDF geometry elements of one geom with their offsets along the geom's z axis."""
    size = model.geom_size[geom_id]
    kind = model.geom_type[geom_id]
    centre = np.zeros(3)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return [(f'<sphere radius="{size[0]:.6g}"/>', centre)]
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return [(f'<sphere radius="{max(size):.6g}"/>', centre)]
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return [(f'<cylinder radius="{size[0]:.6g}" length="{2 * size[1]:.6g}"/>', centre)]
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        radius, half = size[0], size[1]
        sphere = f'<sphere radius="{radius:.6g}"/>'
        return [
            (f'<cylinder radius="{radius:.6g}" length="{2 * half:.6g}"/>', centre),
            (sphere, np.array([0.0, 0.0, half])),
            (sphere, np.array([0.0, 0.0, -half])),
        ]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return [('<box size="{:.6g} {:.6g} {:.6g}"/>'.format(*(2 * size[:3])), centre)]
    if kind == mujoco.mjtGeom.mjGEOM_PLANE:
        half_x = size[0] or _PLANE_HALF_EXTENT
        half_y = size[1] or _PLANE_HALF_EXTENT
        box = f'<box size="{2 * half_x:.6g} {2 * half_y:.6g} {_PLANE_THICKNESS:.6g}"/>'
        return [(box, np.array([0.0, 0.0, -_PLANE_THICKNESS / 2]))]
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        aabb = model.geom_aabb[geom_id]  # centre xyz, half sizes xyz in the geom frame
        return [('<box size="{:.6g} {:.6g} {:.6g}"/>'.format(*(2 * aabb[3:])), aabb[:3].copy())]
    return []  # height fields and others: not drawn


def _geom_rgba(model: mujoco.MjModel, geom_id: int) -> np.ndarray:
    material = model.geom_matid[geom_id]
    return model.mat_rgba[material] if material >= 0 else model.geom_rgba[geom_id]


def _visuals(model: mujoco.MjModel, body_id: int, link: str) -> list[str]:
    visuals: list[str] = []
    start, count = model.body_geomadr[body_id], model.body_geomnum[body_id]
    for geom_id in range(start, start + count) if start >= 0 else ():
        rgba = _geom_rgba(model, geom_id)
        if rgba[3] <= 0 or model.geom_group[geom_id] >= _HIDDEN_GEOM_GROUP:
            continue
        quaternion = model.geom_quat[geom_id]
        for shape, offset in _geometry_shapes(model, geom_id):
            rotated = np.empty(3)
            mujoco.mju_rotVecQuat(rotated, offset, quaternion)
            colour = " ".join(f"{c:.4g}" for c in rgba)
            material = f"{link}_geom{geom_id}_{len(visuals)}"
            visuals.append(
                f"    <visual>{_origin(model.geom_pos[geom_id] + rotated, quaternion)}"
                f"<geometry>{shape}</geometry>"
                f'<material name={quoteattr(material)}><color rgba="{colour}"/></material></visual>'
            )
    return visuals


def _link(name: str, visuals: list[str]) -> str:
    body = "\n" + "\n".join(visuals) + "\n  " if visuals else ""
    return f"  <link name={quoteattr(name)}>{body}</link>"


def _joint(model: mujoco.MjModel, body_id: int, link: str, parent: str) -> str:
    origin = _origin(model.body_pos[body_id], model.body_quat[body_id])
    count, first = model.body_jntnum[body_id], model.body_jntadr[body_id]
    kind, axis, limits = "fixed", "", ""
    name = f"{link}_joint"
    joint_type = int(model.jnt_type[first]) if count == 1 else None
    if joint_type in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, first) or name
        hinge = joint_type == int(mujoco.mjtJoint.mjJNT_HINGE)
        axis = '<axis xyz="{:.6g} {:.6g} {:.6g}"/>'.format(*model.jnt_axis[first])
        if model.jnt_limited[first]:
            kind = "revolute" if hinge else "prismatic"
            low, high = model.jnt_range[first]
            limits = f'<limit lower="{low:.6g}" upper="{high:.6g}" effort="1000" velocity="10"/>'
        else:
            kind = "continuous" if hinge else "prismatic"
            if not hinge:
                limits = '<limit lower="-10" upper="10" effort="1000" velocity="10"/>'
    elif count >= 1:
        kind = "floating"
    return (
        f"  <joint name={quoteattr(name)} type={quoteattr(kind)}>"
        f"<parent link={quoteattr(parent)}/><child link={quoteattr(link)}/>{origin}{axis}{limits}</joint>"
    )


def robot_description(model: mujoco.MjModel, data: mujoco.MjData | None = None) -> RobotDescription:
    """The URDF of `model`; rest poses come from `data` (or a fresh forward pass at qpos0)."""
    if data is None:
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
    names = [body_name(model, body_id) for body_id in range(model.nbody)]
    robot = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_MODEL, 0) or "scene"
    parts = [
        '<?xml version="1.0"?>',
        f"<robot name={quoteattr(robot)}>",
        _link(WORLD_FRAME, _visuals(model, 0, WORLD_FRAME)),
    ]
    parents: dict[str, str] = {}
    moving: set[str] = set()
    rest_poses = {WORLD_FRAME: np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])}
    for body_id in range(1, model.nbody):
        link = names[body_id]
        parent = names[model.body_parentid[body_id]]
        parents[link] = parent
        if model.body_jntnum[body_id] > 0 or parent in moving:
            moving.add(link)
        rest_poses[link] = np.concatenate([data.xpos[body_id], data.xquat[body_id]])
        parts.append(_link(link, _visuals(model, body_id, link)))
        parts.append(_joint(model, body_id, link, parent))
    parts.append("</robot>")
    return RobotDescription(
        urdf="\n".join(parts) + "\n", parents=parents, rest_poses=rest_poses, moving=frozenset(moving)
    )
