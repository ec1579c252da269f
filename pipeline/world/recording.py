"""Sampling the robot and object state at every control step into `pipeline.types.Trajectory`."""

from __future__ import annotations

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
        self._rows: list[np.ndarray] = []

    def wrist_wrench_world(self) -> np.ndarray:
        """Wrist force/torque (6,) rotated from the sensor site into the world frame."""
        rot = self.data.site_xmat[self._ft].reshape(3, 3)
        sensordata = self.data.sensordata
        return np.concatenate([rot @ sensordata[self._force], rot @ sensordata[self._torque]])

    def sample(self) -> None:
        """Record the current state as one row (time, joints, tcp, bodies, wrench, touch)."""
        d = self.data
        tcp_quat = np.empty(4)
        mujoco.mju_mat2Quat(tcp_quat, d.site_xmat[self._tcp])
        self._rows.append(
            np.concatenate(
                [
                    [d.time],
                    d.qpos[self._qadr],
                    d.qvel[self._dadr],
                    d.qfrc_actuator[self._dadr],
                    d.site_xpos[self._tcp],
                    tcp_quat,
                    np.hstack([d.xpos[self._bodies], d.xquat[self._bodies]]).ravel(),
                    self.wrist_wrench_world(),
                    d.sensordata[self._touch],
                ]
            )
        )

    def take(self) -> Trajectory:
        """The samples since the last `take()` as a Trajectory (arrays share the first axis)."""
        j, b, k = len(self.joint_names), len(self.body_names), len(self._touch)
        rows = np.array(self._rows) if self._rows else np.zeros((0, 1 + 3 * j + 7 + 7 * b + 6 + k))
        self._rows = []
        cols = np.cumsum([1, j, j, j, 7, 7 * b, 6, k])
        time, qpos, qvel, effort, ee, bodies, wrench, touch, _ = np.split(rows, cols, axis=1)
        return Trajectory(
            time=time[:, 0].copy(),
            joint_names=list(self.joint_names),
            qpos=qpos,
            qvel=qvel,
            effort=effort,
            ee_pose=ee,
            body_names=list(self.body_names),
            body_poses=bodies.reshape(len(rows), b, 7),
            wrist_wrench=wrench,
            fingertip_touch=touch,
        )


def _sensor_slice(model: mujoco.MjModel, name: str) -> slice:
    sensor = model.sensor(name)
    return slice(int(sensor.adr[0]), int(sensor.adr[0] + sensor.dim[0]))
