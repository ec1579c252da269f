"""Real episodes for the recorder's tests: the real World, perceiver and agents.

An episode runs once (`pipeline.episodes.episode.run_episode` with the params.yaml, trained sound
model and calibration of a calibrated repository copy: the `episode_models` fixture of conftest.py
points this module at it) and is kept as the observer events it produced, so that
tests can record it, again and again, into MCAP files, or end it differently (a wrong pick, a
crash). `scripted_episode` drives the LLM agent with the `replay:` backend through all four
skills (so /llm, /weight and the touch readings are real too); `planner_episode` runs a planner.

    episode = scripted_episode(seed=3)
    with McapRecorder(path) as recorder:
        episode.replay(recorder)
"""

from __future__ import annotations

import tempfile
from functools import cache, lru_cache
from pathlib import Path

from benchmarks.common import every_skill_script
from pipeline.agent.observers import EpisodeEvents
from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import load_params
from pipeline.perception.scene import observe_scene
from pipeline.types import SoundMode

REPO_ROOT = Path(__file__).resolve().parent.parent
_SCRIPTS = tempfile.TemporaryDirectory(prefix="matcha-test-scripts-")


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
    log = EpisodeEvents()
    run_episode(spec, runtime(), log)
    return log


@cache
def planner_episode(agent: str, seed: int, sound_mode: SoundMode = SoundMode.DISTINCT) -> EpisodeEvents:
    """The episode of a planner (`bayes`, `sound_rule`, `random`) on the scene of `seed`."""
    return _run(EpisodeSpec(agent, sound_mode, seed))


@cache
def scripted_episode(seed: int) -> EpisodeEvents:
    """The LLM agent, answered by the `replay:` backend: knock on, touch and weigh one object
    each (in scene order), pick up the target, explain. Identified as `replay-distinct-s<seed>`."""
    scene, _ = observe_scene(runtime().world, seed)
    script = Path(_SCRIPTS.name) / f"seed{seed}.txt"
    script.write_text("\n".join(every_skill_script(scene)) + "\n", encoding="utf-8")
    episode = _run(EpisodeSpec(f"replay:{script}", SoundMode.DISTINCT, seed))
    return episode.relabelled(
        episode_id=f"replay-distinct-s{seed}", setting="replay-distinct", agent="replay"
    )
