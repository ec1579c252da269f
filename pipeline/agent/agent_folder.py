"""A fine-tuned agent folder (`models/agent`, written by `matcha finetune`): what it holds and how
to read it.

`agent.json` (the manifest) names the base model by file name and sha256, the prompt template the
agent was trained with (name and sha256), the chat format, how the agent must be served (`serving`:
chat mode and that prompt template), every training parameter, the dataset's hash and what it
holds (`trained_on`: demonstrators, episodes per protocol, object count and sound mode); beside it
lie the LoRA adapter (`peft`) and the same model merged into one GGUF file for llama.cpp
(`agent.gguf`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.agent.prompt import PromptTemplate
from pipeline.digests import file_sha256, tree_sha256

AGENT_MANIFEST = "agent.json"
AGENT_GGUF = "agent.gguf"  # the adapter merged into the base, for llama.cpp
SERVING_MODE = "chat"  # trained on ChatML conversations: served, it needs chat completions


class NotAnAgentFolder(ValueError):
    """A folder that `matcha finetune` did not write: it has no `agent.json`."""


@dataclass(frozen=True)
class Serving:
    """How an agent folder's model must be served to be the same agent: the request mode and the
    prompt template (name and sha256) it was trained with."""

    mode: str
    prompt: str
    prompt_sha256: str


def agent_manifest(
    base_model: Path,
    prompt: dict[str, str],
    dataset: dict[str, str],
    training: dict[str, Any],
    trained_on: dict[str, Any],
) -> dict[str, Any]:
    """The `agent.json` of an agent fine-tuned from the GGUF file `base_model` on the export whose
    prompt template (`{"name", "sha256"}`) and dataset (`{"path", "sha256"}`) are given;
    `trained_on` says what the export holds (`finetune.data.trained_on`), for the report's rows."""
    return {
        "format": "peft-lora",
        "base_model": {"file": base_model.name, "sha256": file_sha256(base_model)},
        "chat_format": "chatml",
        "prompt": prompt,
        "serving": {"mode": SERVING_MODE, "prompt": prompt["name"], "prompt_sha256": prompt["sha256"]},
        "dataset": dataset,
        "trained_on": trained_on,
        "training": training,
    }


def write_manifest(folder: Path, manifest: dict[str, Any]) -> None:
    """Write `manifest` as the `agent.json` of `folder`."""
    (Path(folder) / AGENT_MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")


def is_agent_folder(folder: Path) -> bool:
    """Whether `folder` holds a fine-tuned agent's manifest."""
    return (Path(folder) / AGENT_MANIFEST).is_file()


def read_manifest(folder: Path) -> dict[str, Any]:
    """The `agent.json` of an agent folder. A missing folder is a FileNotFoundError, one without the
    file a NotAnAgentFolder, a damaged file a ValueError; each names the folder or the file."""
    folder = Path(folder)
    path = folder / AGENT_MANIFEST
    if not folder.is_dir():
        raise FileNotFoundError(f"agent folder {folder} not found (run `matcha finetune`, or pass hf:<dir>)")
    if not path.is_file():
        raise NotAnAgentFolder(
            f"{folder} is not a fine-tuned agent folder: it has no {AGENT_MANIFEST} (only folders "
            "written by `matcha finetune` are loaded; run `matcha finetune` to make one)"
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


def serving(manifest: dict[str, Any]) -> Serving:
    """How the agent of `manifest` must be served; a manifest older than the `serving` entry was
    trained the same way: chat mode and its recorded prompt template."""
    entry = manifest.get("serving") or {
        "mode": SERVING_MODE,
        "prompt": manifest["prompt"]["name"],
        "prompt_sha256": manifest["prompt"]["sha256"],
    }
    return Serving(mode=entry["mode"], prompt=entry["prompt"], prompt_sha256=entry["prompt_sha256"])
