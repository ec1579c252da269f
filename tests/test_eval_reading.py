"""`eval.reading`: the gist an agent's notes give of each sentence, against the sentence it stands
for, traced back through the paraphrase table."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from eval.reading import Reading, episode_readings, reading_rows, setting_readings
from pipeline.agent.planners.gist import note_gist
from pipeline.digests import file_sha256
from pipeline.protocols.extended import extended_sentences
from pipeline.protocols.paraphrased import PARAPHRASES, Paraphrases, Row

TABLE = Paraphrases.load(PARAPHRASES)


def test_the_table_read_backwards_gives_every_sentence_back():
    backwards = TABLE.inverted()
    for sentence in [*extended_sentences(), "It weighs 148g."]:
        assert backwards.paraphrase(TABLE.paraphrase(sentence)) == sentence


def test_a_table_with_two_rows_of_one_paraphrase_cannot_be_read_backwards(tmp_path: Path):
    rows = [Row(2, "It weighs light.", "Light."), Row(3, "It weighs lightweight.", "Light.")]
    with pytest.raises(ValueError, match="line 3"):
        Paraphrases(rows, PARAPHRASES).inverted()


def test_a_note_gives_its_gist_before_the_colon_and_a_bare_line_none():
    assert note_gist("a little bit heavy: glass yes one > robot.pick_up(red block)") == "a little bit heavy"
    assert note_gist("glass? three > robot.weigh(red block)") == ""
    assert note_gist("plastic no two robot.weigh(red block)") == ""  # the paper protocol's lines
    assert note_gist("> robot.weigh(red: block)") == ""


def test_each_sentence_is_scored_against_the_canonical_gist_it_stands_for():
    said = [TABLE.paraphrase(s) for s in ("It weighs heavy.", "It weighs light.", "It weighs underweight.")]
    turns = [
        ("human", "scene"),
        ("ai", "glass? three > robot.weigh(red block)"),
        ("feedback", said[0]),
        ("ai", "heavy: metal no two > robot.weigh(blue block)"),
        ("feedback", said[1]),
        ("ai", "lightweight: fibre no one > robot.weigh(green block)"),
        ("feedback", said[2]),
        ("ai", "lightweight: fibre no one > robot.pick_up(red block)"),  # fibre's other word
        ("feedback", TABLE.paraphrase("It is in the container.")),  # no gist: not a reading
        ("explanation", "because"),
    ]
    readings = episode_readings(turns, TABLE.inverted().paraphrase)

    assert readings == [
        Reading(said[0], "heavy", "heavy"),
        Reading(said[1], "light", "lightweight"),
        Reading(said[2], "underweight", "lightweight"),
    ]
    assert [r.right for r in readings] == [True, False, True]
    assert Reading("It weighs 150g.", "150g", "150g").right and not Reading("x", "150g", "148g").right
    rows = reading_rows(readings)
    assert f"| {said[1]} | `light` | 0/1 | `lightweight` 1 |" in rows


def episode_tables(table: Path, sha256: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """An index of one paraphrased and one paper episode, as `matcha index` writes its columns."""
    episodes = pd.DataFrame(
        {
            "episode_id": ["para-s1", "paper-s1"],
            "setting": ["paraphrased-finetuned-distinct", "paper-finetuned-distinct"],
            "protocol": ["paraphrased", "paper"],
            "wording_table": [str(table), ""],
            "wording_table_sha256": [sha256, ""],
        }
    )
    lines = [
        ("para-s1", 1, "ai", "glass? two > robot.weigh(red block)"),
        ("para-s1", 1, "feedback", TABLE.paraphrase("It weighs a little bit heavy.")),
        ("para-s1", 2, "ai", "a little bit heavy: glass yes one > robot.pick_up(red block)"),
        ("paper-s1", 1, "ai", "glass? two robot.weigh(red block)"),
        ("paper-s1", 1, "feedback", "It weighs 150g."),
        ("paper-s1", 2, "ai", "glass yes one robot.pick_up(red block)"),
    ]
    turns = pd.DataFrame(lines, columns=["episode_id", "round", "speaker", "text"]).assign(sim_time=0.0)
    return episodes, turns


def test_recorded_episodes_are_traced_back_through_the_table_they_name(tmp_path: Path):
    table = tmp_path / "theirs.tsv"
    table.write_bytes(PARAPHRASES.read_bytes())
    found = setting_readings(*episode_tables(table, file_sha256(table)))

    assert list(found) == ["paraphrased-finetuned-distinct"]  # the paper protocol's notes give no gist
    readings = found["paraphrased-finetuned-distinct"]
    assert [(r.meant, r.right) for r in readings] == [("a little bit heavy", True)]

    table.write_text(table.read_text() + "\n", encoding="utf-8")  # changed since: not traced
    assert setting_readings(*episode_tables(table, file_sha256(PARAPHRASES))) == {}


def test_a_setting_whose_agent_writes_no_gist_is_left_out(tmp_path: Path):
    episodes, turns = episode_tables(PARAPHRASES, file_sha256(PARAPHRASES))
    turns["text"] = turns["text"].str.replace(r"^[^>]*> ", "> ", regex=True)  # commands without notes
    assert setting_readings(episodes, turns) == {}
