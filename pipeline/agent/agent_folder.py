"""A fine-tuned agent folder (`models/agent`, written by `matcha finetune`): what it holds and how
to read it.

`agent.json` (the manifest) names the base model by file name and sha256, the prompt template the
agent was trained with (name and sha256), the chat format, every training parameter and the
dataset's hash; beside it lie the LoRA adapter (`peft`) and the same model merged into one GGUF
file for llama.cpp (`agent.gguf`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from pipeline.agent.prompt import PromptTemplate
from pipeline.digests import tree_sha256

AGENT_MANIFEST = "agent.json"
AGENT_GGUF = "agent.gguf"  # the adapter merged into the base, for llama.cpp


def is_agent_folder(folder: Path) -> bool:
    """Whether `folder` holds a fine-tuned agent's manifest."""
    return (Path(folder) / AGENT_MANIFEST).is_file()


def read_manifest(folder: Path) -> dict[str, Any]:
    """The `agent.json` of an agent folder; a missing or damaged one is an error naming the file."""
    path = Path(folder) / AGENT_MANIFEST
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} not found: {folder} is not a fine-tuned agent (run `matcha finetune`)"
        )
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not valid JSON ({error})") from None


def folder_digest(folder: Path) -> str:
    """A short hash of a model folder's files (names and contents): the model's identity in caches."""
    return tree_sha256(Path(folder))[:12]


def trained_template(folder: Path, manifest: dict[str, Any]) -> PromptTemplate:
    """The prompt template the agent of `folder` was trained with; one that has changed since is an
    error naming both."""
    template = PromptTemplate.load(manifest["prompt"]["name"])
    if template.sha256 != manifest["prompt"]["sha256"]:
        raise ValueError(
            f"{Path(folder) / AGENT_MANIFEST}: trained with prompt template {template.name!r} sha256 "
            f"{manifest['prompt']['sha256'][:12]}, but that template has changed since"
        )
    return template
