"""`benchmarks/reading_check.py`: the agent's next note after one sentence in fixed opening contexts."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from test_agent_serving import make_agent_folder

from benchmarks.reading_check import (
    Probe,
    main,
    opening_contexts,
    paper_probes,
    read_right,
    skill_of,
    table_probes,
)
from pipeline.agent.prompt import PromptTemplate
from pipeline.protocols.paraphrased import Paraphrases


def conversation(*turns: str) -> list[dict[str, str]]:
    """A validation conversation: the system message, then user and assistant turns in turn."""
    roles = ("user", "assistant")
    return [{"role": "system", "content": "You are a robot."}] + [
        {"role": roles[i % 2], "content": text} for i, text in enumerate(turns)
    ]


SCENE = "in the scene contains [red block, blue block]"
PAPER = conversation(
    'Human: "pick up the ceramic block" in the scene that contains [red block, blue block].',
    "ceramic? two robot.weigh(red block)",
    "Human: It weighs 10g.",
    "fibre no one robot.pick_up(blue block)",
)
EXTENDED = conversation(
    f'Human: "pick up the glass block" {SCENE}',
    "glass? two > robot.weigh(red block)",
    "Feedback: It weighs light.",
    "light: plastic no one > robot.pick_up(blue block)",
)
TOUCHED = conversation(
    f'Human: "pick up the glass block" {SCENE}',
    "glass? two > robot.touch(red block)",
    "Feedback: It feels hard.",
    "hard: ceramic no one > robot.pick_up(blue block)",
)


def test_the_contexts_are_one_protocol_s_openings_with_the_skill_asked_for():
    conversations = [PAPER, EXTENDED, TOUCHED, EXTENDED]
    paper = opening_contexts(conversations, paper=True, skill="weigh", limit=5)
    assert [c.messages for c in paper] == [tuple(PAPER[:3])] and paper[0].feedback_prefix == "Human: "
    extended = opening_contexts(conversations, paper=False, skill="weigh", limit=5)
    assert len(extended) == 2 and extended[0].messages == tuple(EXTENDED[:3])
    assert extended[0].feedback_prefix == "Feedback: "
    assert len(opening_contexts(conversations, paper=False, skill="weigh", limit=1)) == 1
    assert [c.messages[-1]["content"] for c in opening_contexts(conversations, False, "touch", 5)] == [
        "glass? two > robot.touch(red block)"
    ]
    assert opening_contexts(conversations, paper=True, skill="touch", limit=5) == []


def test_the_paper_probes_are_table_1_s_weights_and_the_touches_that_name_one_material():
    probes = paper_probes()
    said = {p.said: p.meant for p in probes}
    assert said["It weighs 100g."] == "ceramic" and said["It weighs a little bit heavy."] == "glass"
    assert said["It feels hard and cold."] == "metal" and said["It feels cold and smooth."] == "glass"
    assert "It feels hard." not in said and "It feels soft." not in said  # several materials feel so
    assert len([p for p in probes if p.skill == "weigh"]) == 12 and all(p.paper for p in probes)


def test_a_table_s_probes_are_its_paraphrases_of_sentences_that_name_materials(tmp_path: Path):
    table = tmp_path / "table.tsv"
    table.write_text(
        "original\tparaphrase\n"
        "It weighs light.\tIt is not much of a load.\n"
        "It weighs {grams}g.\tThe balance shows {grams} g.\n"
        "It feels tough.\tIt is sturdy to the fingers.\n"
        "It is probably made of glass.\tIt is likely glass.\n"
    )
    probes = table_probes(Paraphrases.load(table))
    assert [(p.skill, p.said, p.meant) for p in probes] == [
        ("weigh", "It is not much of a load.", "light"),
        ("touch", "It is sturdy to the fingers.", "tough"),
        ("knock_on", "It is likely glass.", "probably glass"),
    ]
    assert skill_of("It weighs 10g.") == "weigh" and skill_of("It sounds dull.") == "knock_on"


def test_a_reading_is_right_by_the_paper_note_s_material_or_the_gist_s_materials():
    paper = Probe("paper", True, "weigh", "It weighs 100g.", "ceramic")
    assert read_right(paper, "ceramic no two robot.weigh(blue block)")
    assert not read_right(paper, "glass no two robot.weigh(blue block)") and not read_right(paper, "")
    fibre = Probe("t.tsv", False, "weigh", "It is almost nothing.", "underweight")
    assert read_right(fibre, "underweight: fibre no one > robot.pick_up(blue block)")
    assert read_right(fibre, "lightweight: fibre no one > robot.pick_up(blue block)")  # fibre's two bands
    assert not read_right(fibre, "light: plastic no one > robot.pick_up(blue block)")
    assert not read_right(fibre, "robot.pick_up(blue block)")  # no note, no reading


def test_the_check_reads_every_probe_that_has_a_context_and_names_those_that_have_none(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
):
    """End to end with an untrained agent (the base model's GGUF in an agent folder): what it reads
    is arbitrary, but every probe with a context is read once per context and counted."""
    agent = make_agent_folder(tmp_path / "agent", PromptTemplate.load("finetuned"))
    dataset = tmp_path / "export"
    dataset.mkdir()
    lines = [PAPER, EXTENDED]
    (dataset / "val.jsonl").write_text("".join(json.dumps({"messages": m}) + "\n" for m in lines))
    table = tmp_path / "table.tsv"
    table.write_text(
        "original\tparaphrase\nIt weighs light.\tIt is not much of a load.\nIt sounds dull.\tA flat knock.\n"
    )
    assert (
        main(["--agent", str(agent), "--dataset", str(dataset), "--contexts", "3", "--table", str(table)])
        == 0
    )
    out = capsys.readouterr().out
    assert "table.tsv: " in out and " of 1 readings right" in out  # one weighing context
    assert " of 12 readings right" in out  # the paper's 12 weights; its touches have no context
    assert "table.tsv: 1 sentence(s) not read: no validation conversation opens with knock_on" in out
    assert "paper: 6 sentence(s) not read: no validation conversation opens with touch" in out


def test_a_missing_export_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    with pytest.raises(SystemExit):
        main(["--dataset", str(tmp_path / "nowhere")])
    assert "nowhere/val.jsonl not found" in capsys.readouterr().err
