"""`matcha export --format hf`: recorded episodes as a Hugging Face dataset, written by `datasets`
and loaded back by `datasets.load_dataset` (offline), field by field against the recordings."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers_damage import flip_bit, largest_chunk_middle

import pipeline.export.hf as hf
from pipeline.agent.prompt import PromptTemplate
from pipeline.cli import main
from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.export.conversation import read_conversation
from pipeline.params import ProtocolsParams, load_params
from pipeline.protocols import protocol_rules
from pipeline.record import topics as t
from pipeline.record.index import build_index
from pipeline.record.reader import read_episode
from pipeline.record.writer import McapRecorder

# sound_rule knocks, bayes touches and weighs
SETTINGS = (
    ("paper", "sound_rule", "distinct", (1000, 1001, 1002)),
    ("extended", "bayes", "indistinct", (1000, 1001)),
)


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory, episode_models: Path) -> Path:
    """Real episodes recorded as `generate` records them (camera frames after every skill)."""
    folder = tmp_path_factory.mktemp("episodes")
    runtime = EpisodeRuntime(load_params(episode_models / "params.yaml"), root=episode_models)
    for protocol, agent, mode, seeds in SETTINGS:
        for seed in seeds:
            spec = EpisodeSpec(agent, mode, seed, protocol)
            (folder / spec.setting).mkdir(exist_ok=True)
            with McapRecorder(folder / spec.setting / f"{spec.episode_id}.mcap") as recorder:
                assert run_episode(spec, runtime, recorder).complete
    return folder


@pytest.fixture
def offline(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """`datasets` and the Hub client told they are offline; a cache folder of the test's own."""
    import datasets
    import huggingface_hub.constants

    monkeypatch.setattr(datasets.config, "HF_HUB_OFFLINE", True)
    monkeypatch.setattr(datasets.config, "HF_DATASETS_OFFLINE", True)
    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_OFFLINE", True)
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_DATASETS_OFFLINE", "1")
    return tmp_path / "hf-cache"


def export(sources: Path, out: Path, *options: str) -> int:
    return main(["export", str(sources), "--out", str(out), "--format", "hf", *options])


def chat_rules(name: str):
    return protocol_rules(name, ProtocolsParams()).chat


def test_the_dataset_loads_with_datasets_and_holds_what_was_recorded(
    recordings: Path, tmp_path: Path, offline: Path
) -> None:
    import datasets

    out = tmp_path / "hf"
    assert export(recordings, out, "--val-fraction", "0.3") == 0
    index, _turns = build_index(recordings, tmp_path / "index.parquet", progress=False)
    by_id = index.set_index("episode_id")
    conversations = datasets.load_dataset(str(out), "conversations", cache_dir=str(offline))
    actions = datasets.load_dataset(str(out), "actions", cache_dir=str(offline))
    assert sorted(conversations) == sorted(actions) == ["train", "validation"]
    assert set(conversations["validation"]["seed"]) == {1002}  # the highest 30% of the seeds
    episodes = [row for split in ("train", "validation") for row in conversations[split]]
    assert sorted(row["episode_id"] for row in episodes) == sorted(index["episode_id"])
    template = PromptTemplate.load("finetuned")
    for row in episodes:
        truth = by_id.loc[row["episode_id"]]
        for column in ("success", "end_reason", "rounds", "picked", "target", "target_material", "setting"):
            assert row[column] == truth[column], column
        assert row["materials"] == list(truth["materials"]) and len(row["masses_kg"]) == 3
        recorded = read_conversation(Path(truth["path"]), template, chat_rules)
        assert row["messages"] == list(recorded.messages)
        assert row["scene_image"].size == (320, 240)
    rows = [row for split in ("train", "validation") for row in actions[split]]
    skills = [f"actions_{skill}" for skill in ("knock_on", "touch", "weigh", "pick_up")]
    assert len(rows) == int(index[skills].to_numpy().sum())
    assert {row["skill"] for row in rows} >= {"knock_on", "weigh", "pick_up"}
    for episode_id in index["episode_id"]:
        mine = [row for row in rows if row["episode_id"] == episode_id]
        record = read_episode(Path(by_id.loc[episode_id, "path"]), topics=None)
        frames = {ns: image for ns, image in record.messages[f"{t.TOPIC_CAMERA_PREFIX}scene_cam"]}
        clips = [audio for _ns, audio in record.messages.get(t.TOPIC_AUDIO, [])]
        skill_topics = [topic for topic in record.messages if topic.startswith(t.TOPIC_READINGS_PREFIX)]
        timed = sorted(
            (entry for topic in skill_topics for entry in record.messages[topic]), key=lambda e: e[0]
        )
        readings = [message for _ns, message in timed]
        assert [row["skill"] for row in mine] == [message.skill for message in readings]
        knocks = [row for row in mine if row["skill"] == "knock_on"]
        assert len(knocks) == len(clips)
        for row, clip in zip(knocks, clips, strict=True):  # the impact audio, sample for sample
            pcm = np.frombuffer(clip.data, dtype="<i2")
            assert row["audio"]["sampling_rate"] == clip.sample_rate
            assert np.array_equal(np.round(row["audio"]["array"] * 32768).astype(np.int16), pcm)
        for row, message in zip(mine, readings, strict=True):
            frame = frames[round(row["t_end"] * 1e9)]  # the camera frame the skill ended on
            pixels = np.frombuffer(frame.data, dtype=np.uint8).reshape(frame.height, frame.width, 3)
            assert np.array_equal(np.asarray(row["image"]), pixels)
            for name, value in zip(message.name, message.value, strict=True):
                assert row[name] == value or (np.isnan(value) and np.isnan(row[name])), name
            assert row["object_id"] == message.object_id and "robot." in row["line"]
            assert row["success"] == by_id.loc[episode_id, "success"]
    card = (out / "README.md").read_text()
    assert card.startswith("---\n") and "config_name: actions" in card and "dtype: audio" in card


def test_exporting_twice_gives_identical_files_and_a_damaged_recording_is_left_out_whole(
    recordings: Path, tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    sources = tmp_path / "sources"
    shutil.copytree(recordings, sources)
    damaged = sorted(sources.rglob("*.mcap"))[-1]
    flip_bit(damaged, largest_chunk_middle(damaged))  # its sensor data: the chat still reads
    damaged_id = damaged.stem
    monkeypatch.setattr(hf, "EPISODES_PER_SHARD", 2)
    first, second = tmp_path / "a", tmp_path / "b"
    for out in (first, second):
        assert export(sources, out, "--val-fraction", "0") == 0
        assert f"export: skipped {damaged}" in capsys.readouterr().err
    files = sorted(path.relative_to(first) for path in first.rglob("*") if path.is_file())
    assert files == sorted(path.relative_to(second) for path in second.rglob("*") if path.is_file())
    for name in files:
        assert (first / name).read_bytes() == (second / name).read_bytes(), name
    assert Path("actions/train-00001-of-00002.parquet") in files  # 4 episodes, 2 a shard
    for config in hf.CONFIGS:
        ids = set(pd.read_parquet(first / config, columns=["episode_id"])["episode_id"])
        assert damaged_id not in ids and len(ids) == 4

    assert export(sources, first, "--seeds", "1000-1000", "--val-fraction", "0") == 0  # one shard each
    manifest = json.loads((first / "dataset.json").read_text())
    left = {str(path.relative_to(first)) for path in first.rglob("*.parquet")}
    assert (
        left == set(manifest["files"]) == {f"{config}/train-00000-of-00001.parquet" for config in hf.CONFIGS}
    )
    for name, digest in manifest["files"].items():
        assert hashlib.sha256((first / name).read_bytes()).hexdigest() == digest


def test_refuses_folders_it_did_not_write_in_this_format(recordings: Path, tmp_path: Path) -> None:
    chat = tmp_path / "chat"
    assert main(["export", str(recordings), "--out", str(chat)]) == 0
    before = {path: path.read_bytes() for path in chat.iterdir()}
    assert export(recordings, chat) == 2
    assert {path: path.read_bytes() for path in chat.iterdir()} == before
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    assert export(recordings, foreign) == 2 and [p.name for p in foreign.iterdir()] == ["notes.txt"]
