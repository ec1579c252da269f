"""Running one episode: world × perceiver × agent × observer (DESIGN.md §3 Agent and episodes).

`run_episode` never raises for a failure inside the episode: the exception becomes an outcome with
`complete=False, end_reason='error'`, reported to the observer like any other outcome.
`EpisodeRuntime` keeps the world, perceivers and agents of one process alive across episodes.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import time
from dataclasses import dataclass
from functools import lru_cache
from importlib import metadata as package_metadata
from pathlib import Path
from typing import Any

from pipeline.agent.base import Agent, EpisodeContext
from pipeline.agent.loop import ActionReport, ChatLimits, run_chat
from pipeline.agent.observers import NullObserver
from pipeline.agent.spec import parse_agent_spec
from pipeline.params import load_params, section
from pipeline.types import SKILLS, EpisodeObserver, EpisodeOutcome, Scene

SOUND_MODES = ("distinct", "indistinct")
LIKELIHOOD_PATH = Path("models/perception.json")
SOUND_MODEL_PATH = Path("models/sound.pt")
DATASET_DIR = Path("datasets/ycb_impact")


@dataclass(frozen=True)
class EpisodeSpec:
    """Which episode to run: agent spec, sound description mode and seed."""

    agent: str
    sound_mode: str
    seed: int
    params_path: str = "params.yaml"

    @property
    def setting(self) -> str:
        return f"{self.agent}-{self.sound_mode}"

    @property
    def episode_id(self) -> str:
        return f"{self.setting}-s{self.seed}"


class WorldEnvironment:
    """The chat loop's environment: executes a command in MuJoCo and describes it in language."""

    def __init__(self, world: Any, perceiver: Any, scene: Scene, observer: EpisodeObserver) -> None:
        self.world = world
        self.perceiver = perceiver
        self.scene = scene
        self.observer = observer
        self.actions = dict.fromkeys(SKILLS, 0)

    @property
    def sim_time(self) -> float:
        return float(self.world.sim_time)

    def act(self, skill: str, object_name: str) -> ActionReport:
        obj = self.scene.by_name(object_name)
        result = self.world.execute(skill, obj.object_id)
        feedback = self.perceiver.describe(obj, result)
        self.actions[skill] += 1
        self.observer.on_skill(result, feedback)
        in_container = (bool(result.in_container) and result.motion_ok) if skill == "pick_up" else None
        return ActionReport(feedback.text, in_container)


class EpisodeRuntime:
    """Caches what is expensive to build (world, perceivers, agents) for many episodes in one process."""

    def __init__(self, *, render: bool = True, root: str | Path = ".") -> None:
        self.render = render
        self.root = Path(root)
        self._params: dict[str, dict[str, Any]] = {}
        self._worlds: dict[str, Any] = {}
        self._perceiver: Any = None
        self._agents: dict[tuple[str, str], Agent] = {}

    def params(self, path: str | Path) -> dict[str, Any]:
        key = str(path)
        if key not in self._params:
            self._params[key] = load_params(path)
        return self._params[key]

    def world(self, world_params: dict[str, Any]) -> Any:
        """The MuJoCo world for these parameters (built once)."""
        key = json.dumps(world_params, sort_keys=True)
        if key not in self._worlds:
            from pipeline.world.world import World

            self._worlds[key] = World(world_params, render=self.render)
        return self._worlds[key]

    def perceiver(self, sound_mode: str, weight_mode: str, seed: int) -> Any:
        """A perceiver for this description mode and episode seed; the calibration, the sound model
        and the clips are loaded once and shared."""
        from pipeline.perception.perceiver import Perceiver

        loaded = self._perceiver
        if loaded is None:
            loaded = Perceiver(
                self.root / LIKELIHOOD_PATH,
                self.root / SOUND_MODEL_PATH,
                self.root / DATASET_DIR,
                sound_mode=sound_mode,
                weight_mode=weight_mode,
                seed=seed,
            )
            self._perceiver = loaded
        return Perceiver.from_parts(
            loaded.calibration, loaded.classifier, loaded.sounds, sound_mode, weight_mode, seed
        )

    def agent(self, spec: str, agent_params: dict[str, Any]) -> Agent:
        """The agent for `spec` (built once per spec and parameters; `start` resets it per episode)."""
        from pipeline.agent.spec import build_agent

        key = (spec, json.dumps(agent_params, sort_keys=True))
        if key not in self._agents:
            self._agents[key] = build_agent(spec, agent_params, likelihood_path=self.root / LIKELIHOOD_PATH)
        return self._agents[key]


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


def _episode_metadata(
    spec: EpisodeSpec, scene: Scene, agent: Agent, weight_mode: str, params: dict[str, Any]
) -> dict[str, Any]:
    return {
        "episode_id": spec.episode_id,
        "seed": spec.seed,
        "setting": spec.setting,
        "agent": spec.agent,
        "model": agent.model,
        "sound_mode": spec.sound_mode,
        "weight_mode": weight_mode,
        "instruction": scene.instruction,
        "prompt": agent.prompt_text,
        "prompt_hash": hashlib.sha256(agent.prompt_text.encode("utf-8")).hexdigest(),
        "params": params,
        "code_version": code_version(),
    }


def run_episode(
    spec: EpisodeSpec, observer: EpisodeObserver | None = None, runtime: EpisodeRuntime | None = None
) -> EpisodeOutcome:
    """Run one episode to its outcome; failures inside it become an outcome with end_reason 'error'."""
    observer = observer or NullObserver()
    runtime = runtime or EpisodeRuntime()
    started = time.perf_counter()
    scene: Scene | None = None
    environment: WorldEnvironment | None = None
    turns: list[Any] = []
    try:
        if spec.sound_mode not in SOUND_MODES:
            raise ValueError(f"sound mode must be one of {', '.join(SOUND_MODES)}, not {spec.sound_mode!r}")
        parse_agent_spec(spec.agent)
        params = runtime.params(spec.params_path)
        agent_params = section(params, "agent")
        weight_mode = str(agent_params.get("weight_mode", "adjective"))
        world = runtime.world(section(params, "world"))
        scene = world.reset(spec.seed)
        perceiver = runtime.perceiver(spec.sound_mode, weight_mode, spec.seed)
        agent = runtime.agent(spec.agent, agent_params)
        observer.on_scene(scene, _episode_metadata(spec, scene, agent, weight_mode, params))
        environment = WorldEnvironment(world, perceiver, scene, observer)
        agent.start(
            EpisodeContext(
                spec.seed, spec.sound_mode, weight_mode, observer.on_llm_call, lambda: world.sim_time
            )
        )

        def emit(turn: Any) -> None:
            turns.append(turn)
            observer.on_turn(turn)

        target = scene.by_id(scene.target_id).name
        chat = run_chat(
            agent,
            environment,
            instruction=scene.instruction,
            names=tuple(scene.names),
            target=target,
            limits=ChatLimits.from_params(agent_params),
            emit=emit,
        )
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
        outcome = EpisodeOutcome(
            success=False,
            complete=False,
            rounds=max((t.round for t in turns), default=0),
            invalid_commands=sum(1 for t in turns if t.speaker == "system"),
            actions=dict(environment.actions) if environment else dict.fromkeys(SKILLS, 0),
            target=scene.by_id(scene.target_id).name if scene else "",
            picked=None,
            end_reason="error",
            error=f"{type(error).__name__}: {error}",
            sim_duration_s=environment.sim_time if environment else 0.0,
            wall_duration_s=time.perf_counter() - started,
        )
    observer.on_end(outcome)
    return outcome
