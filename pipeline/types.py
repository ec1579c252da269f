"""Data passed between the parts of the pipeline (DESIGN.md §3).

World → Perception → Agent loop → Recorder all speak these types; keep them plain dataclasses
(numpy arrays allowed) so they pickle across worker processes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np

SKILLS: tuple[str, ...] = ("knock_on", "touch", "weigh", "pick_up")
Skill = Literal["knock_on", "touch", "weigh", "pick_up"]
Speaker = Literal["human", "ai", "feedback", "system", "explanation"]


@dataclass(frozen=True)
class GroundTruth:
    """Hidden physical truth of one object (never shown to the agent)."""

    material: str
    mass_kg: float
    soft: bool
    stiffness: float  # contact stiffness used in the MJCF (N/m-equivalent, see world.materials)
    friction: float
    thermal_effusivity: float  # drives the "cold" reading


@dataclass(frozen=True)
class SceneObject:
    """One object on the table; `name` is the display name used in the scene description."""

    object_id: str  # MJCF body name, e.g. "obj0"
    name: str  # e.g. "yellow block on the left"
    colour: str  # e.g. "yellow"
    shape: Literal["block", "cylinder"]
    position: tuple[float, float, float]  # world frame, metres, at reset
    truth: GroundTruth


@dataclass(frozen=True)
class Scene:
    """A sampled scenario: instruction, objects in description order, and the target."""

    seed: int
    instruction: str  # 'pick up the glass block'
    target_material: str
    target_id: str
    objects: tuple[SceneObject, ...]
    mjcf: str  # the MJCF XML the world was built from

    @property
    def names(self) -> list[str]:
        return [o.name for o in self.objects]

    def by_name(self, name: str) -> SceneObject:
        """The object with display name `name`; KeyError lists the valid names."""
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise KeyError(f"no object named {name!r} in the scene; valid names: {', '.join(self.names)}")

    def by_id(self, object_id: str) -> SceneObject:
        for obj in self.objects:
            if obj.object_id == object_id:
                return obj
        raise KeyError(
            f"no object with id {object_id!r}; ids: {', '.join(o.object_id for o in self.objects)}"
        )


@dataclass
class Trajectory:
    """Per-control-step samples over one skill's time window (arrays share the first axis)."""

    time: np.ndarray  # (T,) simulation seconds since reset
    joint_names: list[str]
    qpos: np.ndarray  # (T, J)
    qvel: np.ndarray  # (T, J)
    effort: np.ndarray  # (T, J) actuator/joint forces
    ee_pose: np.ndarray  # (T, 7) xyz + quaternion wxyz of the tool centre point
    body_names: list[str]  # bodies whose world poses are in body_poses (links and objects)
    body_poses: np.ndarray  # (T, B, 7) xyz + quaternion wxyz
    wrist_wrench: np.ndarray  # (T, 6) force xyz, torque xyz in the world frame
    fingertip_touch: np.ndarray  # (T, K) touch sensor values


@dataclass
class CameraFrame:
    time: float  # simulation seconds
    rgb: np.ndarray  # (H, W, 3) uint8
    camera: str = "scene_cam"


@dataclass
class SkillResult:
    """What one skill did and measured (raw readings, no language)."""

    skill: str
    object_id: str
    motion_ok: bool  # the motion ran as planned (no slip, drop, unreachable target)
    failure: str | None  # why the motion failed, if it did
    readings: dict[str, float]  # e.g. impact_speed, peak_force, contact_time, stiffness, mass_g ...
    trajectory: Trajectory
    frames: list[CameraFrame] = field(default_factory=list)
    in_container: bool | None = None  # pick_up only: the object rests inside the container
    t_start: float = 0.0
    t_end: float = 0.0


@dataclass
class Feedback:
    """A perception module's sentence for one skill, and what it was based on."""

    text: str  # 'It sounds tinkling.'
    modality: Literal["sound", "haptics", "weight", "action"]
    evidence: dict[str, Any] = field(default_factory=dict)
    audio: np.ndarray | None = None  # knock: the impact clip played (mono float32)
    audio_rate: int | None = None


@dataclass
class Turn:
    """One chat turn, as shown in the transcript and recorded on /chat."""

    round: int
    speaker: Speaker
    text: str
    sim_time: float


@dataclass
class LLMCall:
    """One request/response with a model backend, recorded on /llm."""

    backend: str
    model: str
    prompt: str | list[dict[str, str]]
    parameters: dict[str, Any]
    response: str
    latency_s: float
    prompt_tokens: int | None = None
    completion_tokens: int | None = None
    cached: bool = False
    sim_time: float = 0.0


@dataclass
class EpisodeOutcome:
    success: bool
    complete: bool  # False when the episode crashed
    rounds: int
    invalid_commands: int
    actions: dict[str, int]
    target: str  # target object's display name
    picked: str | None  # display name of the picked object, if any
    end_reason: str  # 'picked', 'max_rounds', 'max_invalid', 'error'
    explanation: str | None = None
    error: str | None = None
    sim_duration_s: float = 0.0
    wall_duration_s: float = 0.0


class EpisodeObserver(Protocol):
    """Receives everything an episode does; the MCAP recorder implements it."""

    def on_scene(self, scene: Scene, metadata: dict[str, Any]) -> None: ...

    def on_turn(self, turn: Turn) -> None: ...

    def on_llm_call(self, call: LLMCall) -> None: ...

    def on_skill(self, result: SkillResult, feedback: Feedback) -> None: ...

    def on_end(self, outcome: EpisodeOutcome) -> None: ...
