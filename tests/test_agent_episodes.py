"""Whole episodes: MuJoCo world × perceiver × agent × observer, on a repository copy where
`dvc repro calibrate` made the sound model and the perception calibration."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from pipeline.agent.observers import NullObserver
from pipeline.episodes import EpisodeRuntime, EpisodeSpec, run_episode
from pipeline.types import SKILLS, EpisodeOutcome, Feedback, LLMCall, Scene, SkillResult, Turn

ARTIFACTS = ("models/perception.json", "models/sound.pt", "datasets/ycb_impact/clips.parquet")
SEEDS = range(1000, 1008)


class EventLog(NullObserver):
    """Keeps every event in order."""

    def __init__(self) -> None:
        self.events: list[tuple[str, Any]] = []

    def on_scene(self, scene: Scene, metadata: dict[str, Any]) -> None:
        self.events.append(("scene", (scene, metadata)))

    def on_turn(self, turn: Turn) -> None:
        self.events.append(("turn", turn))

    def on_llm_call(self, call: LLMCall) -> None:
        self.events.append(("llm", call))

    def on_skill(self, result: SkillResult, feedback: Feedback) -> None:
        self.events.append(("skill", (result, feedback)))

    def on_end(self, outcome: EpisodeOutcome) -> None:
        self.events.append(("end", outcome))

    def of(self, kind: str) -> list[Any]:
        return [payload for name, payload in self.events if name == kind]


@pytest.fixture(scope="session")
def artifacts(calibrated_repo: Path) -> Path:
    missing = [name for name in ARTIFACTS if not (calibrated_repo / name).exists()]
    assert not missing, f"`dvc repro calibrate` did not make {', '.join(missing)}"
    return calibrated_repo


@pytest.fixture(scope="session")
def runtime(artifacts: Path) -> EpisodeRuntime:
    return EpisodeRuntime(render=False, root=artifacts)


@pytest.fixture(scope="session")
def params_path(artifacts: Path) -> str:
    return str(artifacts / "params.yaml")


@pytest.fixture(scope="session")
def planner_outcomes(runtime: EpisodeRuntime, params_path: str) -> dict[str, list[EpisodeOutcome]]:
    return {
        f"{agent}-{mode}": [
            run_episode(EpisodeSpec(agent, mode, seed, params_path), None, runtime) for seed in SEEDS
        ]
        for agent in ("bayes", "sound_rule")
        for mode in ("distinct", "indistinct")
    }


def test_bayes_beats_sound_rule_with_fewer_actions(planner_outcomes: dict[str, list[EpisodeOutcome]]) -> None:
    for mode in ("distinct", "indistinct"):
        bayes, rule = planner_outcomes[f"bayes-{mode}"], planner_outcomes[f"sound_rule-{mode}"]
        assert all(o.complete and o.invalid_commands == 0 for o in bayes + rule), [
            o.error for o in bayes + rule
        ]
        assert sum(o.success for o in bayes) >= sum(o.success for o in rule)
        assert sum(o.success for o in bayes) >= 0.8 * len(bayes)
        assert sum(sum(o.actions.values()) for o in bayes) < sum(sum(o.actions.values()) for o in rule)
        assert all(o.actions["pick_up"] == 1 and o.end_reason == "picked" for o in bayes)


def scene_names(runtime: EpisodeRuntime, params_path: str, seed: int) -> tuple[Scene, list[str]]:
    scene = runtime.world(runtime.params(params_path)["world"]).reset(seed)
    return scene, scene.names


def test_replayed_episode_emits_every_event_in_time_order(
    runtime: EpisodeRuntime, params_path: str, tmp_path: Path
) -> None:
    scene, names = scene_names(runtime, params_path, 1234)
    target = scene.by_id(scene.target_id).name
    lines = tmp_path / "lines.txt"
    lines.write_text(
        f"> robot.knock_on({names[0]})\n> robot.weigh(metal block)\n> robot.pick_up({target})\nbecause\n"
    )
    log = EventLog()
    outcome = run_episode(EpisodeSpec(f"replay:{lines}", "indistinct", 1234, params_path), log, runtime)
    assert (
        outcome.complete and outcome.success and outcome.picked == target and outcome.explanation == "because"
    )
    assert (outcome.rounds, outcome.invalid_commands) == (3, 1)
    assert outcome.actions == {"knock_on": 1, "touch": 0, "weigh": 0, "pick_up": 1}
    assert log.events[0][0] == "scene" and log.events[-1] == ("end", outcome)
    _, metadata = log.of("scene")[0]
    assert (
        metadata["episode_id"] == f"replay:{lines}-indistinct-s1234"
        and metadata["sound_mode"] == "indistinct"
    )
    assert (
        metadata["prompt_hash"] and "robot.knock_on()" in metadata["prompt"] and metadata["params"]["agent"]
    )
    skills = log.of("skill")
    assert [r.skill for r, _ in skills] == ["knock_on", "pick_up"] and skills[0][1].audio is not None
    turns = log.of("turn")
    assert [t.speaker for t in turns] == [
        "human",
        "ai",
        "feedback",
        "ai",
        "system",
        "ai",
        "feedback",
        "human",
        "explanation",
    ]
    assert turns[2].text == skills[0][1].text and turns[2].text.startswith("It sounds")
    assert len(log.of("llm")) == 4
    times = [t.sim_time for t in turns]
    assert times == sorted(times) and times[-1] > 0


def test_episodes_are_deterministic(runtime: EpisodeRuntime, params_path: str) -> None:
    def transcript() -> list[str]:
        log = EventLog()
        run_episode(EpisodeSpec("sound_rule", "distinct", 1003, params_path), log, runtime)
        return [t.text for t in log.of("turn")]

    assert transcript() == transcript()


def test_unreachable_llm_server_is_an_error_outcome(
    runtime: EpisodeRuntime, params_path: str, tmp_path: Path
) -> None:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    params = yaml.safe_load(Path(params_path).read_text())
    params["agent"]["openai"].update(base_url=f"http://127.0.0.1:{port}/v1", retries=0)
    params["agent"]["cache"] = False
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(params))
    log = EventLog()
    outcome = run_episode(EpisodeSpec("openai:tiny", "distinct", 1001, str(path)), log, runtime)
    assert not outcome.complete and outcome.end_reason == "error" and not outcome.success
    assert "cannot connect" in str(outcome.error) and f"127.0.0.1:{port}" in str(outcome.error)
    assert log.events[-1] == ("end", outcome) and outcome.target


def test_bad_sound_mode_is_an_error_outcome_not_an_exception() -> None:
    log = EventLog()
    outcome = run_episode(EpisodeSpec("bayes", "loud", 1), log)
    assert outcome.end_reason == "error" and "sound mode must be one of distinct, indistinct" in str(
        outcome.error
    )
    assert log.events == [("end", outcome)] and outcome.actions == dict.fromkeys(SKILLS, 0)


def test_episode_command_prints_the_transcript_and_records(
    artifacts: Path, runtime: EpisodeRuntime, params_path: str, tmp_path: Path
) -> None:
    _, names = scene_names(runtime, params_path, 1005)
    lines = tmp_path / "lines.txt"
    lines.write_text(f"> robot.touch({names[1]})\n> robot.pick_up({names[1]})\nI guessed.\n")
    out = tmp_path / "episode.mcap"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipeline.cli",
            "episode",
            "--agent",
            f"replay:{lines}",
            "--sound-mode",
            "distinct",
            "--seed",
            "1005",
            "--out",
            str(out),
        ],
        cwd=artifacts,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    printed = run.stdout.strip().splitlines()
    assert printed[0].startswith('Human: "pick up the ') and printed[1] == f"AI: > robot.touch({names[1]})"
    summary = json.loads(printed[-1])
    assert summary["rounds"] == 2 and summary["actions"]["touch"] == 1 and summary["picked"] == names[1]
    assert set(summary) >= {"success", "rounds", "invalid_commands", "actions", "target", "picked"}
    assert out.stat().st_size > 1000 and out.read_bytes()[:5] == b"\x89MCAP"
