"""`matcha index`: episodes and turns tables from real recorded episodes, incremental re-indexing."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers_damage import flip_bit, largest_chunk_middle, summary_start
from helpers_episodes import planner_episode

from pipeline.agent.observers import EpisodeEvents
from pipeline.cli import main
from pipeline.episodes.output import is_complete
from pipeline.record import index as index_module
from pipeline.record.index import EPISODE_COLUMNS, SUMMARY_CUT_ERROR, TRUNCATED_ERROR, build_index
from pipeline.record.writer import McapRecorder
from pipeline.types import Skill

pytestmark = pytest.mark.usefixtures("episode_models")  # real episodes need trained models

BRIEF_COLUMNS = [
    "episode_id",
    "setting",
    "protocol",
    "agent",
    "model",
    "sound_mode",
    "weight_mode",
    "sound_words",
    "clip_pool",
    "wording_table",
    "wording_table_sha256",
    "prompt_hash",
    "llm_mode",
    "seed",
    "instruction",
    "target",
    "target_material",
    "materials",
    "feedback_said",
    "success",
    "picked",
    "picked_material",
    "rounds",
    "invalid_commands",
    "command_lines",
    "actions_knock_on",
    "actions_touch",
    "actions_weigh",
    "actions_pick_up",
    "end_reason",
    "sim_duration_s",
    "wall_duration_s",
    "prompt_tokens",
    "completion_tokens",
    "llm_latency_s",
    "complete",
    "error",
    "path",
]


def _record(path: Path, episode: EpisodeEvents, outcome: dict | None = None) -> None:
    with McapRecorder(path) as recorder:
        episode.replay(recorder, outcome=outcome)


@pytest.fixture()
def episode_dir(tmp_path: Path) -> Path:
    """Real episodes: a success, a wrong pick (the random planner's: under the paper protocol the
    sound rule picks right), a crash (exception), one failed before its scene, one cut short."""
    folder = tmp_path / "episodes"
    bayes, rule = folder / "paper-bayes-distinct", folder / "paper-random-distinct"
    bayes.mkdir(parents=True)
    rule.mkdir()
    _record(bayes / "paper-bayes-distinct-s0.mcap", planner_episode("bayes", 0))
    _record(rule / "paper-random-distinct-s0.mcap", planner_episode("random", 0))
    with pytest.raises(RuntimeError), McapRecorder(bayes / "paper-bayes-distinct-s2.mcap") as recorder:
        planner_episode("bayes", 2).replay(recorder, skills=1)
        raise RuntimeError("the backend went away")
    with pytest.raises(OSError), McapRecorder(bayes / "paper-bayes-distinct-s4.mcap"):
        raise OSError("the world could not be built")  # before on_scene: no episode metadata
    cut = bayes / "paper-bayes-distinct-s3.mcap"
    _record(cut, planner_episode("bayes", 3))
    data = cut.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.6)])
    return folder


def _actions(row: dict) -> dict[str, int]:
    return {skill: row[f"actions_{skill}"] for skill in Skill}


def test_index_columns_and_values(episode_dir: Path) -> None:
    episodes, turns = build_index(episode_dir, episode_dir / "index.parquet", progress=False)
    assert list(episodes.columns[: len(EPISODE_COLUMNS)]) == BRIEF_COLUMNS
    rows = {Path(p).stem: row for p, row in zip(episodes["path"], episodes.to_dict("records"), strict=True)}
    bayes = planner_episode("bayes", 0)
    scene, outcome = bayes.scene, bayes.outcome
    ok = rows["paper-bayes-distinct-s0"]
    assert ok["episode_id"] == "paper-bayes-distinct-s0" and ok["setting"] == "paper-bayes-distinct"
    assert ok["seed"] == 0 and ok["protocol"] == "paper"
    assert ok["agent"] == "bayes" and ok["sound_mode"] == "distinct"
    assert ok["weight_mode"] == bayes.metadata.weight_mode and ok["model"] == bayes.metadata.model
    assert (
        ok["target"] == scene.by_id(scene.target_id).name and ok["target_material"] == scene.target_material
    )
    assert list(ok["materials"]) == [o.truth.material for o in scene.objects]
    assert list(ok["feedback_said"]) == sorted({t.text for t in bayes.turns if t.speaker == "feedback"})
    assert ok["wording_table"] == ok["wording_table_sha256"] == ""  # not a paraphrased episode
    assert ok["success"] and ok["complete"] and ok["picked"] == outcome.picked
    assert ok["picked_material"] == scene.target_material
    assert _actions(ok) == outcome.actions and ok["rounds"] == outcome.rounds
    assert ok["command_lines"] == outcome.command_lines == outcome.rounds  # every bayes line is a command
    assert ok["llm_mode"] == ""  # a planner reads no prompt
    assert ok["end_reason"] == "picked" and ok["error"] is None
    assert ok["prompt_tokens"] == ok["completion_tokens"] == 0 and ok["llm_latency_s"] == 0.0  # a planner
    assert ok["sim_duration_s"] == pytest.approx(outcome.sim_duration_s)
    assert ok["wall_duration_s"] == pytest.approx(outcome.wall_duration_s)
    rule = planner_episode("random", 0)
    wrong = rows["paper-random-distinct-s0"]
    picked = rule.scene.by_name(rule.outcome.picked)
    assert not rule.outcome.success and not wrong["success"] and wrong["picked"] == picked.name
    assert wrong["picked_material"] == picked.truth.material != wrong["target_material"]
    assert wrong["setting"] == "paper-random-distinct" and wrong["rounds"] == rule.outcome.rounds
    assert wrong["protocol"] == "paper"
    crashed = rows["paper-bayes-distinct-s2"]
    assert not crashed["complete"] and crashed["end_reason"] == "error"
    assert "backend went away" in crashed["error"]
    early = rows["paper-bayes-distinct-s4"]
    assert early["episode_id"] == "paper-bayes-distinct-s4" and early["setting"] == "paper-bayes-distinct"
    assert early["protocol"] == "paper"  # from the setting in the file name
    assert early["seed"] == 4 and not early["complete"] and "world could not be built" in early["error"]
    cut = rows["paper-bayes-distinct-s3"]
    assert not cut["complete"] and not cut["success"] and cut["end_reason"] == "truncated"
    assert cut["error"] == TRUNCATED_ERROR and sum(_actions(cut).values()) >= 1
    cut_outcome = planner_episode("bayes", 3).outcome
    assert 1 <= cut["command_lines"] <= cut_outcome.command_lines  # the rounds answered before the cut
    assert 0 < cut["sim_duration_s"] < cut_outcome.sim_duration_s
    assert set(turns.columns) >= {"episode_id", "round", "speaker", "text", "sim_time"}
    ok_turns = turns[turns["path"] == ok["path"]]
    assert list(ok_turns["speaker"]) == [turn.speaker for turn in bayes.turns]
    assert list(ok_turns["text"]) == [turn.text for turn in bayes.turns]
    np.testing.assert_allclose(ok_turns["sim_time"], [turn.sim_time for turn in bayes.turns], atol=1e-9)
    assert (
        len(turns[turns["episode_id"] == "paper-bayes-distinct-s2"]) == 2
    )  # the human's and the first ai turn


def test_reindexing_reads_only_changed_files(episode_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = episode_dir / "index.parquet"
    first, first_turns = build_index(episode_dir, out, progress=False)
    read: list[Path] = []
    real = index_module.read_episode
    monkeypatch.setattr(index_module, "read_episode", lambda path: read.append(path) or real(path))
    again, again_turns = build_index(episode_dir, out, progress=False)
    assert read == []
    pd.testing.assert_frame_equal(first.drop(columns="materials"), again.drop(columns="materials"))
    assert len(again_turns) == len(first_turns)
    changed = episode_dir / "paper-random-distinct" / "paper-random-distinct-s0.mcap"
    rule = planner_episode("random", 0)
    target = rule.scene.by_id(rule.scene.target_id).name
    _record(changed, rule, {"success": True, "picked": target})  # now a success
    os.utime(changed, ns=(1, 1))
    third, _ = build_index(episode_dir, out, progress=False)
    assert read == [changed]
    assert third.set_index("episode_id").loc["paper-random-distinct-s0", "success"]


def test_index_command_writes_both_tables(episode_dir: Path, capsys: pytest.CaptureFixture) -> None:
    out = episode_dir / "index.parquet"
    assert main(["index", str(episode_dir), "--out", str(out)]) == 0
    assert "indexed 5 episodes" in capsys.readouterr().out
    assert len(pd.read_parquet(out)) == 5 and len(pd.read_parquet(episode_dir / "turns.parquet")) > 0
    assert main(["index", str(episode_dir / "nowhere")]) == 2
    assert "nowhere" in capsys.readouterr().err


def test_index_refuses_a_file_that_is_not_an_episode(tmp_path: Path) -> None:
    from mcap.writer import Writer

    with (tmp_path / "other.mcap").open("wb") as stream:
        writer = Writer(stream)
        writer.start()
        writer.finish()
    with pytest.raises(ValueError, match=r"other\.mcap"):
        build_index(tmp_path, tmp_path / "index.parquet", progress=False)


def test_a_recording_under_two_names_is_indexed_once(
    episode_dir: Path, capsys: pytest.CaptureFixture
) -> None:
    original = episode_dir / "paper-bayes-distinct" / "paper-bayes-distinct-s0.mcap"
    (episode_dir / "backup").mkdir()
    copy = episode_dir / "backup" / "a copy.mcap"
    copy.write_bytes(original.read_bytes())
    out = episode_dir / "index.parquet"
    episodes, turns = build_index(episode_dir, out, progress=False)
    assert len(episodes) == 5 and episodes["episode_id"].is_unique
    assert episodes.set_index("episode_id").loc["paper-bayes-distinct-s0", "path"] == str(original)
    assert str(copy) not in set(turns["path"]) and str(original) in set(turns["path"])
    said = capsys.readouterr().err
    assert f"left out {copy}: episode paper-bayes-distinct-s0 again ({original} is the one counted)" in said
    assert main(["index", str(episode_dir), "--out", str(out)]) == 0
    assert "indexed 5 episodes" in capsys.readouterr().out


def test_a_file_damaged_in_place_with_its_times_restored_is_read_again(
    episode_dir: Path, capsys: pytest.CaptureFixture
) -> None:
    out = episode_dir / "index.parquet"
    damaged = episode_dir / "paper-random-distinct" / "paper-random-distinct-s0.mcap"
    assert str(damaged) in set(build_index(episode_dir, out, progress=False)[0]["path"])
    before = damaged.stat()
    flip_bit(damaged, largest_chunk_middle(damaged))  # same size; its times put back below
    os.utime(damaged, ns=(before.st_atime_ns, before.st_mtime_ns))
    assert damaged.stat().st_mtime_ns == before.st_mtime_ns
    capsys.readouterr()
    episodes, turns = build_index(episode_dir, out, progress=False)
    assert str(damaged) not in set(episodes["path"]) and str(damaged) not in set(turns["path"])
    assert (
        f"index: skipped {damaged}: the checksum of its data section does not match"
        in capsys.readouterr().err
    )
    assert main(["show", str(damaged)]) == 2  # as `show` says


def test_a_file_cut_inside_its_summary_is_incomplete_as_for_generate(episode_dir: Path) -> None:
    cut = episode_dir / "paper-bayes-distinct" / "paper-bayes-distinct-s0.mcap"
    data, summary = cut.read_bytes(), summary_start(cut)
    cut.write_bytes(data[: (summary + len(data)) // 2])  # the data section whole, half the summary
    assert not is_complete(cut)  # what `generate` decides: it records the episode again
    episodes, _ = build_index(episode_dir, episode_dir / "index.parquet", progress=False)
    row = episodes.set_index("path").loc[str(cut)]
    assert not row["complete"] and not row["success"] and row["end_reason"] == "truncated"
    assert row["error"] == SUMMARY_CUT_ERROR
