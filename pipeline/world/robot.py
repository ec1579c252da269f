"""The arm's controller: damped-least-squares IK on a scratch MjData, minimum-jerk Cartesian moves
with the tool pointing down, and joint position servos stepping the physics."""

from __future__ import annotations

from collections.abc import Callable

import pipeline.world.gl  # noqa: F401  # isort: skip  (headless GL setup before mujoco)
import mujoco
import numpy as np

from pipeline.world.mjcf import ARM_JOINTS, GRIPPER_OPEN, TOUCH_SENSORS
from pipeline.world.recording import StateRecorder

# Joint angles of the home pose: shoulder, elbow and wrist pitches sum to pi, so the tool points down.
HOME = np.array([0.0, 0.5, 1.2, np.pi - 1.7, 0.0, 0.0])
TOOL_DOWN = np.array([0.0, 0.0, 1.0, 0.0])  # rotation by pi about world y: tool z -> world -z
MAX_IK_STEP = 0.25  # radians: largest joint change of one IK iteration (keeps DLS on its branch)
TRACKING_ITERATIONS = 2  # IK iterations per control step along a move (warm-started, small steps)
REACH_TOLERANCE = 0.004  # metres of IK position error beyond which a pose counts as unreachable


class Unreachable(RuntimeError):
    """A commanded pose lies outside the arm's workspace."""


def minimum_jerk(s: float) -> float:
    """Minimum-jerk time scaling of a normalised time s in [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


class Arm:
    """Servo-controlled 6-DOF arm with a parallel gripper; every control step is recorded."""

    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, recorder: StateRecorder, control_every: int
    ):
        self.model, self.data, self.recorder = model, data, recorder
        self.control_every = int(control_every)
        self.control_dt = model.opt.timestep * self.control_every
        joints = [model.joint(name) for name in ARM_JOINTS]
        self._qadr = np.array([j.qposadr[0] for j in joints])
        self._dadr = np.array([j.dofadr[0] for j in joints])
        self._lo, self._hi = model.jnt_range[[j.id for j in joints]].T
        self._finger_qadr = [model.joint(n).qposadr[0] for n in ("finger_left", "finger_right")]
        self._scratch = mujoco.MjData(model)
        self._jac = np.zeros((6, model.nv))  # position rows, then rotation rows
        self._err, self._solved, self._normal = np.zeros(6), np.zeros(6), np.zeros((6, 6))
        self.sites = {name: model.site(name).id for name in ("tcp", "tip", "ft_site")}
        self._touch_adr = np.array([model.sensor(n).adr[0] for n in TOUCH_SENSORS[:2]])
        self.q_cmd = HOME.copy()
        self.grip_cmd = GRIPPER_OPEN

    # --- state -----------------------------------------------------------------------------
    def go_home(self) -> None:
        """Place the arm at HOME with the gripper open (kinematically, before the first step)."""
        self.data.qpos[self._qadr] = HOME
        for adr in self._finger_qadr:
            self.data.qpos[adr] = GRIPPER_OPEN
        self.q_cmd, self.grip_cmd = HOME.copy(), GRIPPER_OPEN
        mujoco.mj_forward(self.model, self.data)
        self._apply()

    def site_pos(self, site: str) -> np.ndarray:
        return self.data.site_xpos[self.sites[site]].copy()

    def tip_force(self) -> float:
        """Normal force on the two fingertip touch sensors (N)."""
        return float(self.data.sensordata[self._touch_adr].sum())

    # --- kinematics -----------------------------------------------------------------------
    def _commanded_site_pos(self, site_id: int) -> np.ndarray:
        self._scratch.qpos[self._qadr] = self.q_cmd
        mujoco.mj_kinematics(self.model, self._scratch)
        return self._scratch.site_xpos[site_id].copy()

    def ik(self, target: np.ndarray, site: str, q0: np.ndarray, iterations: int) -> tuple[np.ndarray, float]:
        """Joint angles putting `site` at `target` with the tool down; returns (q, position error)."""
        m, scratch, sid = self.model, self._scratch, self.sites[site]
        q = q0.copy()
        err, solved, normal = self._err, self._solved, self._normal
        current, inverse, delta = np.zeros(4), np.zeros(4), np.zeros(4)
        for remaining in range(iterations, -1, -1):
            scratch.qpos[self._qadr] = q
            mujoco.mj_kinematics(m, scratch)
            err[:3] = target - scratch.site_xpos[sid]
            mujoco.mju_mat2Quat(current, scratch.site_xmat[sid])
            mujoco.mju_negQuat(inverse, current)
            mujoco.mju_mulQuat(delta, TOOL_DOWN, inverse)
            mujoco.mju_quat2Vel(err[3:], delta, 1.0)
            if remaining == 0 or err @ err < 1e-12:
                break
            mujoco.mj_comPos(m, scratch)
            mujoco.mj_jacSite(m, scratch, self._jac[:3], self._jac[3:], sid)
            jac = self._jac[:, self._dadr]
            np.matmul(jac, jac.T, out=normal)
            normal.flat[::7] += 1e-6  # damping on the diagonal
            mujoco.mju_cholFactor(normal, 0.0)
            mujoco.mju_cholSolve(solved, normal, err)
            step = jac.T @ solved
            largest = np.abs(step).max()
            if largest > MAX_IK_STEP:
                step *= MAX_IK_STEP / largest
            q = np.minimum(np.maximum(q + step, self._lo), self._hi)
        return q, float(np.sqrt(err[:3] @ err[:3]))

    def check_reachable(self, targets: list[np.ndarray], site: str) -> None:
        """Raise Unreachable when the straight path through `targets` leaves the workspace.

        Follows the path in short steps from the commanded pose, as a move would.
        """
        q = self.q_cmd
        position = self._commanded_site_pos(self.sites[site])
        for target in targets:
            target = np.asarray(target, float)
            for s in np.linspace(0.0, 1.0, 9)[1:]:
                q, error = self.ik(position + (target - position) * s, site, q, iterations=8)
            q, error = self.ik(target, site, q, iterations=30)
            position = target
            if error > REACH_TOLERANCE:
                raise Unreachable(
                    f"target {np.round(target, 3).tolist()} is out of reach ({error * 1000:.0f} mm off)"
                )

    # --- stepping -------------------------------------------------------------------------
    def _apply(self) -> None:
        self.data.ctrl[:6] = self.q_cmd
        self.data.ctrl[6] = self.grip_cmd

    def control_step(self, probe: Callable[[], None] | None = None) -> None:
        """Send the commands, advance one control period of physics, record the state."""
        self._apply()
        if probe is None:
            mujoco.mj_step(self.model, self.data, nstep=self.control_every)
        else:
            for _ in range(self.control_every):
                mujoco.mj_step(self.model, self.data)
                probe()
        self.recorder.sample()

    def wait(self, seconds: float, probe: Callable[[], None] | None = None) -> None:
        """Hold the current commands for `seconds`."""
        for _ in range(max(1, round(seconds / self.control_dt))):
            self.control_step(probe)

    def set_gripper(self, opening: float, seconds: float) -> None:
        """Command the finger joint position (0 closed, GRIPPER_OPEN open) and wait."""
        self.grip_cmd = float(opening)
        self.wait(seconds)

    def move(
        self, target: np.ndarray, seconds: float, site: str = "tcp", probe: Callable[[], None] | None = None
    ) -> None:
        """Minimum-jerk straight-line move of `site` to `target` (tool down) in `seconds`."""
        start = self._commanded_site_pos(self.sites[site])
        target = np.asarray(target, float)
        steps = max(1, round(seconds / self.control_dt))
        for k in range(1, steps + 1):
            waypoint = start + (target - start) * minimum_jerk(k / steps)
            self.q_cmd, _ = self.ik(waypoint, site, self.q_cmd, iterations=TRACKING_ITERATIONS)
            self.control_step(probe)

    def move_linear(
        self,
        target: np.ndarray,
        speed: float,
        site: str,
        stop: Callable[[], bool],
        probe: Callable[[], None] | None = None,
    ) -> bool:
        """Constant-speed straight line of `site` to `target`; returns True if `stop()` ended it early."""
        start = self._commanded_site_pos(self.sites[site])
        target = np.asarray(target, float)
        steps = max(1, round(np.linalg.norm(target - start) / speed / self.control_dt))
        for k in range(1, steps + 1):
            waypoint = start + (target - start) * (k / steps)
            self.q_cmd, _ = self.ik(waypoint, site, self.q_cmd, iterations=TRACKING_ITERATIONS)
            self.control_step(probe)
            if stop():
                return True
        return False

    def hold_here(self) -> None:
        """Command the joints to where they are now (stops pushing after a contact)."""
        self.q_cmd = self.data.qpos[self._qadr].copy()
