"""The episodes and turns tables, built from the MCAP files alone (`matcha index`).

Re-indexing reuses the rows of files whose size, modification time and CRC-32 (of every byte) are
unchanged since the previous index at the same output path; only new or changed files are read. A
damaged file (a checksum that does not match) is named on stderr and left out, and so is a link that
leads out of the folder, and a second recording of an episode id already indexed (a copy under
another name): each episode counts once. What a killed writer left
(`.<episode>.mcap.<pid>-<random>.partial`, never renamed to its episode's name) is indexed as that
episode, incomplete: it reads up to the kill.
"""

from __future__ import annotations

import io
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm import tqdm

from pipeline.atomic import TEMPORARY_SUFFIX, plain_file, temporary_target, write_atomically
from pipeline.printable import printable
from pipeline.record import topics as t
from pipeline.record.checksums import file_crc32
from pipeline.record.metadata import json_field, parse_episode
from pipeline.record.reader import DamagedRecording, EpisodeRecord, read_episode
from pipeline.types import SKILLS, EndReason, EpisodeMetadata, Protocol

EPISODE_COLUMNS = [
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
    *(f"actions_{skill}" for skill in SKILLS),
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
# appended: how re-indexing recognises unchanged files (the CRC-32 of the whole file, not only its times)
CACHE_COLUMNS = ["file_size", "file_mtime_ns", "file_crc32"]
OPTIONAL_TEXT_COLUMNS = ["picked", "picked_material", "error"]
TURN_COLUMNS = ["episode_id", "round", "speaker", "text", "sim_time", "path"]
TRUNCATED_ERROR = "the file ends before the outcome record (the writer was killed or crashed)"
SUMMARY_CUT_ERROR = "the file ends inside its summary section (the writer was killed while finishing it)"


TURNS_FILE = "turns.parquet"


def turns_path_for(out: Path) -> Path:
    """Where the turns table goes by default: `turns.parquet` beside the episodes table."""
    return out.with_name(TURNS_FILE)


UNLABELLED_PROTOCOL = "extended"  # recorded before protocols existed: today's extended one


def _identity_from_name(stem: str) -> EpisodeMetadata:
    """episode_id, setting, seed (and the protocol the setting starts with) from a file named
    `<setting>-s<seed>.mcap` (the episode id)."""
    setting, _, seed = stem.rpartition("-s")
    if not setting or not seed.isdigit():
        return parse_episode({"episode_id": stem})
    protocol = setting.split("-", 1)[0]
    return parse_episode(
        {
            "episode_id": stem,
            "setting": setting,
            "seed": seed,
            "protocol": protocol if protocol in set(Protocol) else "",
        }
    )


def episode_row(record: EpisodeRecord) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """One episodes-table row and the turns rows of one read episode file."""
    episode, outcome = record.episode, record.outcome
    if episode is None and outcome is None:
        raise ValueError(f"{record.path}: no '{t.META_EPISODE}' metadata record (not an episode file?)")
    if episode is None:  # the episode failed before its scene was set up: identity from the file name
        episode = _identity_from_name(record.path.stem)
    scene = record.metadata.get(t.META_SCENE, {})
    truth = record.metadata.get(t.META_GROUND_TRUTH, {})
    turns = record.turns
    episode_id = episode.episode_id or record.path.stem
    names = json_field(scene, "names", [])
    materials = json_field(truth, "materials", [])
    material_of = dict(zip(names, materials, strict=False))
    calls = record.llm_calls
    if outcome is not None:
        actions = outcome.actions
        picked = outcome.picked
        result = {
            "success": outcome.success,
            "rounds": outcome.rounds,
            "invalid_commands": outcome.invalid_commands,
            "command_lines": outcome.command_lines,
            "end_reason": str(outcome.end_reason),
            "sim_duration_s": outcome.sim_duration_s,
            "wall_duration_s": outcome.wall_duration_s,
            "complete": record.complete,
            "error": outcome.error,
        }
        if record.truncated:  # cut after its outcome, in the summary: not complete, as for `generate`
            result.update(success=False, end_reason=str(EndReason.TRUNCATED), error=SUMMARY_CUT_ERROR)
    else:  # cut short: reconstruct what the messages tell
        actions = {skill: record.message_counts.get(t.TOPIC_READINGS_PREFIX + skill, 0) for skill in SKILLS}
        picked = None
        result = {
            "success": False,
            "rounds": max((turn.round for turn in turns), default=0),
            "invalid_commands": sum(turn.speaker == "system" for turn in turns),
            # a line read as a command is answered in its round (feedback or the loop's message)
            "command_lines": len({turn.round for turn in turns if turn.speaker in ("feedback", "system")}),
            "end_reason": str(EndReason.TRUNCATED),
            "sim_duration_s": record.sim_end_ns / 1e9,
            "wall_duration_s": float("nan"),
            "complete": False,
            "error": TRUNCATED_ERROR,
        }
    row = {
        "episode_id": episode_id,
        "setting": episode.setting,
        "protocol": episode.protocol or UNLABELLED_PROTOCOL,
        "agent": episode.agent,
        "model": episode.model,
        "sound_mode": episode.sound_mode,
        "weight_mode": episode.weight_mode,
        "sound_words": episode.sound_words or "",
        "clip_pool": episode.clip_pool,
        "wording_table": episode.wording_table,
        "wording_table_sha256": episode.wording_table_sha256,
        "prompt_hash": episode.prompt_hash,
        "llm_mode": episode.llm_mode,
        "seed": episode.seed if episode.seed >= 0 else int(scene.get("seed", -1)),
        "instruction": episode.instruction or scene.get("instruction", ""),
        "target": scene.get("target", outcome.target if outcome else ""),
        "target_material": scene.get("target_material", ""),
        "materials": list(materials),
        "feedback_said": sorted({turn.text for turn in turns if turn.speaker == "feedback"}),
        "picked": picked,
        "picked_material": material_of.get(picked) if picked else None,
        **{f"actions_{skill}": int(actions.get(skill, 0)) for skill in SKILLS},
        "prompt_tokens": sum(call.get("prompt_tokens") or 0 for call in calls),
        "completion_tokens": sum(call.get("completion_tokens") or 0 for call in calls),
        "llm_latency_s": float(sum(call.get("latency_s") or 0.0 for call in calls)),
        "path": str(record.path),
        **result,
    }
    turn_rows = [
        {
            "episode_id": episode_id,
            "round": t.round,
            "speaker": t.speaker,
            "text": t.text,
            "sim_time": t.sim_time,
            "path": str(record.path),
        }
        for t in turns
    ]
    return {column: row[column] for column in EPISODE_COLUMNS}, turn_rows


def _previous(
    out: Path, turns_out: Path
) -> tuple[dict[str, dict[str, Any]], dict[str, list[dict[str, Any]]]]:
    """Rows and turns of the previous index, both by file path (empty when absent or unreadable)."""
    if not out.is_file():
        return {}, {}
    try:
        episodes = pd.read_parquet(out)
        turns = pd.read_parquet(turns_out) if turns_out.is_file() else pd.DataFrame(columns=TURN_COLUMNS)
    except (OSError, ValueError):  # unreadable previous index: rebuild everything
        return {}, {}
    if not set(EPISODE_COLUMNS + CACHE_COLUMNS) <= set(episodes.columns) or "path" not in turns.columns:
        return {}, {}
    rows = {row["path"]: row for row in episodes.to_dict("records")}
    by_path: dict[str, list[dict[str, Any]]] = {}
    for turn in turns.to_dict("records"):
        by_path.setdefault(turn["path"], []).append(turn)
    return rows, by_path


def _outside_hidden_folders(folder: Path, pattern: str) -> list[Path]:
    """The files under `folder` that match `pattern`, sorted, outside hidden folders."""
    return sorted(
        path
        for path in Path(folder).rglob(pattern)
        if not any(part.startswith(".") for part in path.relative_to(folder).parts[:-1])
    )


def recording_files(folder: Path) -> list[Path]:
    """The episode recordings under `folder`, sorted, outside hidden folders and hidden files.

    Hidden folders hold what `matcha generate` moved aside (`.superseded`) or is still writing
    (`.partial`): neither is an episode of the folder's setting. A link that leads out of `folder`
    is not one either: it is named on stderr and left out.
    """
    inside = Path(folder).resolve()
    files = []
    for path in _outside_hidden_folders(folder, "*.mcap"):
        if path.name.startswith("."):
            continue
        if not path.resolve().is_relative_to(inside):
            note = f"skipped {path}: a link to {path.resolve()}, outside {folder}"
            tqdm.write(printable(note), file=sys.stderr)
            continue
        files.append(path)
    return files


def killed_recordings(folder: Path) -> list[Path]:
    """What a killed writer left under `folder` (outside hidden folders): the temporaries
    `.<episode>.mcap.<pid>-<random>.partial` of recordings never renamed to `<episode>.mcap`,
    regular files only."""
    return [
        path
        for path in _outside_hidden_folders(folder, f".*.mcap.*{TEMPORARY_SUFFIX}")
        if (target := temporary_target(path)) is not None
        and target.suffix == ".mcap"
        and not (target.exists() or target.is_symlink())
        and plain_file(path)
    ]


def build_index(
    episode_dir: Path,
    out: Path,
    turns_out: Path | None = None,
    progress: bool = True,
    *,
    keep_duplicates: bool = False,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Index every `*.mcap` under `episode_dir` into `out` (episodes) and the turns table beside it.

    One row per episode id: a second recording of an episode (a copy under another name) is named on
    stderr and left out (`unique_episodes`), unless `keep_duplicates` (for a caller that says so itself).
    """
    episode_dir, out = Path(episode_dir), Path(out)
    turns_out = Path(turns_out) if turns_out else turns_path_for(out)
    if not episode_dir.is_dir():
        raise FileNotFoundError(f"episode folder {episode_dir} not found")
    if turns_out.resolve() == out.resolve():
        raise ValueError(f"the episodes table and the turns table would both be {out}: pass another --turns")
    cached_rows, cached_turns = _previous(out, turns_out)
    rows: list[dict[str, Any]] = []
    turn_rows: list[dict[str, Any]] = []
    killed = set(killed_recordings(episode_dir))
    files = sorted([*recording_files(episode_dir), *killed])
    for path in tqdm(files, desc="index", unit="episode", disable=not progress or None):
        stat = path.stat()
        try:  # taken before the read: a file that changes while it is read is read again next time
            crc = file_crc32(path)
        except ValueError as error:  # a FIFO or a device named .mcap
            raise ValueError(f"cannot index {path}: {error}") from error
        seen = {"file_size": stat.st_size, "file_mtime_ns": stat.st_mtime_ns, "file_crc32": crc}
        cached = cached_rows.get(str(path))
        if cached and all(cached[column] == value for column, value in seen.items()):
            row, turns = cached, cached_turns.get(str(path), [])
        else:
            try:
                row, turns = episode_row(read_episode(path))
            except DamagedRecording as error:
                tqdm.write(printable(f"index: skipped {path}: {error.reason}"), file=sys.stderr)
                continue
            except ValueError as error:
                if path in killed:  # killed before it named its episode: nothing to index
                    tqdm.write(printable(f"index: skipped {path}: {error}"), file=sys.stderr)
                    continue
                raise ValueError(f"cannot index {path}: {error}") from error
        rows.append({**row, **seen})
        turn_rows.extend(turns)
    episodes = _episodes_frame(rows)
    turns_frame = pd.DataFrame(turn_rows, columns=TURN_COLUMNS).astype(
        {"round": "int64", "sim_time": "float64"}
    )
    if not keep_duplicates:
        episodes, duplicates = unique_episodes(episodes)
        for duplicate in duplicates:
            tqdm.write(printable(f"index: {duplicate}"), file=sys.stderr)
        turns_frame = turns_frame[turns_frame["path"].isin(episodes["path"])].reset_index(drop=True)
    write_atomically(turns_out, _parquet_bytes(turns_frame))
    write_atomically(out, _parquet_bytes(episodes))
    return episodes, turns_frame


@dataclass(frozen=True)
class Duplicate:
    """A recording of an episode that another recording, the one counted, already holds."""

    episode_id: str
    left_out: str  # where the duplicate is (its path, or its row in an index without paths)
    kept: str

    def __str__(self) -> str:
        return f"left out {self.left_out}: episode {self.episode_id} again ({self.kept} is the one counted)"


def unique_episodes(episodes: pd.DataFrame) -> tuple[pd.DataFrame, list[Duplicate]]:
    """One row per episode id, and the rows left out. The row kept is a complete one where there is
    one, then the file named after the episode id, then the first by path (or by row)."""
    where = (
        episodes["path"].astype(str)
        if "path" in episodes
        else pd.Series([f"row {position}" for position in range(len(episodes))], index=episodes.index)
    )
    ranked = pd.DataFrame(
        {
            "episode_id": episodes["episode_id"].astype(str),
            "incomplete": ~episodes["complete"].astype(bool),
            "misnamed": [
                Path(p).stem != e for p, e in zip(where, episodes["episode_id"].astype(str), strict=True)
            ],
            "where": where,
        },
        index=episodes.index,
    ).sort_values(["episode_id", "incomplete", "misnamed", "where"], kind="stable")
    repeated = ranked.duplicated("episode_id")
    kept = ranked[~repeated].set_index("episode_id")["where"]
    duplicates = [
        Duplicate(row.episode_id, row.where, kept[row.episode_id]) for row in ranked[repeated].itertuples()
    ]
    return episodes[~episodes.index.isin(ranked.index[repeated])].reset_index(drop=True), duplicates


def _parquet_bytes(frame: pd.DataFrame) -> bytes:
    buffer = io.BytesIO()
    frame.to_parquet(buffer, index=False)
    return buffer.getvalue()


def _episodes_frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    frame = pd.DataFrame(rows, columns=EPISODE_COLUMNS + CACHE_COLUMNS)
    integer = ["seed", "rounds", "invalid_commands", *(f"actions_{k}" for k in SKILLS), "prompt_tokens"]
    types = {column: "int64" for column in [*integer, "completion_tokens", *CACHE_COLUMNS]}
    types.update({column: "float64" for column in ["sim_duration_s", "wall_duration_s", "llm_latency_s"]})
    types.update({"success": "bool", "complete": "bool", "command_lines": "Int64"})  # None: not counted
    frame = frame.astype(types)
    for column in ("materials", "feedback_said"):
        frame[column] = frame[column].map(list)
    for column in OPTIONAL_TEXT_COLUMNS:
        frame[column] = frame[column].astype(object).where(frame[column].notna(), None)
    return frame
