"""The `finetune` stage on a handful of real episodes: the loss falls, the saved agent reloads and
answers executable commands in a scene it never saw; the `finetuned` / `hf:<dir>` specs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from test_export import pipeline_root, recorded  # noqa: F401  (fixtures: real recorded episodes)

from finetune.model import AGENT_MANIFEST
from finetune.train import run_finetune
from pipeline.agent.grammar import parse_command
from pipeline.agent.spec import build_agent, parse_agent_spec
from pipeline.agent.transcript import Transcript, scene_line
from pipeline.cli import main
from pipeline.params import AgentParams, FinetuneParams, HFParams
from pipeline.paths import PERCEPTION_CALIBRATION

# a few steps on the same two conversations: enough for the loss to fall, small enough for 2 cores
TINY = FinetuneParams(
    epochs=3, batch_size=2, learning_rate=0.005, warmup_steps=1, lora_rank=4, lora_layers=4, threads=2
)
UNSEEN = ("purple block on the left", "purple block on the right", "white block")


@pytest.fixture(scope="module")
def trained(recorded: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:  # noqa: F811
    """An agent fine-tuned on the first seed's two episodes (distinct and indistinct)."""
    folder = tmp_path_factory.mktemp("finetune")
    dataset = folder / "dataset"
    assert (
        main(["export", str(recorded), "--out", str(dataset), "--seeds", "100000", "--val-fraction", "0"])
        == 0
    )
    result = run_finetune(dataset, folder / "agent", folder / "finetune.json", folder / "plots", TINY, seed=7)
    return folder, result.metrics | {"curve": result.curve}


def test_the_loss_falls_and_everything_is_written(trained: tuple[Path, dict]) -> None:
    folder, metrics = trained
    losses = [row["train_loss"] for row in metrics["curve"]]
    assert len(losses) == 3 and losses[-1] < losses[0]
    assert metrics["train_episodes"] == 2 and metrics["train_tokens"] > 0
    manifest = json.loads((folder / "agent" / AGENT_MANIFEST).read_text())
    dataset = json.loads((folder / "dataset" / "dataset.json").read_text())
    assert manifest["dataset"]["sha256"] == dataset["sha256"]
    assert len(manifest["base_model"]["sha256"]) == 64 and manifest["training"]["seed"] == 7
    assert json.loads((folder / "finetune.json").read_text())["steps"] == 3
    assert (folder / "plots" / "finetune_loss.png").stat().st_size > 0
    assert (folder / "plots" / "finetune_loss.csv").read_text().startswith("step,epoch,train_loss")


def test_the_saved_agent_reloads_and_answers_a_command_for_an_unseen_scene(
    trained: tuple[Path, dict],
) -> None:
    folder, _ = trained
    agent = build_agent(
        f"hf:{folder / 'agent'}",
        AgentParams(cache=False),
        likelihood_path=folder / PERCEPTION_CALIBRATION,
    )
    assert agent.template.name == "finetuned"  # the template it was trained with, not agent.prompt
    transcript = Transcript(instruction="pick up the glass block", names=UNSEEN)
    transcript.add(0, "human", scene_line("pick up the glass block", UNSEEN), 0.0)
    line = agent.next(transcript)
    assert parse_command(line, UNSEEN).valid, line


def test_specs() -> None:
    assert parse_agent_spec("finetuned").kind == "finetuned"
    assert parse_agent_spec("hf:models/other").argument == "models/other"
    for bad in ("hf", "finetuned:x", "finetuned+grammar"):
        with pytest.raises(ValueError, match="agent"):
            parse_agent_spec(bad)
    with pytest.raises(FileNotFoundError, match="matcha finetune"):
        build_agent(
            "finetuned", AgentParams(hf=HFParams(model_dir=Path("no/such/agent"))), likelihood_path=Path()
        )
