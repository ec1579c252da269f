"""`matcha index`: episodes and turns tables from MCAP files, incremental re-indexing."""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd
import pytest

from pipeline.cli import main
from pipeline.record import index as index_module
from pipeline.record import synthetic as syn
from pipeline.record.index import EPISODE_COLUMNS, TRUNCATED_ERROR, build_index
from pipeline.record.writer import McapRecorder

BRIEF_COLUMNS = [
    "episode_id",
    "setting",
    "agent",
    "model",
    "sound_mode",
    "weight_mode",
    "seed",
    "instruction",
    "target",
    "target_material",
    "materials",
    "success",
    "picked",
    "picked_material",
    "rounds",
    "invalid_commands",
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


def _record(path: Path, seed: int, episode_id: str, changes: dict | None = None) -> None:
    world, scene = syn.make_world(), syn.make_scene(seed)
    with McapRecorder(path, world) as recorder:
        syn.play_episode(recorder, world, scene, episode_id, changes, rate_hz=20.0, frames_per_skill=1)


@pytest.fixture()
def episode_dir(tmp_path: Path) -> Path:
    """Known episodes: success, wrong pick, crashed (exception), failed before its scene, cut short."""
    folder = tmp_path / "episodes"
    (folder / "bayes-distinct").mkdir(parents=True)
    (folder / "random-indistinct").mkdir()
    _record(folder / "bayes-distinct" / "bayes-distinct-s0.mcap", 0, "bayes-distinct-s0")
    _record(
        folder / "random-indistinct" / "random-indistinct-s1.mcap",
        1,
        "random-indistinct-s1",
        {"success": False, "picked": "blue block", "invalid_commands": 2, "rounds": 5},
    )
    world, scene = syn.make_world(), syn.make_scene(2)
    with (
        pytest.raises(RuntimeError),
        McapRecorder(folder / "bayes-distinct" / "bayes-distinct-s2.mcap", world) as rec,
    ):
        rec.on_scene(scene, syn.episode_metadata(scene, "bayes-distinct-s2"))
        raise RuntimeError("the backend went away")
    with pytest.raises(OSError), McapRecorder(folder / "bayes-distinct" / "bayes-distinct-s4.mcap") as rec:
        raise OSError("the world could not be built")  # before on_scene: no episode metadata
    whole = folder / "bayes-distinct" / "bayes-distinct-s0.mcap"
    data = whole.read_bytes()
    (folder / "bayes-distinct" / "bayes-distinct-s3.mcap").write_bytes(data[: int(len(data) * 0.6)])
    return folder


def test_index_columns_and_values(episode_dir: Path) -> None:
    episodes, turns = build_index(episode_dir, episode_dir / "index.parquet", progress=False)
    assert list(episodes.columns[: len(EPISODE_COLUMNS)]) == BRIEF_COLUMNS
    rows = {Path(p).stem: row for p, row in zip(episodes["path"], episodes.to_dict("records"), strict=True)}
    ok = rows["bayes-distinct-s0"]
    assert ok["episode_id"] == "bayes-distinct-s0" and ok["setting"] == "bayes-distinct" and ok["seed"] == 0
    assert ok["agent"] == "bayes" and ok["sound_mode"] == "distinct" and ok["weight_mode"] == "numeric"
    assert ok["target"] == "yellow block" and ok["target_material"] == "glass"
    assert list(ok["materials"]) == ["glass", "metal", "plastic"]
    assert (
        ok["success"]
        and ok["complete"]
        and ok["picked"] == "yellow block"
        and ok["picked_material"] == "glass"
    )
    assert (ok["actions_knock_on"], ok["actions_touch"], ok["actions_weigh"], ok["actions_pick_up"]) == (
        1,
        0,
        1,
        1,
    )
    assert ok["rounds"] == 3 and ok["end_reason"] == "picked" and ok["error"] is None
    assert (
        ok["prompt_tokens"] == 1506
        and ok["completion_tokens"] == 27
        and ok["llm_latency_s"] == pytest.approx(0.75)
    )
    assert ok["sim_duration_s"] == pytest.approx(9.0) and ok["wall_duration_s"] == pytest.approx(1.5)
    wrong = rows["random-indistinct-s1"]
    assert not wrong["success"] and wrong["picked"] == "blue block" and wrong["picked_material"] == "metal"
    assert wrong["invalid_commands"] == 2 and wrong["rounds"] == 5 and wrong["setting"] == "random-indistinct"
    crashed = rows["bayes-distinct-s2"]
    assert (
        not crashed["complete"]
        and crashed["end_reason"] == "error"
        and "backend went away" in crashed["error"]
    )
    early = rows["bayes-distinct-s4"]
    assert early["episode_id"] == "bayes-distinct-s4" and early["setting"] == "bayes-distinct"
    assert early["seed"] == 4 and not early["complete"] and "world could not be built" in early["error"]
    cut = rows["bayes-distinct-s3"]
    assert not cut["complete"] and not cut["success"] and cut["end_reason"] == "truncated"
    assert cut["error"] == TRUNCATED_ERROR and cut["actions_knock_on"] >= 1 and cut["sim_duration_s"] > 0
    assert set(turns.columns) >= {"episode_id", "round", "speaker", "text", "sim_time"}
    ok_turns = turns[turns["path"] == ok["path"]]
    assert list(ok_turns["speaker"]) == [
        "human",
        "ai",
        "feedback",
        "ai",
        "feedback",
        "ai",
        "feedback",
        "explanation",
    ]
    assert ok_turns["text"].iloc[1] == "> robot.knock_on(yellow block)"
    assert len(turns[turns["episode_id"] == "bayes-distinct-s2"]) == 0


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
    changed = episode_dir / "random-indistinct" / "random-indistinct-s1.mcap"
    _record(changed, 1, "random-indistinct-s1")  # now a success
    os.utime(changed, ns=(1, 1))
    third, _ = build_index(episode_dir, out, progress=False)
    assert read == [changed]
    assert third.set_index("episode_id").loc["random-indistinct-s1", "success"]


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
