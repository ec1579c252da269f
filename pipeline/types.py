"""Data passed between the parts of the pipeline (docs/architecture.md, "Contracts").

World → Perception → Agent loop → Recorder all speak these types; keep them plain dataclasses
(numpy arrays allowed) so they pickle across worker processes.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Literal, NewType, Self

import numpy as np

from pipeline.poses import relative_pose


class Choice(StrEnum):
    """A closed set of names; `parse` turns text into a member or a clear error listing them."""

    @classmethod
    def parse(cls, value: str, what: str) -> Self:
        """The member named `value`; otherwise ValueError naming `what` and the valid names."""
        try:
            return cls(value)
        except ValueError:
            raise ValueError(f"unknown {what} {value!r}; valid: {', '.join(cls)}") from None


class Skill(Choice):
    """The robot's four skills, as the agent names them."""

    KNOCK_ON = "knock_on"
    TOUCH = "touch"
    WEIGH = "weigh"
    PICK_UP = "pick_up"


SKILLS: tuple[Skill, ...] = tuple(Skill)
EXPLORING_SKILLS: tuple[Skill, ...] = (Skill.KNOCK_ON, Skill.TOUCH, Skill.WEIGH)


class SoundMode(Choice):
    """How a knock is described: the classifier's verdict, or Table 1 adjectives."""

    DISTINCT = "distinct"
    INDISTINCT = "indistinct"


class Protocol(Choice):
    """Under which conditions an episode runs: the paper's, or the project's extensions of them.

    `paper`: Table 1 phrases assigned per object, the paper's sound sentences, prompt and lenient
    handling of invalid commands. `extended`: sentences from the measured readings, our prompt,
    strict rejection of invalid commands. `paraphrased`: held-out wording, the extended protocol
    with every feedback sentence paraphrased (docs/protocols.md).
    """

    PAPER = "paper"
    EXTENDED = "extended"
    PARAPHRASED = "paraphrased"


class PaperSoundWords(Choice):
    """Which adjectives the paper protocol's indistinct knocks use.

    `official`: those of the authors' code (`Sound/sound_module.py`: glass "tinkling", ceramic
    "clinking and rattling" / "rattling"); `table1`: the paper's Table 1, where glass and ceramic
    share "tinkling and brittle" (a labelled option: not what the code ran).
    """

    OFFICIAL = "official"
    TABLE1 = "table1"


class WeightMode(Choice):
    """How a weighing is described under the extended protocol: Table 1 words, or the measured grams."""

    ADJECTIVE = "adjective"
    NUMERIC = "numeric"


class ClipPool(Choice):
    """Which recorded clips knocks play, and which sound model hears them.

    `evaluation`: the test split through the final model (what episodes are scored on);
    `held_out`: the other splits, each clip through the cross-validation model that did not train
    on it (calibration and demonstrations: nothing fitted hears an evaluation clip).
    """

    EVALUATION = "evaluation"
    HELD_OUT = "held_out"


class EndReason(Choice):
    """Why an episode ended."""

    PICKED = "picked"  # the agent picked an object up
    FORCED_PICK = "forced_pick"  # paper: a pick_up forced after too many invalid commands
    MAX_ROUNDS = "max_rounds"  # the round limit was reached
    MAX_INVALID = "max_invalid"  # extended: too many rejected commands
    ERROR = "error"  # the episode crashed (EpisodeOutcome.incomplete)
    TRUNCATED = "truncated"  # the recording ends before its outcome (the writer was killed)


class FailureKind(Choice):
    """Why a skill's motion failed, as the world knows it."""

    UNREACHABLE = "unreachable"  # no joint configuration reaches the object
    NO_CONTACT = "no_contact"  # the fingertip never touched the object
    NOT_PRESSED = "not_pressed"  # the fingertip could not press the object to the touch force
    SLIPPED = "slipped"  # the object slipped out of the grasp
    DROPPED = "dropped"  # the object was dropped on the way to the container


WORLD_FRAME = "world"  # the root frame of every transform tree
Speaker = Literal["human", "ai", "feedback", "system", "explanation"]
EpisodeId = NewType("EpisodeId", str)  # '<setting>-s<seed>': one name for writer, folder and index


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
    robot: RobotDescription | None = None  # robot and objects as URDF, for recorders and viewers
    frame: CameraFrame | None = None  # the camera frame the scene description was made from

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


@dataclass(frozen=True)
class RobotDescription:
    """The robot and scene as URDF, with the kinematic tree the transforms follow.

    The world makes it (from its MuJoCo model); recorders and viewers only read it.
    """

    urdf: str
    parents: dict[str, str]  # link name → parent link name (the root is WORLD_FRAME)
    rest_poses: dict[str, np.ndarray]  # link name → world pose (xyz + wxyz) at the time of generation
    moving: frozenset[str] = frozenset()  # links that have a joint, or an ancestor with one

    def relative_rest_poses(self, links: list[str]) -> np.ndarray:
        """Poses (L, 7) of `links` in their parents' frames, from the rest poses."""
        parents = np.array([self.rest_poses[self.parents[link]] for link in links])
        return relative_pose(parents, np.array([self.rest_poses[link] for link in links]))


@dataclass
class CameraFrame:
    time: float  # simulation seconds
    rgb: np.ndarray  # (H, W, 3) uint8
    camera: str = "scene_cam"


@dataclass
class ObjectPixels:
    """Where one object appears in a camera view (the segmentation render plays the detector)."""

    object_id: str
    shape: Literal["block", "cylinder"]
    mask: np.ndarray  # (H, W) bool: the object's pixels
    points: np.ndarray  # (N, 3) world points of those pixels, from the depth render


@dataclass
class CameraView:
    """One look through the scene camera: the RGB frame and where each object is in it."""

    frame: CameraFrame
    objects: tuple[ObjectPixels, ...]


@dataclass(frozen=True)
class Readings:
    """Base of every skill's raw readings: named floats, recorded as name/value pairs."""

    def as_dict(self) -> dict[str, float]:
        """The readings by name, in field order."""
        return {f.name: float(getattr(self, f.name)) for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class KnockReadings(Readings):
    impact_speed: float  # m/s of the fingertip just before contact
    peak_force: float  # N
    contact_time: float  # s the fingertip touched the object
    impulse: float  # N·s over the contact
    impact_time: float  # simulation seconds of the first contact (when the impact sound starts)


@dataclass(frozen=True)
class TouchReadings(Readings):
    contact_force: float  # N held while pressed
    compression_mm: float
    stiffness: float  # N/m, held force over compression
    temperature_drop_c: float  # of the heated fingertip
    friction: float  # tangential over normal force while stroking (nan: no stroke samples)


@dataclass(frozen=True)
class WeighReadings(Readings):
    mass_g: float
    lift_height: float  # m


@dataclass(frozen=True)
class PickReadings(Readings):
    final_x: float
    final_y: float
    final_z: float


@dataclass
class SkillResult:
    """What one skill did and measured (raw readings, no language)."""

    skill: Skill
    object_id: str
    failure_kind: FailureKind | None  # why the motion failed (None: it ran as planned)
    failure: str | None  # the world's words for the failure, if any
    readings: Readings | None  # None when the motion failed before anything was measured
    trajectory: Trajectory
    frames: list[CameraFrame] = field(default_factory=list)
    in_container: bool | None = None  # pick_up only: the object rests inside the container
    t_start: float = 0.0
    t_end: float = 0.0

    @property
    def motion_ok(self) -> bool:
        """The motion ran as planned (no slip, drop, unreachable target)."""
        return self.failure_kind is None


@dataclass(frozen=True)
class KnockRecording:
    """Which recording a knock played, so that a reader can tell which clip gave which sentence
    (recorded on /audio/recording). A synthesised thud (a material without recordings) has empty
    `clip_id`, `source`, `path` and `sha256`."""

    object_id: str
    clip_id: str  # the clip of the dataset (datasets/ycb_impact/clips.parquet)
    source: str  # the parameter naming the file's folder: audio.source or audio.test_source
    path: str  # the file below that folder, e.g. "glass/Clip_3.wav"
    sha256: str  # of that file
    crop_start_s: float  # where in that file the audio played starts
    gain: float  # the amplitude factor the clip was played with


@dataclass
class Feedback:
    """A perception module's sentence for one skill, and what it was based on."""

    text: str  # 'It sounds tinkling.'
    modality: Literal["sound", "haptics", "weight", "action"]
    evidence: dict[str, Any] = field(default_factory=dict)
    audio: np.ndarray | None = None  # knock: the impact clip played (mono float32)
    audio_rate: int | None = None
    recording: KnockRecording | None = None  # knock: the recording it played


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
    end_reason: EndReason
    explanation: str | None = None
    error: str | None = None
    sim_duration_s: float = 0.0
    wall_duration_s: float = 0.0
    command_lines: int | None = None  # the agent's lines read as commands (None: recorded before counted)

    @classmethod
    def incomplete(
        cls,
        error: str,
        *,
        target: str = "",
        rounds: int = 0,
        invalid_commands: int = 0,
        command_lines: int | None = None,
        actions: dict[str, int] | None = None,
        sim_duration_s: float = 0.0,
        wall_duration_s: float = 0.0,
    ) -> EpisodeOutcome:
        """The outcome of an episode that crashed: not complete, not a success, `error` says why."""
        return cls(
            success=False,
            complete=False,
            rounds=rounds,
            invalid_commands=invalid_commands,
            command_lines=command_lines,
            actions=dict(actions) if actions is not None else dict.fromkeys(SKILLS, 0),
            target=target,
            picked=None,
            end_reason=EndReason.ERROR,
            error=error,
            sim_duration_s=sim_duration_s,
            wall_duration_s=wall_duration_s,
        )


@dataclass(frozen=True)
class EpisodeMetadata:
    """Who ran an episode, under which protocol and from which inputs: what a recording's 'episode'
    record says (the prompt goes to an attachment and the parameters to a record of their own).

    Written by the recorder from this value and parsed back into it once, by the reader; fields a
    recording made before them lacks take the defaults here.
    """

    episode_id: str
    seed: int
    setting: str
    protocol: str
    agent: str  # the agent spec as given (`openai:gpt-4o-mini`), not its safe file name
    model: str
    sound_mode: str
    instruction: str
    weight_mode: str = ""  # what the weigh sentences were: `adjective`, `numeric` or (paper) `table1`
    sound_words: str | None = None  # the paper protocol's knock adjectives (official | table1)
    clip_pool: str = "evaluation"  # which clips the knocks played (ClipPool)
    wording_table: str = ""  # `paraphrased`: the paraphrase table its sentences were reworded by ...
    wording_table_sha256: str = ""  # ... and that file's sha256
    objects: int = 0  # objects on the table
    llm_server: str | None = None  # where an LLM agent's answers came from
    llm_mode: str = ""  # how an LLM agent read the prompt: `completion` (text) or `chat` (messages); "": none
    prompt: str = ""  # the few-shot prompt the agent read ("" for planners)
    prompt_hash: str = ""  # sha256 of `prompt`
    params: dict[str, Any] = field(default_factory=dict)  # every parameter, as plain data
    code_version: str = ""


class EpisodeObserver(typing.Protocol):
    """Receives everything an episode does; the MCAP recorder implements it."""

    def on_scene(self, scene: Scene, metadata: EpisodeMetadata) -> None: ...

    def on_turn(self, turn: Turn) -> None: ...

    def on_llm_call(self, call: LLMCall) -> None: ...

    def on_skill(self, result: SkillResult, feedback: Feedback) -> None: ...

    def on_end(self, outcome: EpisodeOutcome) -> None: ...
