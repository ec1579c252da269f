"""Recording any agent: the README's own loop ("Bring your own agent") against an OpenAI-compatible
server on 127.0.0.1, recorded by `RecordEpisode`, indexed and scored like any setting; episodes
left unexplained or half-way; the `external:<name>` agent kind."""

from __future__ import annotations

import json
import re
from pathlib import Path

import gymnasium
import pandas as pd
import pytest
from helpers_llm_server import completion_reply, scripted_server

from eval.paper import agent_label
from pipeline.agent.prompt import PromptTemplate
from pipeline.agent.spec import build_agent, parse_agent_spec
from pipeline.cli import main
from pipeline.gym import ENV_ID, RecordEpisode
from pipeline.params import load_params
from pipeline.protocols import protocol_rules
from pipeline.protocols.paper import OFFICIAL_PROMPT
from pipeline.record.index import build_index
from pipeline.record.reader import read_episode
from pipeline.types import EndReason

REPO_ROOT = Path(__file__).resolve().parent.parent
SEEDS = (1000, 1001)


def readme_loop() -> str:
    """The Python block of the README's "Bring your own agent" section."""
    section = (REPO_ROOT / "README.md").read_text(encoding="utf-8").split("## Bring your own agent", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.DOTALL)[1]


def test_the_readme_loop_records_an_external_agent_that_index_and_evaluate_score(
    episode_models: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    code = readme_loop()
    runs = tmp_path / "runs" / "my-llm"
    for original, ours in (
        ("range(1000, 1050)", f"range({SEEDS[0]}, {SEEDS[-1] + 1})"),
        ('"runs/my-llm"', repr(str(runs))),
    ):
        assert original in code
        code = code.replace(original, ours)
    monkeypatch.chdir(episode_models)  # the checkout whose models the environment loads (root ".")
    with scripted_server() as (url, script):
        # an unknown object each time: the paper protocol substitutes it, and forces a pick after five;
        # the second line of the completion is not the agent's (the protocol reads the first)
        script.default = (200, completion_reply("> robot.knock_on(the void)\nHuman: It is"), 0.0)
        monkeypatch.setenv("OPENAI_BASE_URL", url)
        exec(compile(code, "README.md", "exec"), {"__name__": "readme"})
    official = PromptTemplate.load(OFFICIAL_PROMPT).text
    bodies = [body for path, body, _headers in script.requests if path == "/v1/completions"]
    assert len(bodies) == len(script.requests) == 2 * 7  # five knocks, the forced pick, the explanation
    assert all(body["prompt"].startswith(official + "\n") and body["temperature"] == 0.0 for body in bodies)
    assert [body["max_tokens"] for body in bodies[:7]] == [16] * 6 + [128]
    files = sorted(runs.glob("*.mcap"))
    assert [path.name for path in files] == [f"paper-external_my-llm-distinct-s{seed}.mcap" for seed in SEEDS]
    record = read_episode(files[0])
    assert record.metadata["episode"]["agent"] == "external:my-llm"
    assert [turn.text for turn in record.turns if turn.speaker == "ai"] == ["> robot.knock_on(the void)"] * 6
    outcome = record.outcome
    assert outcome is not None and outcome.end_reason is EndReason.FORCED_PICK and outcome.complete
    assert outcome.explanation == "> robot.knock_on(the void)"

    assert main(["index", str(runs), "--out", str(tmp_path / "index.parquet")]) == 0
    index = pd.read_parquet(tmp_path / "index.parquet")
    assert index["setting"].tolist() == ["paper-external_my-llm-distinct"] * 2 and index["complete"].all()
    assert (index["invalid_commands"] == 5).all() and (index["actions_pick_up"] == 1).all()
    report, metrics = tmp_path / "table.md", tmp_path / "episodes.json"
    command = ["evaluate", str(runs), "--report", str(report), "--metrics", str(metrics)]
    assert main([*command, "--plots-dir", str(tmp_path / "plots")]) == 0
    successes = int(index["success"].sum())
    row = next(line for line in report.read_text().splitlines() if line.startswith("| `external:my-llm`"))
    assert "ours, paper protocol" in row and agent_label("external:my-llm") in row
    assert f"({successes}/2)" in row
    scores = json.loads(metrics.read_text())
    assert "paper-external_my-llm-distinct" in json.dumps(scores)


def test_episodes_left_unexplained_or_half_way_are_recorded_as_such(
    episode_models: Path, tmp_path: Path
) -> None:
    env = RecordEpisode(gymnasium.make(ENV_ID, root=episode_models), tmp_path, agent="quitter")
    _, info = env.reset(seed=SEEDS[0])
    env.step(f"> robot.pick_up({info['objects'][0]})")  # ended, never explained
    env.reset(seed=SEEDS[1])
    env.step("> robot.weigh(the void)")  # left half-way
    env.close()
    first, second = (read_episode(path) for path in env.recorded)
    ended, left = first.outcome, second.outcome
    assert ended is not None and ended.complete and ended.explanation is None
    assert first.turns[-1].text == "Explain why." and ended.end_reason is EndReason.PICKED
    assert left is not None and not left.complete and left.end_reason is EndReason.ERROR
    assert left.error is not None
    assert left.error.startswith("EpisodeAbandoned: the episode was left after 1 round(s)")
    index, _turns = build_index(tmp_path, tmp_path / "index" / "episodes.parquet", progress=False)
    assert index["complete"].tolist() == [True, False]

    before = env.recorded[0].read_bytes()
    again = RecordEpisode(gymnasium.make(ENV_ID, root=episode_models), tmp_path, agent="quitter")
    with pytest.raises(FileExistsError, match="overwrite=True"):
        again.reset(seed=SEEDS[0])
    assert env.recorded[0].read_bytes() == before and not list(tmp_path.glob(".*partial"))
    skipped = RecordEpisode(
        gymnasium.make(ENV_ID, root=episode_models),
        tmp_path / "odd",
        agent="x",
        episode_trigger=lambda i: i % 2,
    )
    for seed in SEEDS:
        skipped.reset(seed=seed)
    skipped.close()
    assert [path.name for path in skipped.recorded] == [f"paper-external_x-distinct-s{SEEDS[1]}.mcap"]


def test_external_agents_have_a_spec_but_run_only_outside(episode_models: Path, capsys) -> None:
    spec = parse_agent_spec("external:my-llm")
    assert (spec.kind, spec.argument) == ("external", "my-llm")
    rules = protocol_rules("paper", load_params(episode_models / "params.yaml").protocols)
    with pytest.raises(ValueError, match="lives outside the project: drive the Gymnasium environment"):
        build_agent(spec, rules.agent_setup(load_params(episode_models / "params.yaml").agent, Path("x")))
    with pytest.raises(ValueError, match="needs an argument"):
        parse_agent_spec("external")
    params = str(episode_models / "params.yaml")
    command = [
        "--params",
        params,
        "episode",
        "--agent",
        "external:me",
        "--sound-mode",
        "distinct",
        "--seed",
        "1",
    ]
    assert main(command) == 2
    assert "RecordEpisode" in capsys.readouterr().err
    assert (
        agent_label("external:me")
        == "external agent: me (its own loop, recorded through the Gymnasium environment)"
    )
