"""Reading drills (`matcha export --drills`): each extended-protocol training episode once more,
re-worded by a draw of its own and cut after a line that follows a reading, only that line scored."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
from test_export_wording import FORMS, feedback_of, recorded  # noqa: F401 (`recorded`: a fixture)

from finetune.data import trained_on
from pipeline.agent.transcript import Transcript
from pipeline.cli import main
from pipeline.export.dataset import read_jsonl
from pipeline.export.drills import drill_cuts, read_in_words, unscored_opening

MESSAGES = [
    {"role": "system", "content": "You are a robot."},
    {"role": "user", "content": "Human: scene"},
    {"role": "assistant", "content": "glass? two > robot.weigh(red blok)", "weight": 0},
    {"role": "user", "content": "Feedback: Invalid command."},
    {"role": "assistant", "content": "glass? two > robot.weigh(red block)"},
    {"role": "user", "content": "Feedback: It weighs light."},
    {"role": "assistant", "content": "light: plastic no one > robot.pick_up(blue block)"},
    {"role": "user", "content": "Feedback: It is in the container.\nHuman: Explain."},
    {"role": "assistant", "content": "After 1 observation(s) ..."},
]


def test_a_drill_ends_on_a_line_answering_a_reading_in_words_never_a_number_a_rejection_or_the_explanation():
    transcript = Transcript("pick up the plastic block", ("red block", "blue block", "green block"))
    for speaker, text in [
        ("human", "scene"),
        ("ai", "glass? two > robot.weigh(red blok)"),
        ("system", "Invalid command."),
        ("ai", "glass? two > robot.weigh(red block)"),
        ("feedback", "It weighs light."),
        ("ai", "light: plastic no one > robot.weigh(blue block)"),
        ("feedback", "It weighs 30g."),
        ("ai", "30g: plastic no one > robot.touch(green block)"),
        ("feedback", "The robot failed to touch it."),
        ("ai", "plastic no one > robot.pick_up(green block)"),
        ("feedback", "It is in the container."),
        ("human", "Explain."),
        ("ai", "After 2 observation(s) ..."),
    ]:
        transcript.add(1, speaker, text, 0.0)
    in_words = read_in_words(transcript)
    assert in_words == [False, False, True, False, False, False]
    assert drill_cuts(MESSAGES, [False, False, True, False]) == [6]  # the line after "It weighs light."
    assert drill_cuts(MESSAGES, [False, True, True, False]) == [4, 6]
    assert drill_cuts(MESSAGES, [True, False, False, False]) == []  # a rejected line is never a cut


def test_a_drill_scores_every_line_after_a_reading_not_the_opening_one_nor_a_rejected_one():
    drill = unscored_opening(MESSAGES[2:7])
    assert [m.get("weight") for m in drill if m["role"] == "assistant"] == [0, None, None]
    drill = unscored_opening(MESSAGES[:7])
    assert [m.get("weight") for m in drill if m["role"] == "assistant"] == [0, None, None]
    assert [m["content"] for m in drill] == [m["content"] for m in MESSAGES[:7]]


def export(recorded: Path, out: Path, *arguments: str) -> tuple[list, list, dict]:  # noqa: F811
    sources = [str(recorded / name) for name in sorted(p.name for p in recorded.iterdir()) if name != "lines"]
    assert main(["export", *sources, "--out", str(out), "--val-fraction", "0.3", *arguments]) == 0
    manifest = json.loads((out / "dataset.json").read_text())
    return read_jsonl(out / "train.jsonl"), read_jsonl(out / "val.jsonl"), manifest


def test_the_export_writes_drills_after_their_episodes_in_training_only(recorded: Path, tmp_path: Path):  # noqa: F811
    canonical, _, _ = export(recorded, tmp_path / "canonical")
    plain_train, plain_val, _ = export(recorded, tmp_path / "plain", "--reword", "0.5", "--reword-seed", "3")
    arguments = ("--reword", "0.5", "--reword-seed", "3", "--drills", "2")
    train, val, manifest = export(recorded, tmp_path / "drilled", *arguments)
    assert val == plain_val and len(plain_train) == 4  # seeds 1003 and 1004 of each protocol
    # extended episode, its two drills, the other extended episode, its two drills, the paper episodes
    episodes = [train[0], train[3], *train[6:]]
    assert episodes == plain_train and len(train) == 8
    for episode, drills in ((train[0], train[1:3]), (train[3], train[4:6])):
        assert drills[0] != drills[1]
        for drill in drills:
            assert [m["role"] for m in drill] == [m["role"] for m in episode][: len(drill)]
            lines = [m for m in drill if m["role"] == "assistant"]
            assert [m["content"] for m in lines] == [
                m["content"] for m in episode if m["role"] == "assistant"
            ][: len(lines)]
            assert lines[0]["weight"] == 0 and all("weight" not in m for m in lines[1:])  # none rejected
            assert 2 <= len(lines) < sum(m["role"] == "assistant" for m in episode)  # the explanation is cut
            said = [line for line in feedback_of(canonical[episodes.index(episode)]) if "Feedback: " in line]
            heard = [line for line in feedback_of(drill) if "Feedback: " in line]
            assert heard and len(heard) <= len(said)
            for was, now in zip(said, heard, strict=False):  # re-worded anew, whether the episode was or not
                assert now.removeprefix("Feedback: ") in FORMS.forms(was.removeprefix("Feedback: "))
    assert manifest["splits"]["train"]["drills"] == 4 and manifest["splits"]["val"]["drills"] == 0
    assert manifest["rewording"]["drills"] == 2 and trained_on(manifest)["reading_drills"] == 4
    frame = pd.read_parquet(tmp_path / "drilled" / "train.parquet")
    assert frame["drill"].tolist() == [0, 1, 2, 0, 1, 2, 0, 0]
    assert [json.loads(m) for m in frame["messages"]] == train
    card = (tmp_path / "drilled" / "README.md").read_text()
    assert (
        "Reading drills |" in card
        and "also gives up to 2 reading drill(s)" in card
        and "a weight in grams is no cut" in card
    )
    again, _, _ = export(recorded, tmp_path / "again", *arguments)
    assert again == train  # seeded
