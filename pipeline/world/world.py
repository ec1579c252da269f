"""The MuJoCo world the agent chats with: reset to a seeded scenario, execute skills, render frames."""

from __future__ import annotations

import pipeline.world.gl  # noqa: F401  # isort: skip  (headless GL setup; must precede the mujoco import)
import mujoco
import numpy as np

from pipeline.params import WorldParams
from pipeline.types import (
    SKILLS,
    CameraFrame,
    CameraView,
    FailureKind,
    ObjectPixels,
    Readings,
    Skill,
    SkillResult,
)
from pipeline.world.camera import object_pixels
from pipeline.world.mjcf import ARM_JOINTS, CAMERA, FINGER_JOINTS, LINKS, build_mjcf
from pipeline.world.offscreen import OffscreenRenderer
from pipeline.world.recording import StateRecorder
from pipeline.world.robot import Arm, Unreachable
from pipeline.world.scenario import ObjectSpec, Scenario, sample_scenario
from pipeline.world.skills import SkillFailure, Skills
from pipeline.world.urdf import RobotDescription, robot_description

SETTLE_S = 0.3  # physics time after reset for the objects to come to rest


class World:
    """One tabletop scene at a time; `reset(seed)` samples and builds it, `execute` runs a skill."""

    def __init__(self, params: WorldParams, *, render: bool = True):
        self.params = params
        self.render_frames = render
        self.model: mujoco.MjModel | None = None
        self.data: mujoco.MjData | None = None
        self.scenario: Scenario | None = None
        self.mjcf = ""
        self.joint_names = [*ARM_JOINTS, *FINGER_JOINTS]
        self.link_names = list(LINKS)
        self._renderer: OffscreenRenderer | None = None  # one GL context for every scene
        self._calls = 0

    @property
    def sim_time(self) -> float:
        """Simulation seconds since the last reset."""
        return float(self.data.time) if self.data is not None else 0.0

    def reset(self, seed: int) -> Scenario:
        """Sample the scenario of `seed`, build it and let it settle; the clock restarts at 0."""
        p = self.params
        self.scenario = scenario = sample_scenario(seed, p.cylinder_fraction, p.objects)
        self.mjcf = build_mjcf(scenario, p.timestep, p.camera_width, p.camera_height)
        self.model = mujoco.MjModel.from_xml_string(self.mjcf)
        self.data = mujoco.MjData(self.model)
        object_ids = [spec.object_id for spec in scenario.objects]
        self._recorder = StateRecorder(self.model, self.data, object_ids)
        self._arm = Arm(self.model, self.data, self._recorder, p.control_every)
        self._skills = Skills(self._arm, p)
        self._arm.go_home()
        self._arm.wait(SETTLE_S)
        self.data.time = 0.0
        self._recorder.take()
        self._calls = 0
        if self._renderer is None:
            self._renderer = OffscreenRenderer(p.camera_width, p.camera_height)
        self._renderer.bind(self.model)
        return scenario

    def camera_view(self) -> CameraView:
        """The scene camera's RGB frame now, with each object's pixels and their world points."""
        renderer = self._require_renderer()
        frame = self._frame(renderer)
        objects = tuple(
            ObjectPixels(spec.object_id, spec.shape, mask, points)
            for spec, (mask, points) in zip(
                self._objects(),
                object_pixels(self.model, self.data, renderer, CAMERA, self._ids()),
                strict=True,
            )
        )
        return CameraView(frame=frame, objects=objects)

    def robot_description(self) -> RobotDescription:
        """The URDF of the current scene and its kinematic tree, for recorders and viewers."""
        if self.model is None:
            raise RuntimeError("World.robot_description called before World.reset")
        return robot_description(self.model, self.data)

    def execute(self, skill: Skill, object_id: str) -> SkillResult:
        """Run `skill` on the object `object_id` under physics; failures are reported, not raised."""
        if self.scenario is None:
            raise RuntimeError("World.execute called before World.reset")
        if skill not in SKILLS:
            raise ValueError(f"unknown skill {skill!r}; skills: {', '.join(SKILLS)}")
        skill = Skill(skill)
        spec = self._object(object_id)
        rng = np.random.default_rng([self.scenario.seed, 1, self._calls])  # noise per episode and call order
        self._calls += 1
        t_start = self.sim_time
        readings: Readings | None = None
        in_container: bool | None = None
        failure: tuple[FailureKind, str] | None = None
        try:
            if skill is Skill.KNOCK_ON:
                readings = self._skills.knock_on(object_id)
            elif skill is Skill.TOUCH:
                readings = self._skills.touch(object_id, spec.truth.thermal_effusivity, rng)
            elif skill is Skill.WEIGH:
                readings = self._skills.weigh(object_id, rng)
            else:
                readings, in_container = self._skills.pick_up(object_id)
        except Unreachable as error:
            failure = (FailureKind.UNREACHABLE, str(error))
        except SkillFailure as error:
            failure = (error.kind, str(error))
        if failure is not None and skill is Skill.PICK_UP:
            in_container = False
        frames = [self.render()] if self.render_frames else []
        return SkillResult(
            skill=skill,
            object_id=object_id,
            failure_kind=failure[0] if failure else None,
            failure=failure[1] if failure else None,
            readings=readings,
            trajectory=self._recorder.take(),
            frames=frames,
            in_container=in_container,
            t_start=t_start,
            t_end=self.sim_time,
        )

    def render(self) -> CameraFrame:
        """The scene camera's RGB frame now."""
        return self._frame(self._require_renderer())

    def close(self) -> None:
        """Free the renderer (a later reset makes a new one)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _frame(self, renderer: OffscreenRenderer) -> CameraFrame:
        return CameraFrame(time=self.sim_time, rgb=renderer.rgb(self.data, CAMERA), camera=CAMERA)

    def _require_renderer(self) -> OffscreenRenderer:
        if self._renderer is None:
            raise RuntimeError("the world has no scene to render: call World.reset first")
        return self._renderer

    def _objects(self) -> tuple[ObjectSpec, ...]:
        assert self.scenario is not None
        return self.scenario.objects

    def _ids(self) -> list[str]:
        return [spec.object_id for spec in self._objects()]

    def _object(self, object_id: str) -> ObjectSpec:
        for spec in self._objects():
            if spec.object_id == object_id:
                return spec
        raise KeyError(f"no object with id {object_id!r}; ids: {', '.join(self._ids())}")
