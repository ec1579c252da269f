"""Synthetic episodes for exercising the recorder without the real world or agent.

A small MJCF (two-joint arm with a slide gripper, a table, three free blocks) is posed
kinematically along made-up joint trajectories, so body poses, joint states and sensor arrays
have the shapes and sizes a real episode has. Used by the recorder's tests and benchmark only.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from pipeline.types import (
    CameraFrame,
    EpisodeOutcome,
    Feedback,
    GroundTruth,
    LLMCall,
    Scene,
    SceneObject,
    SkillResult,
    Trajectory,
    Turn,
)

SCENE_MJCF = """
<mujoco model="synthetic_scene">
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="table" pos="0.5 0 0.2">
      <geom type="box" size="0.3 0.4 0.02" rgba="0.6 0.4 0.2 1"/>
    </body>
    <body name="base" pos="0 0 0.1">
      <geom type="cylinder" size="0.06 0.1" rgba="0.3 0.3 0.3 1"/>
      <body name="link1" pos="0 0 0.1">
        <joint name="shoulder" type="hinge" axis="0 0 1" range="-3 3"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" rgba="0.9 0.5 0.1 1"/>
        <body name="link2" pos="0.3 0 0">
          <joint name="elbow" type="hinge" axis="0 1 0" range="-2 2"/>
          <geom type="box" pos="0.1 0 0" size="0.1 0.02 0.02" rgba="0.2 0.5 0.9 1"/>
          <body name="finger" pos="0.2 0 0">
            <joint name="grip" type="slide" axis="0 1 0" range="0 0.04"/>
            <geom type="sphere" size="0.02" rgba="0.1 0.1 0.1 1"/>
          </body>
        </body>
      </body>
    </body>
    <body name="obj0" pos="0.45 -0.2 0.245">
      <freejoint/><geom type="box" size="0.025 0.025 0.025" rgba="1 1 0 1"/>
    </body>
    <body name="obj1" pos="0.45 0.0 0.245">
      <freejoint/><geom type="box" size="0.025 0.025 0.025" rgba="0 0 1 1"/>
    </body>
    <body name="obj2" pos="0.45 0.2 0.245">
      <freejoint/><geom type="box" size="0.025 0.025 0.025" rgba="0 1 0 1"/>
    </body>
  </worldbody>
</mujoco>
"""

JOINTS = ["shoulder", "elbow", "grip"]
BODIES = ["link1", "link2", "finger", "obj0", "obj1", "obj2"]
MATERIALS = ["glass", "metal", "plastic"]
COLOURS = ["yellow", "blue", "green"]


@dataclass
class SyntheticWorld:
    """The MjModel/MjData pair the recorder reads its URDF and rest poses from."""

    model: mujoco.MjModel
    data: mujoco.MjData
    joint_names: list[str] = field(default_factory=lambda: list(JOINTS))
    link_names: list[str] = field(default_factory=lambda: list(BODIES))


def make_world() -> SyntheticWorld:
    model = mujoco.MjModel.from_xml_string(SCENE_MJCF)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return SyntheticWorld(model, data)


def make_scene(seed: int = 0) -> Scene:
    objects = tuple(
        SceneObject(
            object_id=f"obj{k}",
            name=f"{COLOURS[k]} block",
            colour=COLOURS[k],
            shape="block",
            position=(0.45, -0.2 + 0.2 * k, 0.245),
            truth=GroundTruth(
                material=MATERIALS[k],
                mass_kg=[0.15, 0.3, 0.03][k],
                soft=False,
                stiffness=1e5,
                friction=0.8,
                thermal_effusivity=[1400.0, 13000.0, 600.0][k],
            ),
        )
        for k in range(3)
    )
    return Scene(
        seed=seed,
        instruction="pick up the glass block",
        target_material="glass",
        target_id="obj0",
        objects=objects,
        mjcf=SCENE_MJCF,
    )


def skill_result(
    world: SyntheticWorld,
    skill: str,
    object_id: str,
    t_start: float,
    duration: float,
    rate_hz: float,
    frames: int,
) -> SkillResult:
    """A skill's trajectory posed kinematically through the MJCF (real forward kinematics)."""
    model, data = world.model, world.data
    time = t_start + np.arange(int(duration * rate_hz)) / rate_hz
    phase = (time - t_start) / duration
    qpos = np.stack([0.8 * np.sin(np.pi * phase), -0.5 * np.sin(np.pi * phase), 0.04 * phase], axis=1)
    body_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in BODIES]
    joint_adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in JOINTS]
    moved = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, object_id)
    moved_adr = model.jnt_qposadr[model.body_jntadr[moved]]
    body_poses = np.empty((time.size, len(BODIES), 7))
    for k, q in enumerate(qpos):
        data.qpos[joint_adr] = q
        if skill == "pick_up":
            data.qpos[moved_adr + 2] = 0.245 + 0.2 * phase[k]
        mujoco.mj_kinematics(model, data)
        body_poses[k, :, :3] = data.xpos[body_ids]
        body_poses[k, :, 3:] = data.xquat[body_ids]
    trajectory = Trajectory(
        time=time,
        joint_names=list(JOINTS),
        qpos=qpos,
        qvel=np.gradient(qpos, axis=0) * rate_hz,
        effort=0.1 * qpos,
        ee_pose=body_poses[:, 2],
        body_names=list(BODIES),
        body_poses=body_poses,
        wrist_wrench=np.column_stack(
            [np.sin(10 * phase), np.cos(10 * phase), -9.81 * phase, 0.1 * phase, 0 * phase, phase]
        ),
        fingertip_touch=np.column_stack([phase, 1 - phase]),
    )
    frame_times = np.linspace(time[0], time[-1], frames) if frames else []
    rng = np.random.default_rng(int(t_start * 1000))
    readings = {"peak_force": 12.5, "contact_time": 0.004, "impact_time": t_start + duration / 2}
    if skill == "weigh":
        readings = {"mass_g": 150.2}
    return SkillResult(
        skill=skill,
        object_id=object_id,
        motion_ok=True,
        failure=None,
        readings=readings,
        trajectory=trajectory,
        frames=[
            CameraFrame(float(t), rng.integers(0, 255, (240, 320, 3), dtype=np.uint8)) for t in frame_times
        ],
        in_container=True if skill == "pick_up" else None,
        t_start=float(time[0]),
        t_end=float(time[-1]),
    )


def impact_audio(seed: int, sample_rate: int = 16000, seconds: float = 0.5) -> np.ndarray:
    """A decaying two-tone 'clink' with a little noise."""
    t = np.arange(int(sample_rate * seconds)) / sample_rate
    rng = np.random.default_rng(seed)
    tone = np.sin(2 * np.pi * 2400 * t) + 0.5 * np.sin(2 * np.pi * 5100 * t)
    return (0.6 * np.exp(-t * 18) * tone + 0.01 * rng.standard_normal(t.size)).astype(np.float32)


Event = tuple[str, object]  # (observer method name, argument)

PLAN = [
    ("knock_on", "obj0", "It sounds tinkling."),
    ("weigh", "obj1", "It weighs 300g."),
    ("pick_up", "obj0", "It is in the container."),
]


def episode_events(
    world: SyntheticWorld,
    scene: Scene,
    rate_hz: float = 100.0,
    skill_seconds: float = 3.0,
    frames_per_skill: int = 2,
) -> Iterator[Event]:
    """on_turn / on_llm_call / on_skill events of a three-skill episode, in time order."""
    t = 0.0
    yield (
        "on_turn",
        Turn(0, "human", scene.instruction + " in the scene contains [" + ", ".join(scene.names) + "]", t),
    )
    for round_, (skill, object_id, sentence) in enumerate(PLAN, start=1):
        name = scene.by_id(object_id).name
        command = f"> robot.{skill}({name})"
        yield (
            "on_llm_call",
            LLMCall(
                "gguf",
                "smollm2",
                "prompt ... AI:",
                {"temperature": 0.0, "api_key": "sk-secret"},
                command,
                0.25,
                500 + round_,
                9,
                False,
                t,
            ),
        )
        yield "on_turn", Turn(round_, "ai", command, t)
        result = skill_result(world, skill, object_id, t, skill_seconds, rate_hz, frames_per_skill)
        audio = impact_audio(round_) if skill == "knock_on" else None
        modality = {"knock_on": "sound", "weigh": "weight", "pick_up": "action"}[skill]
        yield (
            "on_skill",
            (
                result,
                Feedback(
                    sentence, modality, {"material": "glass"}, audio, 16000 if audio is not None else None
                ),
            ),
        )
        t = result.t_end + 1.0 / rate_hz
        yield "on_turn", Turn(round_, "feedback", sentence, t)
    yield "on_turn", Turn(len(PLAN), "explanation", "The blue block sounded tinkling like glass.", t)


def dispatch(observer: object, name: str, argument: object) -> None:
    """Deliver one event of episode_events to an observer."""
    method = getattr(observer, name)
    if name == "on_skill":
        method(*argument)
    else:
        method(argument)


def play_episode(
    observer: object,
    world: SyntheticWorld,
    scene: Scene,
    episode_id: str = "bayes-distinct-s0",
    outcome_changes: dict[str, object] | None = None,
    **event_options: float,
) -> EpisodeOutcome:
    """on_scene, every event of episode_events, on_end (outcome with `outcome_changes` applied)."""
    observer.on_scene(scene, episode_metadata(scene, episode_id))
    end = 0.0
    for name, argument in episode_events(world, scene, **event_options):
        dispatch(observer, name, argument)
        end = getattr(argument, "sim_time", end)
    result = replace(outcome(scene, end), **(outcome_changes or {}))
    observer.on_end(result)
    return result


def outcome(scene: Scene, sim_duration_s: float) -> EpisodeOutcome:
    return EpisodeOutcome(
        success=True,
        complete=True,
        rounds=len(PLAN),
        invalid_commands=0,
        actions={"knock_on": 1, "touch": 0, "weigh": 1, "pick_up": 1},
        target=scene.by_id(scene.target_id).name,
        picked=scene.by_id(scene.target_id).name,
        end_reason="picked",
        explanation="The blue block sounded tinkling like glass.",
        sim_duration_s=sim_duration_s,
        wall_duration_s=1.5,
    )


def episode_metadata(scene: Scene, episode_id: str = "bayes-distinct-s0") -> dict[str, object]:
    return {
        "episode_id": episode_id,
        "seed": scene.seed,
        "setting": episode_id.rsplit("-s", 1)[0],
        "agent": "bayes",
        "model": "none",
        "sound_mode": "distinct",
        "weight_mode": "numeric",
        "instruction": scene.instruction,
        "prompt": "Human: pick up the glass block ...",
        "params": {"agent": {"max_rounds": 8, "max_invalid": 3}, "world": {"control_hz": 100}},
        "code_version": "test",
        "api_key": "sk-never-recorded",
    }
