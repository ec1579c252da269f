"""Whole episodes: MuJoCo world × perceiver × agent × observer, on a repository copy where
`dvc repro calibrate` made the sound model and the perception calibration."""

from __future__ import annotations

import dataclasses
import json
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from helpers_audio import REPO_PARAMS

from pipeline.agent.observers import NullObserver
from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec, safe_name
from pipeline.params import Params, load_params
from pipeline.perception.scene import observe_scene
from pipeline.types import (
    SKILLS,
    EpisodeMetadata,
    EpisodeOutcome,
    Feedback,
    LLMCall,
    Protocol,
    Scene,
    SkillResult,
    Turn,
)
from pipeline.world.scenario import sample_scenario

ARTIFACTS = ("models/perception.json", "models/sound.pt", "datasets/ycb_impact/clips.parquet")
SEEDS = range(1000, 1006)
PROTOCOLS = (Protocol.PAPER, Protocol.EXTENDED)  # planners do not run under paraphrased (its own tests)


class EventLog(NullObserver):
    """Keeps every event in order."""

    def __init__(self) -> None:
        self.events: list[tuple[str, Any]] = []

    def on_scene(self, scene: Scene, metadata: EpisodeMetadata) -> None:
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
def params(artifacts: Path) -> Params:
    return load_params(artifacts / "params.yaml")


@pytest.fixture(scope="session")
def runtime(artifacts: Path, params: Params) -> EpisodeRuntime:
    return EpisodeRuntime(params, render=False, root=artifacts)


@pytest.fixture(scope="session")
def planner_outcomes(runtime: EpisodeRuntime) -> dict[str, list[EpisodeOutcome]]:
    return {
        f"{protocol}-{agent}-{mode}": [
            run_episode(EpisodeSpec(agent, mode, seed, protocol), runtime) for seed in SEEDS
        ]
        for protocol in PROTOCOLS
        for agent in ("bayes", "sound_rule")
        for mode in ("distinct", "indistinct")
    }


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_bayes_succeeds_at_least_as_often_as_sound_rule(
    planner_outcomes: dict[str, list[EpisodeOutcome]], protocol: Protocol
) -> None:
    """Under both protocols, within bayes's budget of exploring actions. Not with fewer actions: the
    calibration hears the train clips (through the out-of-fold models), the episodes the release's
    test clips, another recording session, whose sentences are less sharp than calibrated (a
    two-class sentence the calibration calls weak evidence makes bayes knock again, up to its
    budget); its action counts at full size are in `python -m benchmarks.agent`."""
    for mode in ("distinct", "indistinct"):
        bayes = planner_outcomes[f"{protocol}-bayes-{mode}"]
        rule = planner_outcomes[f"{protocol}-sound_rule-{mode}"]
        assert all(o.complete and o.invalid_commands == 0 for o in bayes + rule), [
            o.error for o in bayes + rule
        ]
        assert sum(o.success for o in bayes) >= sum(o.success for o in rule)
        assert sum(o.success for o in bayes) >= 0.8 * len(bayes)
        exploring = [sum(o.actions.values()) - o.actions["pick_up"] for o in bayes]
        assert max(exploring) <= load_params(REPO_PARAMS).agent.bayes.max_actions
        assert all(o.actions["pick_up"] == 1 and o.end_reason == "picked" for o in bayes)


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_sound_rule_finds_fibre_targets(runtime: EpisodeRuntime, protocol: Protocol) -> None:
    # fibre has no recordings: the rule must read both protocols' sentences for a silent knock
    seeds = [s for s in range(1000, 1100) if sample_scenario(s).target_material == "fibre"][:2]
    outcomes = [run_episode(EpisodeSpec("sound_rule", "distinct", s, protocol), runtime) for s in seeds]
    assert len(outcomes) == 2 and all(o.success for o in outcomes), [o.explanation for o in outcomes]


def scene_names(runtime: EpisodeRuntime, seed: int) -> tuple[Scene, list[str]]:
    scene, _frame = observe_scene(runtime.world, seed)
    return scene, scene.names


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_replayed_episode_emits_every_event_in_time_order(
    runtime: EpisodeRuntime, tmp_path: Path, protocol: Protocol
) -> None:
    scene, names = scene_names(runtime, 1234)
    target = scene.by_id(scene.target_id).name
    lines = tmp_path / "lines.txt"
    lines.write_text(
        f"> robot.knock_on({names[0]})\n> robot.weigh(metal block)\n> robot.pick_up({target})\nbecause\n"
    )
    log = EventLog()
    outcome = run_episode(EpisodeSpec(f"replay:{lines}", "indistinct", 1234, protocol), runtime, log)
    assert (
        outcome.complete and outcome.success and outcome.picked == target and outcome.explanation == "because"
    )
    assert (outcome.rounds, outcome.invalid_commands) == (3, 1)
    paper = protocol is Protocol.PAPER
    weighed = 1 if paper else 0  # paper: the invalid weigh runs on a random object
    assert outcome.actions == {"knock_on": 1, "touch": 0, "weigh": weighed, "pick_up": 1}
    assert log.events[0][0] == "scene" and log.events[-1] == ("end", outcome)
    _, metadata = log.of("scene")[0]
    assert metadata.episode_id == f"{protocol}-{safe_name(f'replay:{lines}')}-indistinct-s1234"
    assert ":" not in metadata.episode_id and "/" not in metadata.episode_id
    assert metadata.agent == f"replay:{lines}"  # the spec itself stays in the metadata
    assert metadata.sound_mode == "indistinct" and metadata.protocol == protocol
    assert metadata.prompt_hash and "robot.knock_on()" in metadata.prompt and metadata.params["agent"]
    assert metadata.prompt.startswith("The followings are conversations") == paper
    skills = log.of("skill")
    # paper: the invalid weigh runs on a random object; extended: it is rejected
    expected = ["knock_on", "weigh", "pick_up"] if paper else ["knock_on", "pick_up"]
    assert [r.skill for r, _ in skills] == expected and skills[0][1].audio is not None
    turns = log.of("turn")
    assert [t.speaker for t in turns] == [
        "human",
        "ai",
        "feedback",
        "ai",
        "system",  # paper: the note and the random object's feedback; extended: the rejection
        "ai",
        "feedback",  # paper: "Explain why."
        *([] if paper else ["human"]),  # extended: the explanation question
        "explanation",
    ]
    assert turns[2].text == skills[0][1].text and turns[2].text.startswith("It sounds")
    if paper:
        assert turns[4].text.startswith("Invalid target. Randomly weigh the ")
        assert turns[4].text.endswith(skills[1][1].text)
    assert len(log.of("llm")) == 4
    times = [t.sim_time for t in turns]
    assert times == sorted(times) and times[-1] > 0


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_episodes_are_deterministic(runtime: EpisodeRuntime, protocol: Protocol) -> None:
    def transcript() -> list[str]:
        log = EventLog()
        run_episode(EpisodeSpec("bayes", "indistinct", 1003, protocol), runtime, log)
        return [t.text for t in log.of("turn")]

    assert transcript() == transcript()


@pytest.mark.parametrize("objects", [2, 4])
def test_episodes_run_with_two_and_four_objects(artifacts: Path, params: Params, objects: int) -> None:
    world = dataclasses.replace(params.world, objects=objects)
    runtime = EpisodeRuntime(dataclasses.replace(params, world=world), render=False, root=artifacts)
    for seed in (1000, 1001):
        log = EventLog()
        outcome = run_episode(EpisodeSpec("bayes", "distinct", seed, Protocol.PAPER), runtime, log)
        scene, _ = log.of("scene")[0]
        assert outcome.complete, outcome.error
        assert len(scene.names) == objects and len(set(scene.names)) == objects
        assert f"contains [{', '.join(scene.names)}]" in log.of("turn")[0].text


def test_agent_specs_become_safe_file_names() -> None:
    spec = EpisodeSpec("openai:gpt-4o-mini+grammar", "distinct", 1000, Protocol.EXTENDED)
    assert spec.episode_id == "extended-openai_gpt-4o-mini+grammar-distinct-s1000"
    assert safe_name("gguf:/models/m.gguf") == "gguf__models_m.gguf" and safe_name("bayes") == "bayes"


def test_unreachable_llm_server_is_an_error_outcome(artifacts: Path, tmp_path: Path) -> None:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    document = yaml.safe_load((artifacts / "params.yaml").read_text())
    document["agent"]["openai"].update(base_url=f"http://127.0.0.1:{port}/v1", retries=0)
    document["agent"]["cache"] = False
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(document))
    runtime = EpisodeRuntime(load_params(path), render=False, root=artifacts)
    log = EventLog()
    outcome = run_episode(EpisodeSpec("openai:tiny", "distinct", 1001, Protocol.PAPER), runtime, log)
    assert not outcome.complete and outcome.end_reason == "error" and not outcome.success
    assert "cannot connect" in str(outcome.error) and f"127.0.0.1:{port}" in str(outcome.error)
    assert log.events[-1] == ("end", outcome) and outcome.target


def test_bad_sound_mode_or_protocol_is_refused_by_the_spec() -> None:
    with pytest.raises(ValueError, match="'loud' is not a valid SoundMode"):
        EpisodeSpec("bayes", "loud", 1)
    with pytest.raises(ValueError, match="'ours' is not a valid Protocol"):
        EpisodeSpec("bayes", "distinct", 1, "ours")


def test_a_failure_inside_an_episode_is_an_error_outcome_not_an_exception(
    artifacts: Path, params: Params
) -> None:
    runtime = EpisodeRuntime(params, render=False, root=artifacts / "nowhere")  # no calibration there
    log = EventLog()
    outcome = run_episode(EpisodeSpec("bayes", "distinct", 1000), runtime, log)
    assert outcome.end_reason == "error" and "perception calibration" in str(outcome.error)
    assert log.events == [("end", outcome)] and outcome.actions == dict.fromkeys(SKILLS, 0)


def test_episode_command_prints_the_transcript_and_records(
    artifacts: Path, runtime: EpisodeRuntime, tmp_path: Path
) -> None:
    _, names = scene_names(runtime, 1005)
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
            "--protocol",
            "extended",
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
