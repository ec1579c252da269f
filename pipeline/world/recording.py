"""Sampling the robot and object state at every control step into `pipeline.types.Trajectory`."""

from __future__ import annotations

import itertools

import pipeline.world.gl  # noqa: F401  # isort: skip  (headless GL setup before mujoco)
import mujoco
import numpy as np

from pipeline.types import Trajectory
from pipeline.world.mjcf import ARM_JOINTS, FINGER_JOINTS, LINKS, TOUCH_SENSORS


class StateRecorder:
    """Collects one sample per control step; `take()` returns and clears the samples so far."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, object_ids: list[str]):
        self.model, self.data = model, data
        self.joint_names = [*ARM_JOINTS, *FINGER_JOINTS]
        joints = [model.joint(name) for name in self.joint_names]
        self._qadr = np.array([j.qposadr[0] for j in joints])
        self._dadr = np.array([j.dofadr[0] for j in joints])
        self.body_names = [*LINKS, *object_ids]
        self._bodies = np.array([model.body(name).id for name in self.body_names])
        self._tcp = model.site("tcp").id
        self._ft = model.site("ft_site").id
        self._force = _sensor_slice(model, "wrist_force")
        self._torque = _sensor_slice(model, "wrist_torque")
        self._touch = np.array([model.sensor(name).adr[0] for name in TOUCH_SENSORS])
        widths = [1, len(joints), len(joints), len(joints), 7, 7 * len(self._bodies), 6, len(self._touch)]
        edges = np.cumsum([0, *widths])
        self._slices = [slice(int(a), int(b)) for a, b in itertools.pairwise(edges)]
        self._slices[0] = int(edges[0])  # time is a single column
        self._rows = np.empty((512, int(edges[-1])))
        self._count = 0
        self._quat = np.empty(4)

    def wrist_wrench_world(self) -> np.ndarray:
        """Wrist force/torque (6,) rotated from the sensor site into the world frame."""
        rot = self.data.site_xmat[self._ft].reshape(3, 3)
        sensordata = self.data.sensordata
        return np.concatenate([rot @ sensordata[self._force], rot @ sensordata[self._torque]])

    def sample(self) -> None:
        """Record the current state as one row (time, joints, tcp, bodies, wrench, touch)."""
        if self._count == len(self._rows):
            self._rows = np.concatenate([self._rows, np.empty_like(self._rows)])
        d, row, (t, q, v, e, ee, bodies, wrench, touch) = self.data, self._rows[self._count], self._slices
        row[t] = d.time
        row[q] = d.qpos[self._qadr]
        row[v] = d.qvel[self._dadr]
        row[e] = d.qfrc_actuator[self._dadr]
        row[ee][:3] = d.site_xpos[self._tcp]
        mujoco.mju_mat2Quat(self._quat, d.site_xmat[self._tcp])
        row[ee][3:] = self._quat
        poses = row[bodies].reshape(-1, 7)
        poses[:, :3] = d.xpos[self._bodies]
        poses[:, 3:] = d.xquat[self._bodies]
        row[wrench] = self.wrist_wrench_world()
        row[touch] = d.sensordata[self._touch]
        self._count += 1

    def take(self) -> Trajectory:
        """The samples since the last `take()` as a Trajectory (arrays share the first axis)."""
        rows = self._rows[: self._count].copy()
        self._count = 0
        t, q, v, e, ee, bodies, wrench, touch = self._slices
        return Trajectory(
            time=rows[:, t].copy(),
            joint_names=list(self.joint_names),
            qpos=rows[:, q],
            qvel=rows[:, v],
            effort=rows[:, e],
            ee_pose=rows[:, ee],
            body_names=list(self.body_names),
            body_poses=rows[:, bodies].reshape(len(rows), len(self.body_names), 7),
            wrist_wrench=rows[:, wrench],
            fingertip_touch=rows[:, touch],
        )


def _sensor_slice(model: mujoco.MjModel, name: str) -> slice:
    sensor = model.sensor(name)
    return slice(int(sensor.adr[0]), int(sensor.adr[0] + sensor.dim[0]))
