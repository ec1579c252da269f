"""The transform tree of an episode record: which frame goes on /tf_static, which on /tf, and
the parent→child poses that TFMessages carry.

Every frame is published on exactly one topic: a link that cannot move (no joint on it or on
an ancestor, `RobotDescription.moving`) once on /tf_static at t = 0; every other link and
object on /tf, at its rest pose at t = 0 and at every sample of a skill. Without a robot
description the objects hang from the world frame on /tf.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.poses import IDENTITY_POSE, relative_pose
from pipeline.record.topics import TF, TF_STATIC, Topic
from pipeline.types import WORLD_FRAME, RobotDescription, Scene, Trajectory

Edge = tuple[str, str]  # (parent frame, child frame)


@dataclass(frozen=True)
class Transforms:
    """Edges on one topic and their child-in-parent poses (T, E, 7), xyz + wxyz."""

    topic: Topic
    edges: list[Edge]
    poses: np.ndarray


def scene_transforms(scene: Scene) -> list[Transforms]:
    """The transforms at t = 0: static links on /tf_static, the rest on /tf."""
    robot = scene.robot
    if robot is None:
        edges = [(WORLD_FRAME, obj.object_id) for obj in scene.objects]
        poses = np.array([[*obj.position, *IDENTITY_POSE[3:]] for obj in scene.objects])
        return [Transforms(TF, edges, poses[None])]
    groups: dict[Topic, list[str]] = {TF_STATIC: [], TF: []}
    for link in robot.parents:
        groups[TF if link in robot.moving else TF_STATIC].append(link)
    return [
        Transforms(
            topic, [(robot.parents[link], link) for link in links], robot.relative_rest_poses(links)[None]
        )
        for topic, links in groups.items()
        if links
    ]


def trajectory_transforms(robot: RobotDescription | None, trajectory: Trajectory) -> Transforms:
    """/tf of one skill's samples: every sampled frame that can move, in its parent's frame.

    Children of the world frame keep their world poses; a parent that is not sampled is taken
    at its rest pose.
    """
    names = trajectory.body_names
    poses = np.asarray(trajectory.body_poses, dtype=np.float64)
    parents = robot.parents if robot else {}
    moving = [k for k, name in enumerate(names) if robot is None or name in robot.moving]
    edges = [(parents.get(names[k], WORLD_FRAME), names[k]) for k in moving]
    local = poses[:, moving]
    nested = [j for j, (parent, _) in enumerate(edges) if parent != WORLD_FRAME]
    if nested:
        column = {name: k for k, name in enumerate(names)}
        nested_parents = [edges[j][0] for j in nested]
        parent_poses = poses[:, [column.get(parent, 0) for parent in nested_parents]]
        for j, parent in enumerate(nested_parents):
            if parent not in column:
                parent_poses[:, j] = robot.rest_poses[parent]
        local[:, nested] = relative_pose(parent_poses, local[:, nested])
    return Transforms(TF, edges, local)
