"""Training examples from an exported training set, and length-bucketed batches."""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pipeline.agent.backends.chat_format import IGNORE, encode_conversation
from pipeline.export.dataset import MANIFEST, read_jsonl


@dataclass(frozen=True)
class Example:
    """One tokenized conversation."""

    ids: list[int]
    labels: list[int]


def read_training_set(dataset_dir: Path) -> tuple[dict[str, Any], dict[str, list[list[dict[str, Any]]]]]:
    """The manifest and the train/val message lists of a `matcha export` folder."""
    manifest_path = Path(dataset_dir) / MANIFEST
    if not manifest_path.is_file():
        raise FileNotFoundError(f"{manifest_path} not found: {dataset_dir} is not a `matcha export` folder")
    manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
    splits = {name: read_jsonl(Path(dataset_dir) / f"{name}.jsonl") for name in ("train", "val")}
    if not splits["train"]:
        raise ValueError(f"{Path(dataset_dir) / 'train.jsonl'} holds no conversation")
    return manifest, splits


def trained_on(dataset_manifest: dict[str, Any]) -> dict[str, Any]:
    """What a training set holds, for the agent folder's manifest and the report's rows: the
    demonstrators, whether only successful episodes were kept, the episodes (train + val) and their
    counts per protocol, object count and sound mode, the rejected lines they hold, the episodes
    whose feedback was re-worded and the reading drills (from the export's `dataset.json`)."""
    protocols: Counter[str] = Counter()
    agents: Counter[str] = Counter()
    sound_modes: Counter[str] = Counter()
    objects: Counter[str] = Counter()
    for split in dataset_manifest["splits"].values():
        for setting, count in split["settings"].items():
            protocol, rest = setting.split("-", 1)
            agent, mode = rest.rsplit("-", 1)
            protocols[protocol] += count
            agents[agent] += count
            sound_modes[mode] += count
        objects.update(split.get("objects", {}))
    return {
        "demonstrators": sorted(agents),
        "successful_only": bool(dataset_manifest["filter"]["successful_only"]),
        "episodes": sum(protocols.values()),
        "protocols": dict(protocols),
        "objects": dict(sorted(objects.items())),
        "sound_modes": dict(sorted(sound_modes.items())),
        "rejected_lines": sum(split["rejected_turns"] for split in dataset_manifest["splits"].values()),
        "reworded_episodes": sum(split.get("reworded", 0) for split in dataset_manifest["splits"].values()),
        "reading_drills": sum(split.get("drills", 0) for split in dataset_manifest["splits"].values()),
    }


def surface_forms(dataset_manifest: dict[str, Any]) -> dict[str, Any] | None:
    """How many distinct surface forms the training split gave each canonical sentence (the export's
    `rewording.train_sentences`): the sentences re-worded and the fewest, median and most forms of
    one; None when the export re-worded nothing."""
    sentences = dataset_manifest.get("rewording", {}).get("train_sentences", {})
    if not sentences:
        return None
    forms = sorted(counts["forms"] for counts in sentences.values())
    return {"sentences": len(forms), "min": forms[0], "median": float(np.median(forms)), "max": forms[-1]}


def tokenize(tokenizer: Any, conversations: list[list[dict[str, Any]]]) -> list[Example]:
    """Every conversation as token ids with assistant-only labels (none on a rejected line)."""
    return [Example(*encode_conversation(tokenizer, messages)) for messages in conversations]


def batches(examples: list[Example], batch_size: int, rng: np.random.Generator) -> list[list[Example]]:
    """Shuffled batches of similar lengths (less padding): shuffle, sort within windows, shuffle batches."""
    order = rng.permutation(len(examples))
    window = batch_size * 8
    result: list[list[Example]] = []
    for start in range(0, len(order), window):
        chunk = sorted(order[start : start + window], key=lambda i: len(examples[i].ids))
        result += [[examples[i] for i in chunk[k : k + batch_size]] for k in range(0, len(chunk), batch_size)]
    return [result[k] for k in rng.permutation(len(result))]


def padding_id(tokenizer: Any) -> int:
    """The token id batches are padded with: the tokenizer's pad token, else its end of text."""
    return int(tokenizer.pad_token_id if tokenizer.pad_token_id is not None else tokenizer.eos_token_id)


def collate(batch: list[Example], pad_id: int) -> dict[str, torch.Tensor]:
    """Right-padded input ids, attention mask and labels of one batch."""
    length = max(len(example.ids) for example in batch)
    ids = torch.full((len(batch), length), pad_id, dtype=torch.long)
    labels = torch.full((len(batch), length), IGNORE, dtype=torch.long)
    mask = torch.zeros((len(batch), length), dtype=torch.long)
    for row, example in enumerate(batch):
        n = len(example.ids)
        ids[row, :n] = torch.tensor(example.ids)
        labels[row, :n] = torch.tensor(example.labels)
        mask[row, :n] = 1
    return {"input_ids": ids, "attention_mask": mask, "labels": labels}
