"""A tool removes, moves or reads as the folder's only what lies inside the folder it was given:
links out of it are never followed (`generate`'s output folder, `index`, `export --format hf`),
and what a killed writer left is found, not lost."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
from helpers_synthetic import SETTING, record_synthetic

from pipeline.agent.prompt import PromptTemplate
from pipeline.atomic import folder_written_atomically, temporary_target, unique_temporary_path
from pipeline.episodes.output import FINGERPRINT_FILE, OutputConflict, clean_partials, prepare_output
from pipeline.export.dataset import MANIFEST, ExportFilter
from pipeline.params import ProtocolsParams
from pipeline.protocols import protocol_rules
from pipeline.record.index import TRUNCATED_ERROR, build_index

EPISODE = f"{SETTING}-s0"
CURRENT = {"setting": SETTING, "key": "inputs-of-today"}


def ours(folder: Path) -> Path:
    """An output folder whose fingerprint is this setting's, as `generate` left it."""
    folder.mkdir()
    (folder / FINGERPRINT_FILE).write_text(json.dumps(CURRENT))
    return folder


def elsewhere(tmp_path: Path) -> tuple[Path, dict[str, bytes]]:
    """A folder outside every output folder, holding a user's recordings, and its contents."""
    folder = tmp_path / "mine"
    folder.mkdir()
    record_synthetic(folder / "precious.mcap", seed=7)
    (folder / "notes.txt").write_text("keep")
    return folder, contents(folder)


def contents(folder: Path) -> dict[str, bytes]:
    return {path.name: path.read_bytes() for path in folder.iterdir()}


# ---- generate's output folder ---------------------------------------------------------------------
def test_a_partial_folder_that_links_elsewhere_is_refused_and_nothing_there_is_removed(tmp_path):
    other, before = elsewhere(tmp_path)
    out = ours(tmp_path / "out")
    (out / ".partial").symlink_to(other)
    with pytest.raises(OutputConflict, match=r"\.partial is a link"):
        prepare_output(out, SETTING, [EPISODE], CURRENT)
    clean_partials(out)  # the end of a run cleans too: never through the link
    assert contents(other) == before and (out / ".partial").is_symlink()


def test_a_superseded_folder_that_links_elsewhere_is_refused_and_nothing_is_moved_there(tmp_path):
    other, before = elsewhere(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "someone-elses.mcap").write_bytes(b"not ours")
    (out / ".superseded").symlink_to(other)
    with pytest.raises(OutputConflict, match=r"\.superseded is a link"):
        prepare_output(out, SETTING, [EPISODE], CURRENT, replace=True)
    assert contents(other) == before and (out / "someone-elses.mcap").read_bytes() == b"not ours"


def test_a_link_under_a_planned_name_is_not_taken_for_our_recording(tmp_path):
    other, _ = elsewhere(tmp_path)
    record_synthetic(other / f"{EPISODE}.mcap")  # a complete episode of the setting, outside
    out = ours(tmp_path / "out")
    (out / f"{EPISODE}.mcap").symlink_to(other / f"{EPISODE}.mcap")
    with pytest.raises(OutputConflict, match=f"{EPISODE}.mcap"):
        prepare_output(out, SETTING, [EPISODE], CURRENT)
    done, _notes = prepare_output(out, SETTING, [EPISODE], CURRENT, replace=True)
    assert done == set() and not (out / f"{EPISODE}.mcap").exists()
    assert [path.is_symlink() for path in (out / ".superseded").rglob("*.mcap")] == [True]
    assert (other / f"{EPISODE}.mcap").is_file()


def test_cleaning_removes_only_regular_files_named_as_our_writers_name_them(tmp_path):
    other, before = elsewhere(tmp_path)
    out = ours(tmp_path / "out")
    (out / ".partial").mkdir()
    scratch = out / ".partial" / f"{EPISODE}.123-abc.mcap"
    scratch.write_bytes(b"worker")
    leftovers = [unique_temporary_path(out / name) for name in (f"{EPISODE}.mcap", FINGERPRINT_FILE)]
    for leftover in leftovers:
        leftover.write_bytes(b"killed")
    link = unique_temporary_path(out / "paper-bayes-distinct-s1.mcap")
    link.symlink_to(other / "precious.mcap")
    kept = [out / ".my.mcap.notes", out / ".notes.txt.1-0000abcd.partial"]
    for path in kept:
        path.write_text("mine")
    clean_partials(out)
    assert not scratch.exists() and not (out / ".partial").exists()
    assert not any(leftover.exists() for leftover in leftovers)
    assert link.is_symlink() and all(path.read_text() == "mine" for path in kept)
    assert contents(other) == before


def test_a_folder_to_replace_that_is_a_link_is_refused_before_anything_is_written(tmp_path):
    other, before = elsewhere(tmp_path)
    link = tmp_path / "agent"
    link.symlink_to(other)
    with pytest.raises(ValueError, match="agent is not a folder"), folder_written_atomically(link) as staging:
        (staging / "new.txt").write_text("new")
    assert contents(other) == before and [p.name for p in tmp_path.iterdir()] == sorted(["agent", "mine"])


def test_temporary_target_names_only_our_temporaries() -> None:
    path = Path("/x/paper-bayes-distinct-s0.mcap")
    assert temporary_target(unique_temporary_path(path)) == path
    assert temporary_target(Path("/x/.a.mcap.partial")) is None
    assert temporary_target(Path("/x/.a.mcap.12-nothex00.partial")) is None


# ---- index ------------------------------------------------------------------------------------------
def test_a_link_out_of_the_episodes_folder_is_not_indexed_as_its_episode(tmp_path, capsys):
    other, _ = elsewhere(tmp_path)
    episodes = tmp_path / "episodes"
    episodes.mkdir()
    record_synthetic(episodes / f"{EPISODE}.mcap")
    (episodes / "borrowed.mcap").symlink_to(other / "precious.mcap")
    (episodes / "again.mcap").symlink_to(episodes / f"{EPISODE}.mcap")  # inside: a file of the folder
    index, _turns = build_index(episodes, tmp_path / "index.parquet", progress=False)
    assert [Path(path).name for path in index["path"]] == [f"{EPISODE}.mcap"]  # the episode counts once
    said = capsys.readouterr().err
    assert f"skipped {episodes / 'borrowed.mcap'}: a link to {other / 'precious.mcap'}" in said
    assert f"left out {episodes / 'again.mcap'}: episode {EPISODE} again" in said  # read, not refused


def test_what_a_killed_writer_left_is_indexed_as_its_episode_incomplete(tmp_path, capsys):
    episodes = tmp_path / "episodes"
    (episodes / SETTING).mkdir(parents=True)
    killed = unique_temporary_path(episodes / SETTING / f"{SETTING}-s1.mcap")
    record_synthetic(killed, seed=1, finished=False)
    record_synthetic(episodes / SETTING / f"{EPISODE}.mcap")
    superseded = unique_temporary_path(episodes / SETTING / f"{EPISODE}.mcap")  # the episode ran again
    record_synthetic(superseded, finished=False)
    cut = unique_temporary_path(episodes / SETTING / f"{SETTING}-s2.mcap")
    cut.write_bytes(killed.read_bytes()[:8])  # killed before its first record
    index, _turns = build_index(episodes, tmp_path / "index.parquet", progress=False)
    rows = {row["episode_id"]: row for row in index.to_dict("records")}
    assert sorted(rows) == [EPISODE, f"{SETTING}-s1"]
    assert rows[EPISODE]["complete"] and Path(rows[EPISODE]["path"]).name == f"{EPISODE}.mcap"
    assert not rows[f"{SETTING}-s1"]["complete"] and rows[f"{SETTING}-s1"]["error"] == TRUNCATED_ERROR
    assert rows[f"{SETTING}-s1"]["path"] == str(killed)
    assert f"skipped {cut}" in capsys.readouterr().err


# ---- export --format hf --------------------------------------------------------------------------------
def export_nothing(out: Path) -> dict:
    """`write_hf_dataset` of no episodes into `out` (what a re-export does with the earlier shards)."""
    from pipeline.export.hf import write_hf_dataset

    return write_hf_dataset(
        out,
        {"train": [], "val": []},
        template=PromptTemplate.load("finetuned"),
        chat_rules=lambda name: protocol_rules(name, ProtocolsParams()).chat,
        selection=ExportFilter(),
        val_fraction=0.2,
        sources=[],
        incomplete=0,
        progress=False,
    )


def earlier_export(out: Path, files: dict[str, str]) -> None:
    out.mkdir(exist_ok=True)
    (out / MANIFEST).write_text(json.dumps({"format": "hf-parquet", "files": files}))


@pytest.mark.parametrize("listed", ["../mine/notes.txt", "ABSOLUTE"])
def test_a_manifest_listing_files_outside_its_folder_removes_nothing(tmp_path, listed):
    other, before = elsewhere(tmp_path)
    listed = str(other / "notes.txt") if listed == "ABSOLUTE" else listed
    out = tmp_path / "hf"
    earlier_export(out, {listed: hashlib.sha256(b"keep").hexdigest()})
    with pytest.raises(ValueError, match=f"lists '{listed}', which is not a shard"):
        export_nothing(out)
    assert contents(other) == before and [p.name for p in out.iterdir()] == [MANIFEST]


def test_a_shard_folder_that_links_elsewhere_is_refused(tmp_path):
    other, before = elsewhere(tmp_path)
    out = tmp_path / "hf"
    earlier_export(out, {})
    (out / "conversations").symlink_to(other)
    with pytest.raises(ValueError, match="conversations is a link or a file"):
        export_nothing(out)
    assert contents(other) == before


def test_only_the_earlier_exports_own_shards_are_removed(tmp_path, capsys):
    out = tmp_path / "hf"
    shard, edited = "conversations/train-00000-of-00001.parquet", "actions/train-00000-of-00001.parquet"
    earlier_export(out, dict.fromkeys((shard, edited), hashlib.sha256(b"old").hexdigest()))
    for name, data in ((shard, b"old"), (edited, b"edited by hand")):
        (out / name).parent.mkdir(exist_ok=True)
        (out / name).write_bytes(data)
    assert export_nothing(out)["files"] == {}
    assert not (out / shard).exists() and (out / edited).read_bytes() == b"edited by hand"
    assert f"kept {out / edited}" in capsys.readouterr().err
