"""Recorded episodes as a Hugging Face dataset (`matcha export --format hf`), written by `datasets`.

The folder loads with `datasets.load_dataset(folder, "conversations")` and
`datasets.load_dataset(folder, "actions")`:

- `conversations/<split>-NNNNN-of-NNNNN.parquet`: one row per episode: its identity, the chat
  messages (as `matcha export` writes them), the outcome, the ground truth and the camera frame
  the scene was described from (`Image`);
- `actions/<split>-NNNNN-of-NNNNN.parquet`: one row per executed skill: the agent's line and the
  reply, the skill's readings as numbers (one column per reading, empty where the skill has none),
  the wrist wrench at its largest force, the camera frame after it (`Image`), the impact audio as
  recorded (`Audio`: 16-bit PCM WAV, the recording's samples exactly), the object's ground truth,
  and the episode's outcome;
- `README.md`: the dataset card (its YAML header names both configurations, their files and
  features); `dataset.json`: what was selected, each file's sha256.

Splits are the chat export's (by seed): `train` and `validation`. Each shard holds
`EPISODES_PER_SHARD` episodes; rows are in the order of the episodes (setting, objects, seed), so
exporting the same recordings twice gives identical files. A damaged recording is named and left
out (as by `collect`); every file is written under a temporary name and renamed once complete.
Exporting again into the folder removes only the earlier export's shards that it no longer writes,
each only if it is still the regular file that export recorded (name and sha256 in `dataset.json`);
a manifest listing anything but a shard name of ours is refused before anything is written.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import os
import re
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import soundfile
from tqdm import tqdm

from pipeline.agent.prompt import PromptTemplate
from pipeline.agent.rules import ChatRules
from pipeline.atomic import plain_file, plain_folder, unique_temporary_path, write_atomically
from pipeline.export.actions import RecordedAction, read_media
from pipeline.export.conversation import Conversation, conversation_of
from pipeline.export.dataset import (
    CARD,
    MANIFEST,
    ExportFilter,
    SplitSummary,
    check_output_folder,
    previous_manifest,
)
from pipeline.perception.wrench import WRENCH_FIELDS
from pipeline.printable import printable
from pipeline.record import topics as t
from pipeline.record.index import episode_row
from pipeline.record.metadata import json_field
from pipeline.record.reader import read_episode
from pipeline.types import SKILLS, KnockReadings, PickReadings, TouchReadings, WeighReadings

HF_FORMAT = "hf-parquet"
EPISODES_PER_SHARD = 100
CONFIGS = ("conversations", "actions")
SPLIT_NAMES = {"train": "train", "val": "validation"}  # split_by_seed's names → the Hub's
READING_COLUMNS = tuple(
    field.name
    for kind in (KnockReadings, TouchReadings, WeighReadings, PickReadings)
    for field in dataclasses.fields(kind)
)
WRENCH_COLUMNS = tuple(f"wrench_{name}" for name in WRENCH_FIELDS)
SHARD_NAME = re.compile(
    rf"(?:{'|'.join(CONFIGS)})/(?:{'|'.join(SPLIT_NAMES.values())})-[0-9]{{5}}-of-[0-9]{{5}}\.parquet"
)  # what `shard_names` gives


def features() -> dict[str, Any]:
    """The `datasets.Features` of each configuration."""
    from datasets import Audio, Features, Image, Sequence, Value

    text, flag, integer, number = Value("string"), Value("bool"), Value("int32"), Value("float64")
    identity = {
        "episode_id": text,
        "setting": text,
        "agent": text,
        "model": text,
        "protocol": text,
        "sound_mode": text,
        "objects": integer,
        "seed": Value("int64"),
    }
    outcome = {
        "success": flag,
        "end_reason": text,
        "rounds": integer,
        "invalid_commands": integer,
        "picked": text,
        "picked_material": text,
        "target": text,
        "target_material": text,
    }
    conversations = Features(
        {
            **identity,
            "instruction": text,
            "messages": [{"role": text, "content": text}],
            **outcome,
            **{f"actions_{skill}": integer for skill in SKILLS},
            "explanation": text,
            "object_names": Sequence(text),
            "materials": Sequence(text),
            "masses_kg": Sequence(number),
            "scene_image": Image(),
        }
    )
    actions = Features(
        {
            **identity,
            "round": integer,
            "line": text,
            "reply": text,
            "skill": text,
            "object": text,
            "object_id": text,
            "motion_ok": flag,
            "failure": text,
            "in_container": flag,
            "t_start": number,
            "t_end": number,
            **dict.fromkeys(READING_COLUMNS, number),
            **dict.fromkeys(WRENCH_COLUMNS, number),
            "image": Image(),
            "audio": Audio(),
            "object_material": text,
            "object_mass_kg": number,
            **outcome,
        }
    )
    return {"conversations": conversations, "actions": actions}


def wav_bytes(pcm: np.ndarray, rate: int) -> bytes:
    """16-bit PCM samples as a mono WAV file."""
    buffer = io.BytesIO()
    soundfile.write(buffer, np.asarray(pcm, dtype=np.int16), rate, format="WAV", subtype="PCM_16")
    return buffer.getvalue()


def episode_rows(
    path: Path, template: PromptTemplate, chat_rules: Callable[[str], ChatRules]
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The conversations row and the actions rows of one complete recording."""
    record = read_episode(path, topics=(t.TOPIC_CHAT,))
    conversation = conversation_of(record, template, chat_rules)
    row, _turns = episode_row(record)
    scene = record.metadata.get(t.META_SCENE, {})
    truth = record.metadata.get(t.META_GROUND_TRUTH, {})
    objects = json_field(scene, "objects", [])
    media = read_media(record)
    identity = {
        "episode_id": conversation.episode_id,
        "setting": conversation.setting,
        "agent": conversation.agent,
        "model": row["model"],
        "protocol": conversation.protocol,
        "sound_mode": conversation.sound_mode,
        "objects": conversation.objects,
        "seed": conversation.seed,
    }
    outcome = {
        name: row[name]
        for name in ("success", "end_reason", "rounds", "invalid_commands", "picked", "picked_material")
    }
    outcome.update(target=row["target"], target_material=row["target_material"])
    episode = {
        **identity,
        "instruction": row["instruction"],
        "messages": list(conversation.messages),
        **outcome,
        **{f"actions_{skill}": row[f"actions_{skill}"] for skill in SKILLS},
        "explanation": record.outcome.explanation if record.outcome else None,
        "object_names": [obj["name"] for obj in objects],
        "materials": list(row["materials"]),
        "masses_kg": json_field(truth, "masses_kg", []),
        "scene_image": media.scene_frame,
    }
    names = {obj["object_id"]: obj["name"] for obj in objects}
    truths = {obj["object_id"]: json_field(truth, obj["object_id"], {}) for obj in objects}
    actions = [
        _action_row(action, identity, outcome, names, truths, conversation.episode_id)
        for action in media.actions
    ]
    return episode, actions


def _action_row(
    action: RecordedAction,
    identity: dict[str, Any],
    outcome: dict[str, Any],
    names: dict[str, str],
    truths: dict[str, dict[str, Any]],
    episode_id: str,
) -> dict[str, Any]:
    truth = truths.get(action.object_id, {})
    audio = None
    if action.audio is not None and action.audio_rate:
        name = f"{episode_id}-r{action.round}.wav"
        audio = {"bytes": wav_bytes(action.audio, action.audio_rate), "path": name}
    wrench = [None] * len(WRENCH_COLUMNS) if action.wrench is None else action.wrench.tolist()
    return {
        **identity,
        "round": action.round,
        "line": action.line,
        "reply": action.reply,
        "skill": action.skill,
        "object": names.get(action.object_id, action.object_id),
        "object_id": action.object_id,
        "motion_ok": action.motion_ok,
        "failure": action.failure,
        "in_container": action.in_container,
        "t_start": action.t_start,
        "t_end": action.t_end,
        **{name: action.readings.get(name) for name in READING_COLUMNS},
        **dict(zip(WRENCH_COLUMNS, wrench, strict=True)),
        "image": action.frame,
        "audio": audio,
        "object_material": truth.get("material"),
        "object_mass_kg": truth.get("mass_kg"),
        **outcome,
    }


def shard_names(config: str, split: str, episodes: int) -> list[str]:
    """The Hub's shard names of one split: `<config>/<split>-00000-of-00003.parquet`, ..."""
    count = max(1, math.ceil(episodes / EPISODES_PER_SHARD))
    return [f"{config}/{split}-{index:05d}-of-{count:05d}.parquet" for index in range(count)]


def _chunks(items: Sequence[Any], size: int) -> Iterator[Sequence[Any]]:
    for start in range(0, len(items), size):
        yield items[start : start + size]


def write_hf_dataset(
    out_dir: Path,
    splits: dict[str, list[tuple[Path, Conversation]]],
    *,
    template: PromptTemplate,
    chat_rules: Callable[[str], ChatRules],
    selection: ExportFilter,
    val_fraction: float,
    sources: Sequence[str],
    incomplete: int,
    progress: bool = True,
) -> dict[str, Any]:
    """Write the selected episodes (`splits`: split_by_seed's, each conversation with its file) as
    a Hugging Face dataset into `out_dir` and return its manifest (module docstring)."""
    from datasets import Dataset
    from datasets.utils.logging import disable_progress_bar

    check_output_folder(out_dir, HF_FORMAT)
    earlier = earlier_shards(out_dir)
    disable_progress_bar()  # the export shows its own
    schema = features()
    written: dict[str, Path] = {}  # final name → the complete temporary file
    data_files: dict[str, dict[str, list[str]]] = {config: {} for config in CONFIGS}
    total = sum(len(pairs) for pairs in splits.values())
    bar = tqdm(total=total, desc="export hf", unit="episode", disable=not progress or None)
    try:
        for split, pairs in splits.items():
            if not pairs:
                continue
            name = SPLIT_NAMES[split]
            shards = {config: shard_names(config, name, len(pairs)) for config in CONFIGS}
            for index, chunk in enumerate(_chunks(pairs, EPISODES_PER_SHARD)):
                rows: dict[str, list[dict[str, Any]]] = {config: [] for config in CONFIGS}
                for path, _conversation in chunk:
                    episode, actions = episode_rows(path, template, chat_rules)
                    rows["conversations"].append(episode)
                    rows["actions"].extend(actions)
                    bar.update()
                for config in CONFIGS:
                    shard = shards[config][index]
                    temporary = unique_temporary_path(out_dir / shard)
                    temporary.parent.mkdir(parents=True, exist_ok=True)
                    written[shard] = temporary
                    Dataset.from_list(rows[config], features=schema[config]).to_parquet(str(temporary))
            for config in CONFIGS:
                data_files[config][name] = shards[config]
    except BaseException:
        for temporary in written.values():
            temporary.unlink(missing_ok=True)
        raise
    finally:
        bar.close()
    hashes = {name: _sha256(temporary) for name, temporary in written.items()}
    for name, temporary in written.items():
        os.replace(temporary, out_dir / name)
    for stale in set(earlier) - set(written):
        _remove_if_unchanged(out_dir / stale, earlier[stale])
    summaries = {SPLIT_NAMES[name]: SplitSummary.of([c for _, c in pairs]) for name, pairs in splits.items()}
    manifest = {
        "format": HF_FORMAT,
        "sources": list(sources),
        "prompt": {"name": template.name, "sha256": template.sha256},
        "filter": asdict(selection),
        "val_fraction": val_fraction,
        "incomplete_skipped": incomplete,
        "episodes_per_shard": EPISODES_PER_SHARD,
        "splits": {name: asdict(summary) for name, summary in summaries.items()},
        "files": dict(sorted(hashes.items())),
        "sha256": hashlib.sha256(json.dumps(sorted(hashes.items())).encode()).hexdigest(),
    }
    write_atomically(out_dir / CARD, dataset_card(manifest, data_files, schema))
    write_atomically(out_dir / MANIFEST, json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return manifest


def earlier_shards(out_dir: Path) -> dict[str, str]:
    """The shards (name → sha256) the earlier export into `out_dir` lists in its manifest.

    A ValueError, before anything is written, when an entry is not a shard name of ours (`../x`,
    `/abs/x`) or a configuration's folder is a link or a file: writing or removing there would
    reach outside `out_dir`.
    """
    manifest = out_dir / MANIFEST
    files = (previous_manifest(out_dir) or {}).get("files", {})
    if not isinstance(files, dict):
        raise ValueError(f"{manifest}: 'files' is not a table of shards; choose another --out")
    for name in files:
        if not SHARD_NAME.fullmatch(str(name)):
            raise ValueError(
                f"{manifest} lists {name!r}, which is not a shard `matcha export --format hf` writes; "
                "nothing was changed. Choose another --out"
            )
    for config in CONFIGS:
        folder = out_dir / config
        if (folder.exists() or folder.is_symlink()) and not plain_folder(folder):
            raise ValueError(f"{folder} is a link or a file, not a folder of shards; choose another --out")
    return files


def _remove_if_unchanged(path: Path, sha256: str) -> None:
    """Remove a shard of the earlier export that this one does not write: only the regular file
    with the content that export recorded; anything else is named on stderr and kept."""
    if not (path.exists() or path.is_symlink()):
        return
    if plain_file(path) and _sha256(path) == sha256:
        path.unlink()
        return
    note = f"export: kept {path}: the earlier export listed it, but it is not the file that export wrote"
    print(printable(note), file=sys.stderr)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def dataset_card(
    manifest: dict[str, Any], data_files: dict[str, dict[str, list[str]]], schema: dict[str, Any]
) -> str:
    """The dataset card: its YAML header (configurations, files, features) and what the data is."""
    from datasets import DatasetInfo
    from datasets.info import DatasetInfosDict
    from datasets.utils.metadata import MetadataConfigs
    from huggingface_hub import DatasetCard, DatasetCardData

    card_data = DatasetCardData(pretty_name="Matcha episodes", task_categories=["robotics"])
    configs = {
        config: {"data_files": [{"split": split, "path": paths} for split, paths in files.items()]}
        for config, files in data_files.items()
        if files
    }
    MetadataConfigs(configs).to_dataset_card_data(card_data)
    infos = {config: DatasetInfo(features=schema[config], config_name=config) for config in configs}
    DatasetInfosDict(infos).to_dataset_card_data(card_data)
    counts = [
        f"| {split} | {summary['episodes']} | {summary['successful']} | "
        f"{', '.join(f'`{s}` {n}' for s, n in sorted(summary['settings'].items()))} |"
        for split, summary in manifest["splits"].items()
    ]
    body = [
        "# Matcha episodes",
        "",
        "Recorded episodes of the Matcha tabletop (a robot that chats with its environment: it knocks on,",
        "touches and weighs look-alike blocks and picks up the one it was asked for), written by",
        "`matcha export --format hf` with the `datasets` library. Load them with",
        '`datasets.load_dataset("<this folder>", "conversations")` or `..., "actions")`.',
        "",
        "- `conversations`: one row per episode: identity, the chat `messages` as the LLM agents see",
        f"  them (system message: prompt template `{manifest['prompt']['name']}`), the outcome, the",
        "  ground truth (`materials`, `masses_kg` in scene order) and the camera frame of the scene.",
        "- `actions`: one row per executed skill: the agent's `line` and the `reply`, the skill's",
        "  readings (one column each, empty where the skill has none), the wrist wrench at the skill's",
        "  largest force (N, N·m), the camera frame after the skill (`image`), the impact audio as",
        "  recorded (`audio`, 16-bit PCM), the object's ground truth and the episode's outcome.",
        "",
        f"- Sources: {', '.join(manifest['sources'])}",
        f"- Filter: {json.dumps(manifest['filter'], sort_keys=True)}",
        f"- Split by seed: the highest {manifest['val_fraction']:.0%} of the seeds are `validation`",
        f"- Incomplete episodes skipped: {manifest['incomplete_skipped']}",
        f"- Data sha256: {manifest['sha256']}",
        "",
        "| Split | Episodes | Successful | Settings |",
        "| --- | --- | --- | --- |",
        *counts,
    ]
    return DatasetCard(f"---\n{card_data.to_yaml()}\n---\n\n" + "\n".join(body) + "\n").content
