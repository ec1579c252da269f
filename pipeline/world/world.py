"""The MuJoCo world the agent chats with: reset to a seeded scenario, execute skills, render frames."""

from __future__ import annotations

import pipeline.world.gl  # noqa: F401  # isort: skip  (headless GL setup; must precede the mujoco import)
import mujoco
import numpy as np

from pipeline.perception.vision import detect
from pipeline.types import SKILLS, CameraFrame, Scene, SceneObject, SkillResult
from pipeline.world.mjcf import ARM_JOINTS, CAMERA, FINGER_JOINTS, LINKS, build_mjcf
from pipeline.world.recording import StateRecorder
from pipeline.world.robot import Arm, Unreachable
from pipeline.world.scenario import Scenario, sample_scenario
from pipeline.world.skills import SkillFailure, SkillParams, Skills

SETTLE_S = 0.3  # physics time after reset for the objects to come to rest


class World:
    """One tabletop scene at a time; `reset(seed)` samples and builds it, `execute` runs a skill."""

    def __init__(self, world_params: dict, *, render: bool = True):
        try:
            self.timestep = float(world_params["timestep"])
            self.control_every = int(world_params["control_every"])
            self.width = int(world_params["camera_width"])
            self.height = int(world_params["camera_height"])
            self.cylinder_fraction = float(world_params["cylinder_fraction"])
            self.skill_params = SkillParams.from_params(world_params)
        except KeyError as missing:
            raise KeyError(f"params.yaml section 'world' lacks key {missing.args[0]!r}") from None
        self.render_frames = render
        self.model: mujoco.MjModel | None = None
        self.data: mujoco.MjData | None = None
        self.scene: Scene | None = None
        self.scenario: Scenario | None = None
        self.scene_frame: CameraFrame | None = None  # the frame vision described the scene from
        self.joint_names = [*ARM_JOINTS, *FINGER_JOINTS]
        self.link_names = list(LINKS)
        self._renderer: mujoco.Renderer | None = None
        self._calls = 0

    @property
    def sim_time(self) -> float:
        """Simulation seconds since the last reset."""
        return float(self.data.time) if self.data is not None else 0.0

    def reset(self, seed: int) -> Scene:
        """Sample the scenario of `seed`, build and settle it, and describe it through vision."""
        self.close()
        self.scenario = scenario = sample_scenario(seed, self.cylinder_fraction)
        mjcf = build_mjcf(scenario, self.timestep, self.width, self.height)
        self.model = mujoco.MjModel.from_xml_string(mjcf)
        self.data = mujoco.MjData(self.model)
        object_ids = [spec.object_id for spec in scenario.objects]
        self._recorder = StateRecorder(self.model, self.data, object_ids)
        self._arm = Arm(self.model, self.data, self._recorder, self.control_every)
        self._skills = Skills(self._arm, self.skill_params)
        self._arm.go_home()
        self._arm.wait(SETTLE_S)
        self.data.time = 0.0
        self._recorder.take()
        self._arm.ctrl_log.clear()
        self._calls = 0
        self._renderer = mujoco.Renderer(self.model, self.height, self.width)
        detections, rgb = detect(self.model, self.data, self._renderer, CAMERA, object_ids)
        self.scene_frame = CameraFrame(time=self.sim_time, rgb=rgb, camera=CAMERA)
        truths = {spec.object_id: spec for spec in scenario.objects}
        objects = tuple(
            SceneObject(
                object_id=det.object_id,
                name=det.name,
                colour=det.colour,
                shape=truths[det.object_id].shape,
                position=det.position,
                truth=truths[det.object_id].truth,
            )
            for det in detections
        )
        self.scene = Scene(
            seed=int(seed),
            instruction=scenario.instruction,
            target_material=scenario.target_material,
            target_id=scenario.target_id,
            objects=objects,
            mjcf=mjcf,
        )
        return self.scene

    def execute(self, skill: str, object_id: str) -> SkillResult:
        """Run `skill` on the object `object_id` under physics; failures are reported, not raised."""
        if self.scene is None:
            raise RuntimeError("World.execute called before World.reset")
        if skill not in SKILLS:
            raise ValueError(f"unknown skill {skill!r}; skills: {', '.join(SKILLS)}")
        obj = self.scene.by_id(object_id)
        rng = np.random.default_rng([self.scene.seed, 1, self._calls])  # noise per episode and call order
        self._calls += 1
        t_start = self.sim_time
        readings: dict[str, float] = {}
        in_container: bool | None = None
        failure = None
        try:
            if skill == "knock_on":
                readings = self._skills.knock_on(object_id)
            elif skill == "touch":
                readings = self._skills.touch(object_id, obj.truth.thermal_effusivity, rng)
            elif skill == "weigh":
                readings = self._skills.weigh(object_id, rng)
            else:
                readings, in_container = self._skills.pick_up(object_id)
        except (Unreachable, SkillFailure) as error:
            failure = str(error)
            if skill == "pick_up":
                in_container = False
        frames = [self.render()] if self.render_frames else []
        return SkillResult(
            skill=skill,
            object_id=object_id,
            motion_ok=failure is None,
            failure=failure,
            readings=readings,
            trajectory=self._recorder.take(),
            frames=frames,
            in_container=in_container,
            t_start=t_start,
            t_end=self.sim_time,
        )

    def render(self) -> CameraFrame:
        """The scene camera's RGB frame now."""
        if self._renderer is None:
            raise RuntimeError("World.render called before World.reset")
        self._renderer.update_scene(self.data, camera=CAMERA)
        return CameraFrame(time=self.sim_time, rgb=self._renderer.render().copy(), camera=CAMERA)

    @property
    def ctrl_log(self) -> list[np.ndarray]:
        """Every actuator command since reset, one per control step (for replaying bare physics)."""
        return self._arm.ctrl_log

    def close(self) -> None:
        """Free the renderer of the current scene."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
