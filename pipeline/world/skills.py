"""The four skills of the paper, executed by the arm under physics, each returning raw readings."""

from __future__ import annotations

import pipeline.world.gl  # noqa: F401  # isort: skip  (headless GL setup before mujoco)
import mujoco
import numpy as np

from pipeline.params import WorldParams
from pipeline.types import FailureKind, KnockReadings, PickReadings, TouchReadings, WeighReadings
from pipeline.world.mjcf import CONTAINER_INNER_HALF, CONTAINER_POS, CONTAINER_WALL_HEIGHT, GRIPPER_OPEN
from pipeline.world.robot import Arm

GRAVITY = 9.81
CLEARANCE = 0.10  # height above an object's top at which the tool travels to and from it
CARRY_HEIGHT = 0.17  # tcp height while carrying an object to the container
RELEASE_HEIGHT = 0.11  # tcp height at which an object is let go over the container
TRAVEL_SPEED = 0.4  # m/s average speed of moves between objects
CONTACT_N = 0.02  # touch sensor force (N) that counts as contact
SENSOR_TEMP_C, AMBIENT_C = 35.0, 22.0  # heated fingertip thermal sensor, objects at room temperature
SENSOR_EFFUSIVITY = 1000.0  # thermal effusivity of the fingertip sensor pad
SENSOR_TIME_CONSTANT_S = 0.15  # first-order response of the fingertip thermometer


class SkillFailure(RuntimeError):
    """The motion could not be completed; `kind` says how, the message in words."""

    def __init__(self, kind: FailureKind, message: str) -> None:
        super().__init__(message)
        self.kind = kind


class Skills:
    """Runs skills on the objects of one built world; readings are floats keyed by name."""

    def __init__(self, arm: Arm, params: WorldParams):
        self.arm, self.params = arm, params
        self.model, self.data = arm.model, arm.data

    # --- geometry helpers -----------------------------------------------------------------
    def _object(self, object_id: str) -> tuple[np.ndarray, float]:
        """Current centre and half height of an object."""
        body = self.data.body(object_id)
        geom = self.model.geom(f"{object_id}_geom")
        # geom size: box (hx, hy, hz); cylinder (radius, half height, unused)
        axis = 2 if int(geom.type[0]) == int(mujoco.mjtGeom.mjGEOM_BOX) else 1
        return body.xpos.copy(), float(geom.size[axis])

    def object_pos(self, object_id: str) -> np.ndarray:
        return self.data.body(object_id).xpos.copy()

    def _over(self, xy: np.ndarray, z: float) -> np.ndarray:
        return np.array([xy[0], xy[1], z])

    def _approach(self, centre: np.ndarray, z: float, site: str) -> None:
        """Travel at a safe height to above `centre`, then down to height `z` of `site`."""
        here = self.arm.site_pos(site)
        travel = max(here[2], centre[2] + CLEARANCE)
        if travel - here[2] > 0.005:
            self.arm.move(self._over(here, travel), 0.25, site)
        distance = float(np.linalg.norm(centre[:2] - here[:2]))
        self.arm.move(self._over(centre, travel), float(np.clip(distance / TRAVEL_SPEED, 0.3, 0.9)), site)
        self.arm.move(self._over(centre, z), 0.4, site)

    def _fingertip_above(
        self, object_id: str, above: float, below: float, settle_s: float
    ) -> tuple[np.ndarray, float]:
        """Close the fingers and bring the fingertip `above` m over the object's top, after checking
        that `below` m under the top is reachable too; returns the object's centre and top height."""
        centre, half = self._object(object_id)
        top = centre[2] + half
        self.arm.check_reachable([self._over(centre, top + above), self._over(centre, top - below)], "tip")
        self.arm.grip_cmd = 0.0
        self._approach(centre, top + above, "tip")
        self.arm.wait(settle_s)
        return centre, top

    # --- knock_on -------------------------------------------------------------------------
    def knock_on(self, object_id: str) -> KnockReadings:
        """Strike the object's top with the closed fingertips; impact speed and time, force, contact."""
        arm, p = self.arm, self.params
        centre, top = self._fingertip_above(object_id, above=0.03, below=0.01, settle_s=0.05)
        dt = self.model.opt.timestep
        tip = arm.sites["tip"]
        forces: list[float] = []
        heights: list[float] = []
        times: list[float] = []

        def probe() -> None:
            forces.append(arm.tip_force())
            heights.append(float(self.data.site_xpos[tip][2]))
            times.append(float(self.data.time))

        arm.move_linear(
            self._over(centre, top - 0.01),
            p.knock_speed,
            "tip",
            stop=lambda: forces[-1] > CONTACT_N,
            probe=probe,
        )
        arm.hold_here()  # stop pushing: the finger rebounds instead of resting on the object
        arm.move(self._over(centre, top + 0.03), 0.15, "tip", probe)
        arm.wait(0.05, probe)
        force = np.array(forces)
        touching = force > CONTACT_N
        if not touching.any():
            raise SkillFailure(FailureKind.NO_CONTACT, "the fingertip never touched the object")
        first = int(np.argmax(touching))
        last = first + int(np.argmin(touching[first:])) if not touching[first:].all() else len(force)
        z = np.array(heights)
        speed = (z[max(first - 3, 0)] - z[max(first - 1, 0)]) / (2 * dt) if first >= 3 else p.knock_speed
        return KnockReadings(
            impact_speed=float(speed),
            peak_force=float(force[first:last].max()),
            contact_time=float((last - first) * dt),
            impulse=float(force[first:last].sum() * dt),
            impact_time=times[first],
        )

    # --- touch ----------------------------------------------------------------------------
    def touch(self, object_id: str, truth_effusivity: float, rng: np.random.Generator) -> TouchReadings:
        """Press the top to a set force (stiffness), feel its temperature, stroke it (friction)."""
        arm, p = self.arm, self.params
        centre, top = self._fingertip_above(object_id, above=0.008, below=0.02, settle_s=0.1)
        tare = arm.recorder.wrist_wrench_world()[:3]
        samples: list[tuple[float, float]] = []
        tip = arm.sites["tip"]

        def probe() -> None:
            samples.append((arm.tip_force(), float(self.data.site_xpos[tip][2])))

        pressed = arm.move_linear(
            self._over(centre, top - 0.02),
            p.press_speed,
            "tip",
            stop=lambda: samples[-1][0] >= p.touch_force,
            probe=probe,
        )
        if not pressed:
            raise SkillFailure(FailureKind.NOT_PRESSED, f"could not press the object to {p.touch_force} N")
        arm.wait(0.1, probe)
        force, height = np.array(samples).T
        touching = force > CONTACT_N
        first = int(np.argmax(touching))
        contact_z = height[first - 1] if first > 0 else height[first]
        compression = max(float(contact_z - height[-1]), 1e-6)
        held_force = float(force[-1])
        contact_s = float(touching.sum() * self.model.opt.timestep)
        # Stroke sideways while pressed: tangential over normal force is the friction coefficient.
        start = arm.site_pos("tip")
        ratios: list[float] = []

        def stroke_probe() -> None:
            wrench = arm.recorder.wrist_wrench_world()[:3] - tare
            normal = arm.tip_force()
            if normal > 0.2 * p.touch_force:
                ratios.append(float(np.hypot(wrench[0], wrench[1]) / normal))

        arm.move_linear(
            start + np.array([0.0, p.stroke, 0.0]), 0.02, "tip", stop=lambda: False, probe=stroke_probe
        )
        contact_s += len(ratios) * self.model.opt.timestep
        arm.move(self._over(arm.site_pos("tip"), top + 0.05), 0.25, "tip")
        return TouchReadings(
            contact_force=held_force,
            compression_mm=compression * 1000.0,
            stiffness=held_force / compression,
            temperature_drop_c=thermal_drop(truth_effusivity, contact_s)
            + float(rng.normal(0, p.thermal_noise_c)),
            friction=float(np.median(ratios[len(ratios) // 2 :])) if ratios else float("nan"),
        )

    # --- grasping (weigh, pick_up) --------------------------------------------------------
    def _grasp(self, object_id: str) -> np.ndarray:
        """Open, descend around the object, close; returns the object centre it was grasped at."""
        arm = self.arm
        centre, _half = self._object(object_id)
        arm.check_reachable([self._over(centre, centre[2] + CLEARANCE), centre], "tcp")
        arm.grip_cmd = GRIPPER_OPEN
        self._approach(centre, centre[2], "tcp")
        arm.wait(0.1)
        return centre

    def _held(self, object_id: str, expected_z: float) -> bool:
        return abs(self.object_pos(object_id)[2] - expected_z) < 0.02

    def _mean_wrench(self, seconds: float) -> np.ndarray:
        forces: list[np.ndarray] = []
        recorder = self.arm.recorder
        self.arm.wait(seconds, probe=lambda: forces.append(recorder.wrist_wrench_world()[:3]))
        return np.mean(forces, axis=0)

    def weigh(self, object_id: str, rng: np.random.Generator) -> WeighReadings:
        """Lift the object, let it settle, read the vertical wrist force against the empty-hand tare."""
        arm, p = self.arm, self.params
        centre = self._grasp(object_id)
        tare = self._mean_wrench(0.1)
        arm.set_gripper(0.0, 0.25)
        lifted = centre + np.array([0.0, 0.0, p.weigh_lift])
        arm.move(lifted, 0.6)
        arm.wait(p.settle_s)
        loaded = self._mean_wrench(0.2)
        if not self._held(object_id, lifted[2]):
            raise SkillFailure(FailureKind.SLIPPED, "the object slipped out of the grasp")
        mass_g = abs(loaded[2] - tare[2]) / GRAVITY * 1000.0 + float(rng.normal(0.0, p.weight_noise_g))
        arm.move(centre + np.array([0.0, 0.0, 0.002]), 0.6)
        arm.set_gripper(GRIPPER_OPEN, 0.2)
        arm.move(centre + np.array([0.0, 0.0, CLEARANCE]), 0.4)
        return WeighReadings(mass_g=float(mass_g), lift_height=float(p.weigh_lift))

    def pick_up(self, object_id: str) -> tuple[PickReadings, bool]:
        """Grasp, carry and release over the container; returns readings and whether it rests inside."""
        arm = self.arm
        centre = self._grasp(object_id)
        drop = np.array([CONTAINER_POS[0], CONTAINER_POS[1], RELEASE_HEIGHT])
        arm.check_reachable([self._over(drop, CARRY_HEIGHT), drop], "tcp")
        arm.set_gripper(0.0, 0.25)
        arm.move(self._over(centre, CARRY_HEIGHT), 0.6)
        if not self._held(object_id, CARRY_HEIGHT):
            raise SkillFailure(FailureKind.SLIPPED, "the object slipped out of the grasp while lifting")
        arm.move(self._over(drop, CARRY_HEIGHT), 1.0)
        arm.move(drop, 0.4)
        if not self._held(object_id, RELEASE_HEIGHT):
            raise SkillFailure(FailureKind.DROPPED, "the object was dropped on the way to the container")
        arm.set_gripper(GRIPPER_OPEN, 0.3)
        arm.move(self._over(drop, CARRY_HEIGHT + 0.03), 0.4)
        arm.wait(0.2)
        pos = self.object_pos(object_id)
        inside = rests_inside(self.model, self.data, object_id)
        return PickReadings(final_x=float(pos[0]), final_y=float(pos[1]), final_z=float(pos[2])), inside


def thermal_drop(effusivity: float, contact_s: float) -> float:
    """Temperature drop (°C) of the heated fingertip after `contact_s` seconds on a material.

    The contact interface settles at the effusivity-weighted mean of sensor and object
    temperatures; the sensor approaches it with a first-order response.
    """
    interface = (SENSOR_EFFUSIVITY * SENSOR_TEMP_C + effusivity * AMBIENT_C) / (
        SENSOR_EFFUSIVITY + effusivity
    )
    return float((SENSOR_TEMP_C - interface) * (1.0 - np.exp(-contact_s / SENSOR_TIME_CONSTANT_S)))


def rests_inside(model: mujoco.MjModel, data: mujoco.MjData, object_id: str) -> bool:
    """True if the object lies within the container's walls, below their top, and is (nearly) at rest."""
    body = data.body(object_id)
    offset = body.xpos[:2] - np.asarray(CONTAINER_POS)
    half = float(model.geom_size[model.geom(f"{object_id}_geom").id][0])
    within = bool(np.all(np.abs(offset) <= CONTAINER_INNER_HALF - 0.5 * half))
    low = bool(body.xpos[2] < CONTAINER_WALL_HEIGHT)
    still = bool(np.linalg.norm(body.cvel[3:]) < 0.05)
    return within and low and still
