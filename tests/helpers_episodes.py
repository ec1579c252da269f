"""Real episodes for the recorder's tests and benchmark: the real World, perceiver and agents.

An episode runs once (`pipeline.episodes.episode.run_episode` with the params.yaml, trained sound
model and calibration of a calibrated repository copy: the `episode_models` fixture of conftest.py
points this module at it) and is kept as the observer events it produced, so that
tests can record it, again and again, into MCAP files, or end it differently (a wrong pick, a
crash). `scripted_episode` drives the LLM agent with the `replay:` backend through all four
skills (so /llm, /weight and the touch readings are real too); `planner_episode` runs a planner.

    episode = scripted_episode(seed=3)
    with McapRecorder(path) as recorder:
        replay(episode, recorder)
"""

from __future__ import annotations

import dataclasses
import tempfile
from dataclasses import dataclass
from functools import cache, lru_cache
from pathlib import Path
from typing import Any

from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import load_params
from pipeline.perception.scene import observe_scene
from pipeline.types import (
    EpisodeObserver,
    EpisodeOutcome,
    Feedback,
    LLMCall,
    Scene,
    Skill,
    SkillResult,
    SoundMode,
    Turn,
)

REPO_ROOT = Path(__file__).resolve().parent.parent
Event = tuple[str, tuple[Any, ...]]  # (EpisodeObserver method, its arguments)
_SCRIPTS = tempfile.TemporaryDirectory(prefix="matcha-test-scripts-")


class EventLog:
    """An observer that keeps every event it is sent, in order."""

    def __init__(self) -> None:
        self.events: list[Event] = []

    def on_scene(self, scene: Scene, metadata: dict[str, Any]) -> None:
        self.events.append(("on_scene", (scene, metadata)))

    def on_turn(self, turn: Turn) -> None:
        self.events.append(("on_turn", (turn,)))

    def on_llm_call(self, call: LLMCall) -> None:
        self.events.append(("on_llm_call", (call,)))

    def on_skill(self, result: SkillResult, feedback: Feedback) -> None:
        self.events.append(("on_skill", (result, feedback)))

    def on_end(self, outcome: EpisodeOutcome) -> None:
        self.events.append(("on_end", (outcome,)))


@dataclass(frozen=True)
class EpisodeEvents:
    """The events of one real episode, from on_scene to on_end."""

    events: tuple[Event, ...]

    def _arguments(self, name: str) -> list[tuple[Any, ...]]:
        return [arguments for event, arguments in self.events if event == name]

    @property
    def scene(self) -> Scene:
        return self._arguments("on_scene")[0][0]

    @property
    def metadata(self) -> dict[str, Any]:
        return self._arguments("on_scene")[0][1]

    @property
    def turns(self) -> list[Turn]:
        return [arguments[0] for arguments in self._arguments("on_turn")]

    @property
    def llm_calls(self) -> list[LLMCall]:
        return [arguments[0] for arguments in self._arguments("on_llm_call")]

    @property
    def skills(self) -> list[tuple[SkillResult, Feedback]]:
        return [(result, feedback) for result, feedback in self._arguments("on_skill")]

    @property
    def outcome(self) -> EpisodeOutcome:
        return self._arguments("on_end")[0][0]

    def skill(self, skill: Skill) -> tuple[SkillResult, Feedback]:
        """The first execution of `skill`."""
        return next((result, feedback) for result, feedback in self.skills if result.skill == skill)


_MODELS: list[Path] = []  # the repository copy whose models/ and datasets/ the episodes use


def use_models_of(root: Path) -> None:
    """Run the episodes with the params, models and dataset of the repository copy at `root`."""
    _MODELS[:] = [Path(root)]


@lru_cache(maxsize=1)
def runtime() -> EpisodeRuntime:
    """The calibrated copy's world, perception and agents (built once per test session)."""
    if not _MODELS:
        raise RuntimeError("helpers_episodes needs the `episode_models` fixture (a calibrated repository)")
    root = _MODELS[0]
    return EpisodeRuntime(load_params(root / "params.yaml"), root=root)


def _run(spec: EpisodeSpec) -> EpisodeEvents:
    log = EventLog()
    run_episode(spec, runtime(), log)
    return EpisodeEvents(tuple(log.events))


@cache
def planner_episode(agent: str, seed: int, sound_mode: SoundMode = SoundMode.DISTINCT) -> EpisodeEvents:
    """The episode of a planner (`bayes`, `sound_rule`, `random`) on the scene of `seed`."""
    return _run(EpisodeSpec(agent, sound_mode, seed))


@cache
def scripted_episode(seed: int) -> EpisodeEvents:
    """The LLM agent, answered by the `replay:` backend: knock on, touch and weigh one object
    each (in scene order), pick up the target, explain. Identified as `replay-distinct-s<seed>`."""
    scene, _ = observe_scene(runtime().world, seed)
    names = scene.names
    lines = [
        f"> robot.knock_on({names[0]})",
        f"> robot.touch({names[1]})",
        f"> robot.weigh({names[2]})",
        f"> robot.pick_up({scene.by_id(scene.target_id).name})",
        "The knock sounded like the material I was asked for.",
    ]
    script = Path(_SCRIPTS.name) / f"seed{seed}.txt"
    script.write_text("\n".join(lines) + "\n", encoding="utf-8")
    episode = _run(EpisodeSpec(f"replay:{script}", SoundMode.DISTINCT, seed))
    identity = {"episode_id": f"replay-distinct-s{seed}", "setting": "replay-distinct", "agent": "replay"}
    return relabelled(episode, identity)


def relabelled(episode: EpisodeEvents, metadata: dict[str, Any]) -> EpisodeEvents:
    """The same episode with some fields of its metadata replaced (e.g. another episode id)."""
    events = [
        (name, (arguments[0], {**arguments[1], **metadata}) if name == "on_scene" else arguments)
        for name, arguments in episode.events
    ]
    return EpisodeEvents(tuple(events))


def replay(
    episode: EpisodeEvents,
    observer: EpisodeObserver,
    *,
    outcome: dict[str, Any] | None = None,
    skills: int | None = None,
) -> None:
    """Send the episode's events to `observer`; `outcome` changes fields of the outcome;
    `skills` stops after that many skills (no on_end: the episode was cut there)."""
    done = 0
    for name, arguments in episode.events:
        if name == "on_end" and outcome:
            arguments = (dataclasses.replace(arguments[0], **outcome),)
        getattr(observer, name)(*arguments)
        done += name == "on_skill"
        if skills is not None and done == skills:
            return
