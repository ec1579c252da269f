"""Recording faults, each on real recorded episodes: files cut short, escape sequences in recorded
text, damaged files.

The recorder's throughput is a speed target: `python -m benchmarks.record` measures it.
"""

from __future__ import annotations

import dataclasses
import io
import json
import shutil
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import rerun.chunk as rc
from helpers_damage import (
    flip_bit,
    footer_offset,
    largest_chunk_middle,
    summary_start,
    value_offset,
    without_data_checksum,
)
from helpers_episodes import scripted_episode
from mcap.writer import CompressionType, IndexType, Writer

from pipeline.agent.observers import EpisodeEvents, TranscriptPrinter
from pipeline.cli import main
from pipeline.record import rerun_view
from pipeline.record import topics as t
from pipeline.record.reader import DamagedRecording, read_episode
from pipeline.record.writer import McapRecorder

pytestmark = pytest.mark.usefixtures("episode_models")  # real episodes need trained models

SEED = 3


@pytest.fixture(scope="module")
def episode() -> EpisodeEvents:
    return scripted_episode(SEED)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory, episode: EpisodeEvents) -> tuple[Path, int, int]:
    """The episode's file, and the wall clock (ns since 1970) just before and after recording it."""
    path = tmp_path_factory.mktemp("faults") / "episode.mcap"
    before = time.time_ns()
    with McapRecorder(path) as recorder:
        episode.replay(recorder)
    return path, before, time.time_ns()


@pytest.fixture()
def junk(tmp_path: Path) -> Path:
    path = tmp_path / "junk.mcap"
    path.write_text("these are notes, not a recording\n" * 20)
    return path


# ---- 7. show / browse on a file that is not MCAP ---------------------------------------------
def test_show_refuses_a_file_that_is_not_mcap(junk: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["show", str(junk)]) == 2
    captured = capsys.readouterr()
    assert "junk.mcap is not an MCAP file" in captured.err and "truncated" not in captured.out


def test_browse_names_the_bad_file_and_writes_no_rrd(
    recorded: tuple[Path, int, int], junk: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "out" / "both.rrd"
    assert main(["browse", str(recorded[0]), str(junk), "--save", str(out)]) == 2
    assert "junk.mcap is not an MCAP file" in capsys.readouterr().err
    assert not out.parent.exists() or list(out.parent.iterdir()) == []


def test_browse_leaves_no_partial_rrd_when_sending_fails(
    recorded: tuple[Path, int, int], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = rerun_view.send_episodes

    def failing(rec: object, views: list) -> object:
        yield from real(rec, views)  # the whole episode is already written into the .rrd stream
        raise ValueError("the viewer lost the episode")

    monkeypatch.setattr(rerun_view, "send_episodes", failing)
    out = tmp_path / "one.rrd"
    assert main(["browse", str(recorded[0]), "--save", str(out)]) == 2
    assert list(tmp_path.iterdir()) == []  # neither out.rrd nor its temporary name
    monkeypatch.setattr(rerun_view, "send_episodes", real)
    assert main(["browse", str(recorded[0]), "--save", str(out)]) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["one.rrd"]


# ---- 8. index --help and the turns table's default name -----------------------------------
def test_index_writes_the_turns_table_where_its_help_says(
    recorded: tuple[Path, int, int], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    with pytest.raises(SystemExit):
        main(["index", "--help"])
    assert "turns.parquet beside --out" in " ".join(capsys.readouterr().out.split())
    out = tmp_path / "tables" / "episodes.parquet"
    assert main(["index", str(recorded[0].parent), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.parent.iterdir()) == ["episodes.parquet", "turns.parquet"]
    assert len(pd.read_parquet(out.parent / "turns.parquet")) == len(read_episode(recorded[0]).turns)
    capsys.readouterr()
    clash = tmp_path / "tables" / "turns.parquet"
    assert main(["index", str(recorded[0].parent), "--out", str(clash)]) == 2
    assert "turns.parquet" in capsys.readouterr().err


# ---- 9. what the Rerun viewer gets ------------------------------------------------------------
def test_every_frame_is_published_on_one_tf_topic_only(
    recorded: tuple[Path, int, int], episode: EpisodeEvents
) -> None:
    record = read_episode(recorded[0], topics=[t.TOPIC_TF, t.TOPIC_TF_STATIC])
    frames = {
        topic: {tf.child_frame_id for _, message in record.messages[topic] for tf in message.transforms}
        for topic in (t.TOPIC_TF, t.TOPIC_TF_STATIC)
    }
    assert frames[t.TOPIC_TF].isdisjoint(frames[t.TOPIC_TF_STATIC])
    assert frames[t.TOPIC_TF] | frames[t.TOPIC_TF_STATIC] == set(episode.scene.robot.parents)
    assert "base_link" in frames[t.TOPIC_TF_STATIC]  # sampled by the world, yet it never moves


def test_the_camera_shows_the_scene_from_t0(recorded: tuple[Path, int, int], episode: EpisodeEvents) -> None:
    topic = t.TOPIC_CAMERA_PREFIX + episode.scene.frame.camera
    record = read_episode(recorded[0], topics=[topic])
    sim_ns, image = record.messages[topic][0]
    first_skill = episode.skills[0][0]
    assert sim_ns == 0 < round(first_skill.frames[0].time * 1e9)
    assert image.data == episode.scene.frame.rgb.tobytes()


def test_log_times_are_the_recording_date_and_readers_show_simulation_time(
    recorded: tuple[Path, int, int], episode: EpisodeEvents, tmp_path: Path
) -> None:
    path, before, after = recorded
    store = rc.McapReader(path).stream().collect()  # what plain `rerun episode.mcap` loads
    log_times = [
        value
        for chunk in store.stream().to_chunks()
        if "message_log_time" in chunk.timeline_names
        for value in chunk.to_record_batch().column("message_log_time").cast("int64").to_pylist()
    ]
    end = episode.outcome.sim_duration_s * 1e9
    assert before <= min(log_times) <= after and max(log_times) <= after + end
    record = read_episode(path, topics=None)
    assert record.start_time_ns == min(log_times)
    first_turn_ns = record.messages[t.TOPIC_CHAT][0][0]
    assert first_turn_ns == 0 and record.turns[-1].sim_time == pytest.approx(episode.turns[-1].sim_time)
    assert record.sim_end_ns == pytest.approx(end, abs=2e7)
    out = tmp_path / "one.rrd"
    assert main(["browse", str(path), "--save", str(out)]) == 0
    chat = [
        value
        for chunk in rc.RrdReader(out).store().stream().to_chunks()
        if chunk.entity_path == t.TOPIC_CHAT and rerun_view.SIM_TIME in chunk.timeline_names
        for value in chunk.to_record_batch().column(rerun_view.SIM_TIME).cast("int64").to_pylist()
    ]
    np.testing.assert_allclose(sorted(chat), [round(u.sim_time * 1e9) for u in episode.turns], atol=1)


# ---- 10. recorded text is not console markup ---------------------------------------------------
def test_show_prints_the_scene_list_of_the_instruction(
    recorded: tuple[Path, int, int], episode: EpisodeEvents, capsys: pytest.CaptureFixture, monkeypatch
) -> None:
    monkeypatch.setenv("COLUMNS", "400")  # one line per turn
    assert main(["show", str(recorded[0])]) == 0
    out = capsys.readouterr().out
    scene_list = "[" + ", ".join(episode.scene.names) + "]"
    assert scene_list in episode.turns[0].text and scene_list in out


# ---- escape sequences in recorded text ----------------------------------------
HOSTILE = "\x1b[2J\x1b]0;owned\x07\x1b]8;;http://evil.example\x1b\\click\x1b]8;;\x1b\\\r\x9b\u202e"
LITERAL = " :thumbs_up: :smile: [bold]not bold[/bold]"  # Rich's emoji codes and markup, as text


def has_control_characters(text: str) -> bool:
    """Whether `text` holds characters a terminal acts on (C0 but newline and tab, DEL, C1, bidi)."""
    return any(
        (ord(c) < 32 and c not in "\n\t") or 0x7F <= ord(c) < 0xA0 or 0x202A <= ord(c) <= 0x202E for c in text
    )


@pytest.fixture(scope="module")
def hostile(tmp_path_factory: pytest.TempPathFactory, episode: EpisodeEvents) -> Path:
    """The episode with terminal escape sequences, emoji codes and console markup in every chat
    line, in its model name and in its file name."""
    events = tuple(
        (name, (dataclasses.replace(arguments[0], text=arguments[0].text + HOSTILE + LITERAL),))
        if name == "on_turn"
        else (name, arguments)
        for name, arguments in episode.relabelled(**{"model": f"model{HOSTILE}{LITERAL}"}).events
    )
    path = tmp_path_factory.mktemp("hostile") / "hostile:thumbs_up:.mcap"
    with McapRecorder(path) as recorder:
        EpisodeEvents(events).replay(recorder)
    return path


def test_show_prints_escape_sequences_visibly(hostile: Path, capsys, monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "400")
    assert main(["show", str(hostile)]) == 0
    out = capsys.readouterr().out
    assert not has_control_characters(out), repr(out[:500])
    assert "\\x1b[2J\\x1b]0;owned\\x07" in out and "\\u202e" in out


def test_show_prints_emoji_codes_and_markup_as_recorded(hostile: Path, capsys, monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "400")
    assert main(["show", str(hostile)]) == 0
    out = capsys.readouterr().out
    assert "\N{THUMBS UP SIGN}" not in out and "\N{SMILING FACE WITH OPEN MOUTH AND SMILING EYES}" not in out
    assert out.count(LITERAL.strip()) >= 2  # the model name and every chat line, as recorded
    assert "hostile:thumbs_up:.mcap" in out  # the file name in the heading too


def test_the_transcript_printer_prints_escape_sequences_visibly(episode: EpisodeEvents) -> None:
    stream = io.StringIO()
    printer = TranscriptPrinter(stream)
    for turn in episode.turns:
        printer.on_turn(dataclasses.replace(turn, text=turn.text + HOSTILE))
    assert not has_control_characters(stream.getvalue())
    assert stream.getvalue().count("\\x1b]8;;http://evil.example\\x1b\\click") == len(episode.turns)


# ---- damaged files ----------------------------------------------------
DAMAGE = {  # where a bit flips: (byte offset of the file, bit)
    "sensor chunk": (largest_chunk_middle, 0),  # data the index and `show` never decompress
    "outcome record": (lambda path: value_offset(path, b"end_reason") + len("end_reason") + 4, 0),
    "footer record": (lambda path: footer_offset(path) - 9, 0),  # its opcode: a codec error before
    "footer summary start": (footer_offset, 0),
    "summary": (lambda path: summary_start(path) + 20, 7),
    "trailing magic": (lambda path: path.stat().st_size - 3, 0),
}


def damaged_copy(recorded: Path, folder: Path, where: str, old_format: bool = False) -> Path:
    """A copy of the recording with one bit flipped at `where` (DAMAGE); `old_format`: without a
    data-section CRC, as recordings written before it was computed."""
    path = folder / f"damaged {where}{' (old)' if old_format else ''}.mcap".replace(" ", "_")
    shutil.copy(recorded, path)
    if old_format:
        without_data_checksum(path)
    offset, bit = DAMAGE[where]
    flip_bit(path, offset(path), bit)
    return path


@pytest.mark.parametrize("where", list(DAMAGE))
def test_show_refuses_a_damaged_recording_naming_it(recorded, tmp_path, capsys, where) -> None:
    path = damaged_copy(recorded[0], tmp_path, where)
    assert main(["show", str(path)]) == 2
    error = capsys.readouterr().err
    assert f"{path} is damaged" in error and "Traceback" not in error


def test_a_damaged_chunk_of_an_old_recording_is_found_by_its_chunk_checksum(recorded, tmp_path, capsys):
    old = tmp_path / "old.mcap"
    shutil.copy(recorded[0], old)
    without_data_checksum(old)
    original = read_episode(recorded[0], topics=None)
    again = read_episode(old, topics=None)
    assert (again.metadata, again.turns, again.message_counts) == (
        original.metadata,
        original.turns,
        original.message_counts,
    )
    path = damaged_copy(recorded[0], tmp_path, "sensor chunk", old_format=True)
    assert main(["show", str(path)]) == 2
    assert f"{path} is damaged" in capsys.readouterr().err


def test_an_attachment_of_an_old_recording_is_checked_by_its_own_checksum(recorded, tmp_path, capsys):
    path = tmp_path / "old.mcap"
    shutil.copy(recorded[0], path)
    without_data_checksum(path)
    flip_bit(path, value_offset(path, b"<mujoco") + 1)  # the MJCF attachment
    assert main(["show", str(path)]) == 2
    assert f"{path} is damaged" in capsys.readouterr().err


def test_a_file_without_indexes_or_data_checksum_has_its_chunks_checked(tmp_path):
    path = tmp_path / "plain.mcap"
    with path.open("wb") as stream:  # as another writer may make it: no chunk index, no data CRC
        writer = Writer(stream, index_types=IndexType.NONE, compression=CompressionType.ZSTD)
        writer.start()
        schema = writer.register_schema("n", "jsonschema", b"{}")
        channel = writer.register_channel("/numbers", "json", schema)
        for i in range(2000):
            writer.add_message(channel, i, json.dumps({"i": i}).encode(), i)
        writer.finish()
    assert len(read_episode(path, topics=None).messages["/numbers"]) == 2000
    flip_bit(path, path.stat().st_size // 3)  # inside the one compressed chunk
    with pytest.raises(DamagedRecording, match=r"plain\.mcap is damaged"):
        read_episode(path, topics=None)


def test_index_and_export_name_and_skip_damaged_recordings(recorded, tmp_path, capsys) -> None:
    folder = tmp_path / "episodes"
    folder.mkdir()
    good = folder / "good.mcap"
    shutil.copy(recorded[0], good)
    damaged = [damaged_copy(recorded[0], folder, where) for where in ("sensor chunk", "outcome record")]
    out = tmp_path / "index" / "episodes.parquet"
    assert main(["index", str(folder), "--out", str(out)]) == 0
    error = capsys.readouterr().err
    assert all(f"skipped {path}" in error for path in damaged), error
    assert pd.read_parquet(out)["path"].tolist() == [str(good)]
    assert main(["export", str(folder), "--out", str(tmp_path / "set")]) == 0
    error = capsys.readouterr().err
    assert all(f"skipped {path}" in error for path in damaged), error
    manifest = json.loads((tmp_path / "set" / "dataset.json").read_text())
    assert sum(split["episodes"] for split in manifest["splits"].values()) == 1
