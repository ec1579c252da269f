"""Selecting recorded conversations and writing them as a training set.

A training set is a folder with `train.jsonl` / `val.jsonl` (chat format: one
`{"messages": [...]}` object a line, what fine-tuning tools and services read), their parquet
twins `train.parquet` / `val.parquet` (the same messages plus each episode's identity and
outcome), `dataset.json` (what was selected, counts and a hash of the data) and `README.md`
(the dataset card). Episodes are sorted by setting and seed, so exporting the same recordings
twice gives identical bytes.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm import tqdm

from pipeline.agent.prompt import PromptTemplate
from pipeline.agent.rules import ChatRules
from pipeline.atomic import write_atomically
from pipeline.digests import file_sha256
from pipeline.export.conversation import Conversation, IncompleteEpisode, read_conversation
from pipeline.export.wording import Rewording
from pipeline.printable import printable
from pipeline.record.index import recording_files
from pipeline.record.reader import DamagedRecording

MANIFEST = "dataset.json"
CHAT_FORMAT = "chat-jsonl"
SPLITS = ("train", "val")
DRILLED_SPLITS = ("train",)  # the splits that hold the reading drills: validation scores episodes only
CARD = "README.md"


@dataclass(frozen=True)
class ExportFilter:
    """Which episodes go into the training set (empty tuples select everything)."""

    settings: tuple[str, ...] = ()
    agents: tuple[str, ...] = ()
    protocols: tuple[str, ...] = ()
    sound_modes: tuple[str, ...] = ()
    successful_only: bool = False
    seed_min: int | None = None
    seed_max: int | None = None  # inclusive

    def accepts(self, conversation: Conversation) -> bool:
        """Whether the episode passes every filter."""
        checks = (
            (self.settings, conversation.setting),
            (self.agents, conversation.agent),
            (self.protocols, conversation.protocol),
            (self.sound_modes, conversation.sound_mode),
        )
        if any(allowed and value not in allowed for allowed, value in checks):
            return False
        if self.successful_only and not conversation.success:
            return False
        if self.seed_min is not None and conversation.seed < self.seed_min:
            return False
        return self.seed_max is None or conversation.seed <= self.seed_max


def episode_files(sources: Sequence[Path]) -> list[Path]:
    """The episode files named by `sources`: `.mcap` files, folders of them, or episode index parquets."""
    files: set[Path] = set()
    for source in sources:
        if not source.exists():
            raise FileNotFoundError(f"episode source {source} not found")
        if source.is_dir():
            files.update(recording_files(source))
        elif source.suffix == ".parquet":
            index = pd.read_parquet(source)
            if "path" not in index.columns:
                raise ValueError(f"{source}: not an episode index (it has no 'path' column)")
            files.update(Path(path) for path in index["path"])
        elif source.suffix == ".mcap":
            files.add(source)
        else:
            raise ValueError(f"{source}: not an episode file, folder of episodes or episode index")
    return sorted(files)


def collect(
    files: Iterable[Path],
    template: PromptTemplate,
    selection: ExportFilter,
    chat_rules: Callable[[str], ChatRules],
    progress: bool = True,
    rewording: Rewording | None = None,
) -> tuple[list[Conversation], int]:
    """The selected conversations of the complete episodes in `files` (`chat_rules`: the conversation
    rules of a protocol name; `rewording`: how feedback is re-worded, None: as recorded), and how
    many were incomplete.

    A damaged file (a checksum that does not match) is named on stderr and left out.
    """
    selected, incomplete = collect_files(files, template, selection, chat_rules, progress, rewording)
    return [conversation for _, conversation in selected], incomplete


def collect_files(
    files: Iterable[Path],
    template: PromptTemplate,
    selection: ExportFilter,
    chat_rules: Callable[[str], ChatRules],
    progress: bool = True,
    rewording: Rewording | None = None,
) -> tuple[list[tuple[Path, Conversation]], int]:
    """`collect`, each conversation with the file it was read from."""
    selected: list[tuple[Path, Conversation]] = []
    incomplete = 0
    for path in tqdm(list(files), desc="export", unit="episode", disable=not progress or None):
        if not path.is_file():
            raise FileNotFoundError(f"episode file {path} not found")
        try:
            conversation = read_conversation(path, template, chat_rules, rewording)
        except DamagedRecording as error:
            tqdm.write(printable(f"export: skipped {path}: {error.reason}"), file=sys.stderr)
            continue
        except IncompleteEpisode:
            incomplete += 1
            continue
        if selection.accepts(conversation):
            selected.append((path, conversation))
    selected.sort(key=lambda pair: (pair[1].setting, pair[1].objects, pair[1].seed, pair[1].episode_id))
    return selected, incomplete


def split_by_seed(conversations: list[Conversation], val_fraction: float) -> dict[str, list[Conversation]]:
    """Train and validation sets by seed: the highest `val_fraction` of the distinct seeds go to val.

    Splitting by seed keeps one scene (the same seed in another sound mode or setting) on one side.
    """
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"the validation fraction must be in [0, 1), got {val_fraction}")
    seeds = sorted({c.seed for c in conversations})
    val_seeds = set(seeds[len(seeds) - math.ceil(val_fraction * len(seeds)) :]) if val_fraction else set()
    return {
        "train": [c for c in conversations if c.seed not in val_seeds],
        "val": [c for c in conversations if c.seed in val_seeds],
    }


def with_drills(conversations: list[Conversation]) -> list[tuple[Conversation, int, tuple]]:
    """(conversation, drill index, messages) of every line a split writes: each episode (drill 0),
    and after it its reading drills."""
    lines = []
    for c in conversations:
        lines.append((c, 0, c.messages))
        lines += [(c, drill.index, drill.messages) for drill in c.drills]
    return lines


def jsonl_bytes(conversations: list[Conversation]) -> bytes:
    """Chat-format JSON Lines: one `{"messages": [...]}` object a line (each episode, then its
    reading drills)."""
    lines = [
        json.dumps({"messages": list(messages)}, ensure_ascii=False)
        for _, _, messages in with_drills(conversations)
    ]
    return "".join(line + "\n" for line in lines).encode("utf-8")


def parquet_bytes(conversations: list[Conversation]) -> bytes:
    """The parquet twin: identity, outcome and the messages (as the same JSON) of every line, with
    its `drill` (0: the episode itself)."""
    columns = [name for name in Conversation.__dataclass_fields__ if name not in ("surfaces", "drills")]
    rows = [
        {
            **{name: getattr(c, name) for name in columns},
            "drill": index,
            "messages": json.dumps(list(messages), ensure_ascii=False),
        }
        for c, index, messages in with_drills(conversations)
    ]
    frame = pd.DataFrame(rows, columns=[*columns, "drill"]).astype(
        {"objects": "int64", "seed": "int64", "success": "bool", "drill": "int64"}
    )
    buffer = io.BytesIO()
    frame.to_parquet(buffer, index=False)
    return buffer.getvalue()


def read_jsonl(path: Path) -> list[list[dict[str, Any]]]:
    """The message lists of a chat-format JSON Lines file (bad lines are errors naming file and line)."""
    conversations = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        try:
            messages = json.loads(line)["messages"]
        except (ValueError, KeyError, TypeError) as error:
            raise ValueError(f"{path}:{number}: not a chat-format line ({error})") from None
        conversations.append(messages)
    return conversations


@dataclass
class SplitSummary:
    """Counts of one split, for the manifest and the card."""

    episodes: int
    successful: int
    assistant_turns: int
    rejected_turns: int  # assistant turns the loop rejected: `"weight": 0`, no loss
    reworded: int = 0  # episodes whose feedback was re-worded (`matcha export --reword`)
    drills: int = 0  # reading drills written after the episodes (`matcha export --drills`; train only)
    settings: dict[str, int] = field(default_factory=dict)
    seed_range: tuple[int, int] | None = None
    objects: dict[str, int] = field(default_factory=dict)  # episodes per object count

    @classmethod
    def of(cls, conversations: list[Conversation]) -> SplitSummary:
        settings: dict[str, int] = {}
        objects: dict[str, int] = {}
        for c in conversations:
            settings[c.setting] = settings.get(c.setting, 0) + 1
            objects[str(c.objects)] = objects.get(str(c.objects), 0) + 1
        seeds = [c.seed for c in conversations]
        return cls(
            episodes=len(conversations),
            successful=sum(c.success for c in conversations),
            assistant_turns=sum(c.assistant_turns for c in conversations),
            rejected_turns=sum(c.rejected_turns for c in conversations),
            reworded=sum(c.reworded for c in conversations),
            drills=sum(len(c.drills) for c in conversations),
            settings=settings,
            seed_range=(min(seeds), max(seeds)) if seeds else None,
            objects=dict(sorted(objects.items())),
        )


def write_dataset(
    out_dir: Path,
    splits: dict[str, list[Conversation]],
    *,
    template: PromptTemplate,
    selection: ExportFilter,
    val_fraction: float,
    sources: Sequence[str],
    incomplete: int,
    rewording: Rewording | None = None,
) -> dict:
    """Write the training set into `out_dir` (each file atomically) and return its manifest;
    `rewording`: how the feedback of the conversations was re-worded (None: it was not).

    `out_dir` must be new, empty or an earlier export (it holds `dataset.json`): nothing else is
    overwritten.
    """
    check_output_folder(out_dir, CHAT_FORMAT)
    splits = {
        name: conversations if name in DRILLED_SPLITS else [replace(c, drills=()) for c in conversations]
        for name, conversations in splits.items()
    }
    files: dict[str, bytes] = {}
    for name in SPLITS:
        files[f"{name}.jsonl"] = jsonl_bytes(splits[name])
        files[f"{name}.parquet"] = parquet_bytes(splits[name])
    data_hash = hashlib.sha256()
    for name in sorted(files):
        data_hash.update(name.encode() + b"\0" + hashlib.sha256(files[name]).digest())
    manifest = {
        "format": CHAT_FORMAT,
        "sha256": data_hash.hexdigest(),
        "sources": list(sources),
        "prompt": {"name": template.name, "sha256": template.sha256},
        "filter": asdict(selection),
        "val_fraction": val_fraction,
        "incomplete_skipped": incomplete,
        "splits": {name: asdict(SplitSummary.of(splits[name])) for name in SPLITS},
    }
    if rewording is not None:
        manifest["rewording"] = rewording_summary(rewording, splits["train"])
    files[MANIFEST] = (json.dumps(manifest, indent=2, sort_keys=True) + "\n").encode()
    files[CARD] = dataset_card(manifest, splits).encode()
    for name, data in files.items():
        write_atomically(out_dir / name, data)
    return manifest


def rewording_summary(rewording: Rewording, train: list[Conversation]) -> dict:
    """What the manifest says of the re-wording: its share, seed, drills per episode and
    surface-forms file, and for every canonical sentence how often the training conversations and
    their drills re-worded it and in how many distinct forms (numbers left as fields)."""
    said: dict[str, list[str]] = {}
    for conversation in train:
        drilled = [surface for drill in conversation.drills for surface in drill.surfaces]
        for surface in [*conversation.surfaces, *drilled]:
            said.setdefault(surface.key, []).append(surface.form)
    return {
        "share": rewording.share,
        "seed": rewording.seed,
        "drills": rewording.drills,
        "surface_forms": {"file": rewording.forms.source.name, "sha256": file_sha256(rewording.forms.source)},
        "train_sentences": {
            key: {"reworded": len(forms), "forms": len(set(forms))} for key, forms in sorted(said.items())
        },
    }


def previous_manifest(out_dir: Path) -> dict | None:
    """The manifest of an earlier export into `out_dir` (None: there is none)."""
    path = out_dir / MANIFEST
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise ValueError(f"{path} is not a manifest written by `matcha export` ({error})") from None


def check_output_folder(out_dir: Path, export_format: str) -> None:
    """A ValueError unless `out_dir` is new, empty or an earlier export of `export_format`: nothing
    else is ever overwritten."""
    if not out_dir.exists() or not any(out_dir.iterdir()):
        return
    manifest = previous_manifest(out_dir)
    if manifest is None:
        raise ValueError(
            f"{out_dir} holds files that are not a training set written by `matcha export` "
            f"(no {MANIFEST}); choose another --out"
        )
    if manifest.get("format") != export_format:
        raise ValueError(
            f"{out_dir} holds an export of format {manifest.get('format')!r}, not {export_format!r}; "
            "choose another --out"
        )


def dataset_card(manifest: dict, splits: dict[str, list[Conversation]]) -> str:
    """The dataset card: where the episodes come from, the protocol, counts and success rates."""
    everything = [c for name in SPLITS for c in splits[name]]
    protocols = sorted({c.protocol for c in everything})
    modes = sorted({c.sound_mode for c in everything})
    as_recorded = (
        "as recorded, but for the re-worded feedback (below)"
        if "rewording" in manifest
        else ("exactly as recorded")
    )
    lines = [
        "# Matcha episode conversations",
        "",
        'Chat-format conversations (`{"messages": [...]}` a line) of recorded Matcha episodes, as the',
        "LLM agents see them: the instruction and scene, the commands, the feedback and the closing",
        f"explanation. Written by `matcha export`; the turn texts are {as_recorded}. An assistant",
        'turn the loop rejected carries `"weight": 0` (no loss; the correction after it is learnt).',
        "",
        f"- Sources: {', '.join(manifest['sources'])}",
        f"- System message: prompt template `{manifest['prompt']['name']}` "
        f"(sha256 {manifest['prompt']['sha256'][:12]})",
        f"- Protocol: {', '.join(protocols) or '-'}; sound modes: {', '.join(modes) or '-'}",
        f"- Filter: {json.dumps(manifest['filter'], sort_keys=True)}",
        f"- Split by seed: the highest {manifest['val_fraction']:.0%} of the seeds are validation",
        f"- Incomplete episodes skipped: {manifest['incomplete_skipped']}",
        f"- Data sha256: {manifest['sha256']}",
        "",
        "| Split | Setting | Objects | Episodes | Seeds | Successful | Assistant turns | Rejected turns |"
        " Re-worded | Reading drills |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name in SPLITS:
        for setting, objects in sorted({(c.setting, c.objects) for c in splits[name]}):
            rows = [c for c in splits[name] if (c.setting, c.objects) == (setting, objects)]
            summary = SplitSummary.of(rows)
            low, high = summary.seed_range or (0, 0)
            rate = summary.successful / summary.episodes
            lines.append(
                f"| {name} | `{setting}` | {objects} | {summary.episodes} | {low}-{high} | "
                f"{summary.successful} ({rate:.1%}) | {summary.assistant_turns} | {summary.rejected_turns} | "
                f"{summary.reworded} | {summary.drills} |"
            )
    if "rewording" in manifest:
        lines += rewording_card(manifest["rewording"])
    return "\n".join(lines) + "\n"


def rewording_card(rewording: dict) -> list[str]:
    """The card's section on the re-worded feedback: per canonical sentence, its forms in training."""
    sentences = rewording["train_sentences"]
    lines = [
        "",
        "## Re-worded feedback",
        "",
        f"{rewording['share']:.0%} of the extended-protocol episodes (drawn per episode from seed"
        f" {rewording['seed']}) have every feedback sentence re-worded from"
        f" `{rewording['surface_forms']['file']}` (sha256 {rewording['surface_forms']['sha256'][:12]});"
        " the others, and every paper-protocol episode, keep the recorded wording."
        f" Each extended-protocol training episode also gives up to {rewording.get('drills', 0)} reading"
        " drill(s): the episode re-worded by a draw of its own, cut after one of its lines that answer"
        " a reading in words (a weight in grams is no cut), its opening line unscored"
        " (`pipeline/export/drills.py`). In the training split, drills included:",
        "",
        "| Canonical sentence | Times re-worded | Distinct forms |",
        "| --- | --- | --- |",
    ]
    for key, counts in sentences.items():
        lines.append(f"| {key} | {counts['reworded']} | {counts['forms']} |")
    return lines
