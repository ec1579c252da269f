"""Running one episode: world × perceiver × agent × observer.

`run_episode` never raises for a failure inside the episode: the exception becomes an incomplete
outcome (`EpisodeOutcome.incomplete`), reported to the observer like any other outcome.
"""

from __future__ import annotations

import hashlib
import subprocess
import time
from functools import lru_cache
from importlib import metadata as package_metadata
from pathlib import Path
from typing import Any

from pipeline.agent.base import Agent, EpisodeContext
from pipeline.agent.loop import ActionReport, ChatSession, run_chat
from pipeline.agent.observers import NullObserver
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import Params, as_plain
from pipeline.perception.perceiver import Perceiver
from pipeline.perception.scene import observe_scene
from pipeline.protocols import ProtocolRules
from pipeline.types import ClipPool, EpisodeObserver, EpisodeOutcome, Scene, Skill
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


def episode_metadata(
    spec: EpisodeSpec,
    scene: Scene,
    agent: Agent,
    params: Params,
    protocol: ProtocolRules,
    pool: ClipPool,
    version: str | None = None,
) -> dict[str, Any]:
    """The 'episode' metadata record of a recording (the prompt and parameters go to their own).

    `llm_server` is where an LLM agent's answers came from (the effective server, after
    OPENAI_BASE_URL); `weight_mode` (and under `paper` `sound_words`) what the protocol's sentences
    were; `clip_pool` which clips knocks played; `version` is the driver's `code_version()`
    (computed here when not given).
    """
    return {
        "episode_id": spec.episode_id,
        "seed": spec.seed,
        "setting": spec.setting,
        **protocol.metadata(),
        "agent": str(spec.agent),
        "model": agent.model,
        "llm_server": getattr(getattr(agent, "backend", None), "server", None),
        "sound_mode": str(spec.sound_mode),
        "clip_pool": str(pool),
        "objects": len(scene.objects),
        "instruction": scene.instruction,
        "prompt": agent.prompt_text,
        "prompt_hash": hashlib.sha256(agent.prompt_text.encode("utf-8")).hexdigest(),
        "params": as_plain(params),
        "code_version": version or code_version(),
    }


def run_episode(
    spec: EpisodeSpec,
    runtime: EpisodeRuntime,
    observer: EpisodeObserver | None = None,
    version: str | None = None,
) -> EpisodeOutcome:
    """Run one episode to its outcome; failures inside it become an incomplete outcome.

    `version` is the code version to record (`matcha generate` hands its driver's to every worker).
    """
    observer = observer or NullObserver()
    started = time.perf_counter()
    scene: Scene | None = None
    environment: WorldEnvironment | None = None
    session: ChatSession | None = None
    try:
        world = runtime.world
        protocol = runtime.protocol(spec.protocol)
        scene, _frame = observe_scene(world, spec.seed)
        perceiver = runtime.perceiver(protocol, spec.sound_mode, spec.seed)
        agent = runtime.agent(spec.agent, protocol)
        observer.on_scene(
            scene, episode_metadata(spec, scene, agent, runtime.params, protocol, runtime.pool, version)
        )
        environment = WorldEnvironment(world, perceiver, scene, observer)
        agent.start(
            EpisodeContext(
                spec.seed,
                spec.sound_mode,
                protocol.weight_mode,
                spec.protocol,
                observer.on_llm_call,
                lambda: world.sim_time,
            )
        )
        target = scene.by_id(scene.target_id).name
        session = ChatSession(
            protocol.chat,
            environment,
            instruction=scene.instruction,
            names=tuple(scene.names),
            target=target,
            seed=spec.seed,
            emit=observer.on_turn,
        )
        chat = run_chat(agent, session)
        outcome = EpisodeOutcome(
            success=chat.success,
            complete=True,
            rounds=chat.rounds,
            invalid_commands=chat.invalid_commands,
            actions=chat.actions,
            target=target,
            picked=chat.picked,
            end_reason=chat.end_reason,
            explanation=chat.explanation,
            sim_duration_s=environment.sim_time,
            wall_duration_s=time.perf_counter() - started,
        )
    except Exception as error:  # an episode failure is a result, not a crash of the batch
        outcome = EpisodeOutcome.incomplete(
            f"{type(error).__name__}: {error}",
            target=scene.by_id(scene.target_id).name if scene else "",
            rounds=session.rounds if session else 0,
            invalid_commands=session.invalid if session else 0,
            actions=session.actions if session else None,
            sim_duration_s=environment.sim_time if environment else 0.0,
            wall_duration_s=time.perf_counter() - started,
        )
    observer.on_end(outcome)
    return outcome
