"""Running one episode: world × perceiver × agent × observer.

`start_episode` sets an episode up (scene, metadata to the observer, perceiver, chat session) and
returns it live; whoever holds it drives its `ChatSession` one line at a time: `run_episode` with
an `Agent`, the Gymnasium environment (`pipeline.gym`) with the lines it is given. Both end
it through `LiveEpisode.outcome` / `crashed`, so there is one implementation of an episode.
`run_episode` never raises for a failure inside the episode: the exception becomes an incomplete
outcome (`EpisodeOutcome.incomplete`), reported to the observer like any other outcome.
"""

from __future__ import annotations

import hashlib
import subprocess
import time
from dataclasses import dataclass
from functools import lru_cache
from importlib import metadata as package_metadata
from pathlib import Path

from pipeline.agent.base import Agent, EpisodeContext
from pipeline.agent.loop import ActionReport, ChatResult, ChatSession, run_chat
from pipeline.agent.observers import NullObserver
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import Params, as_plain
from pipeline.perception.perceiver import Perceiver
from pipeline.perception.scene import observe_scene
from pipeline.protocols import ProtocolRules
from pipeline.types import (
    CameraFrame,
    ClipPool,
    EpisodeMetadata,
    EpisodeObserver,
    EpisodeOutcome,
    Scene,
    Skill,
)
from pipeline.world.world import World


class WorldEnvironment:
    """The chat loop's environment: executes a command in MuJoCo and describes it in language."""

    def __init__(self, world: World, perceiver: Perceiver, scene: Scene, observer: EpisodeObserver) -> None:
        self.world = world
        self.perceiver = perceiver
        self.scene = scene
        self.observer = observer

    @property
    def sim_time(self) -> float:
        return self.world.sim_time

    def act(self, skill: Skill, object_name: str) -> ActionReport:
        obj = self.scene.by_name(object_name)
        result = self.world.execute(skill, obj.object_id)
        feedback = self.perceiver.describe(obj, result)
        self.observer.on_skill(result, feedback)
        picking = Skill(skill) is Skill.PICK_UP
        in_container = (bool(result.in_container) and result.motion_ok) if picking else None
        return ActionReport(feedback.text, in_container)


@lru_cache(maxsize=1)
def code_version() -> str:
    """The package version plus the git commit of the checkout, when there is one."""
    try:
        version = package_metadata.version("matcha-pipeline")
    except package_metadata.PackageNotFoundError:
        version = "0+unknown"
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=Path(__file__).resolve().parent,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return version
    return f"{version}+g{commit}" if commit else version


@dataclass(frozen=True)
class AgentIdentity:
    """What a recording says of its agent: the model, the prompt it read and how (completion text or
    chat messages; "" for a planner or when not known), where answers came from."""

    model: str
    prompt_text: str
    llm_server: str | None = None
    llm_mode: str = ""

    @classmethod
    def of(cls, agent: Agent) -> AgentIdentity:
        """The identity of an agent of the project (LLM agents name their backend's server and mode)."""
        backend = getattr(agent, "backend", None)
        return cls(
            agent.model, agent.prompt_text, getattr(backend, "server", None), getattr(backend, "mode", "")
        )


def episode_metadata(
    spec: EpisodeSpec,
    scene: Scene,
    agent: AgentIdentity,
    params: Params,
    protocol: ProtocolRules,
    pool: ClipPool,
    version: str | None = None,
) -> EpisodeMetadata:
    """The metadata of a recording (`pipeline.types.EpisodeMetadata`).

    `llm_server` is where an LLM agent's answers came from (the effective server, after
    OPENAI_BASE_URL); `weight_mode` (and under `paper` `sound_words`) what the protocol's sentences
    were; `wording_table` (and its sha256) the paraphrase table of a `paraphrased` episode;
    `clip_pool` which clips knocks played; `version` is the driver's `code_version()`
    (computed here when not given).
    """
    return EpisodeMetadata(
        episode_id=spec.episode_id,
        seed=spec.seed,
        setting=spec.setting,
        protocol=str(spec.protocol),
        agent=str(spec.agent),
        model=agent.model,
        sound_mode=str(spec.sound_mode),
        instruction=scene.instruction,
        weight_mode=protocol.weight_mode,
        sound_words=protocol.sound_words,
        clip_pool=str(pool),
        wording_table="" if protocol.wording_table is None else str(protocol.wording_table),
        wording_table_sha256=protocol.wording_table_sha256,
        objects=len(scene.objects),
        llm_server=agent.llm_server,
        llm_mode=agent.llm_mode,
        prompt=agent.prompt_text,
        prompt_hash=hashlib.sha256(agent.prompt_text.encode("utf-8")).hexdigest(),
        params=as_plain(params),
        code_version=version or code_version(),
    )


@dataclass
class LiveEpisode:
    """An episode in progress: its scene (and the frame it was seen in), protocol, environment and
    chat session; the outcome comes from `outcome` (it ended) or `crashed` (it failed)."""

    spec: EpisodeSpec
    scene: Scene
    frame: CameraFrame
    protocol: ProtocolRules
    environment: WorldEnvironment
    session: ChatSession
    started: float

    @property
    def target(self) -> str:
        return self.scene.by_id(self.scene.target_id).name

    def context(self, observer: EpisodeObserver) -> EpisodeContext:
        """What an agent of this episode is told when it starts."""
        world = self.environment.world
        return EpisodeContext(
            self.spec.seed,
            self.spec.sound_mode,
            self.protocol.weight_mode,
            self.spec.protocol,
            observer.on_llm_call,
            lambda: world.sim_time,
        )

    def outcome(self, chat: ChatResult) -> EpisodeOutcome:
        """The outcome of the finished conversation `chat`."""
        return EpisodeOutcome(
            success=chat.success,
            complete=True,
            rounds=chat.rounds,
            invalid_commands=chat.invalid_commands,
            command_lines=chat.command_lines,
            actions=chat.actions,
            target=self.target,
            picked=chat.picked,
            end_reason=chat.end_reason,
            explanation=chat.explanation,
            sim_duration_s=self.environment.sim_time,
            wall_duration_s=time.perf_counter() - self.started,
        )

    def crashed(self, error: Exception) -> EpisodeOutcome:
        """The outcome of an episode that failed with `error`, with the session's counts so far."""
        return EpisodeOutcome.incomplete(
            f"{type(error).__name__}: {error}",
            target=self.target,
            rounds=self.session.rounds,
            invalid_commands=self.session.invalid,
            command_lines=self.session.command_lines,
            actions=self.session.actions,
            sim_duration_s=self.environment.sim_time,
            wall_duration_s=time.perf_counter() - self.started,
        )


def start_episode(
    spec: EpisodeSpec,
    runtime: EpisodeRuntime,
    observer: EpisodeObserver,
    agent: AgentIdentity,
    version: str | None = None,
) -> LiveEpisode:
    """Set up the episode of `spec` (the observer gets the scene and its metadata) and open its chat
    session: the human's first turn is said; the next line is the agent's."""
    started = time.perf_counter()
    world = runtime.world
    protocol = runtime.protocol(spec.protocol)
    scene, frame = observe_scene(world, spec.seed)
    perceiver = runtime.perceiver(protocol, spec.sound_mode, spec.seed)
    observer.on_scene(
        scene, episode_metadata(spec, scene, agent, runtime.params, protocol, runtime.pool, version)
    )
    environment = WorldEnvironment(world, perceiver, scene, observer)
    session = ChatSession(
        protocol.chat,
        environment,
        instruction=scene.instruction,
        names=tuple(scene.names),
        target=scene.by_id(scene.target_id).name,
        seed=spec.seed,
        emit=observer.on_turn,
    )
    live = LiveEpisode(spec, scene, frame, protocol, environment, session, started)
    session.open()
    return live


def run_episode(
    spec: EpisodeSpec,
    runtime: EpisodeRuntime,
    observer: EpisodeObserver | None = None,
    version: str | None = None,
) -> EpisodeOutcome:
    """Run one episode with the agent of `spec` to its outcome; failures inside it become an
    incomplete outcome.

    `version` is the code version to record (`matcha generate` hands its driver's to every worker).
    """
    observer = observer or NullObserver()
    started = time.perf_counter()
    live: LiveEpisode | None = None
    try:
        agent = runtime.agent(spec.agent, runtime.protocol(spec.protocol))
        live = start_episode(spec, runtime, observer, AgentIdentity.of(agent), version)
        agent.start(live.context(observer))
        outcome = live.outcome(run_chat(agent, live.session))
    except Exception as error:  # an episode failure is a result, not a crash of the batch
        outcome = (
            live.crashed(error)
            if live is not None
            else EpisodeOutcome.incomplete(
                f"{type(error).__name__}: {error}", wall_duration_s=time.perf_counter() - started
            )
        )
    observer.on_end(outcome)
    return outcome
