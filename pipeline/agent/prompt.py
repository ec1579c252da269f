"""The few-shot prompt: a swappable template file, sent before the episode's turns (completion text,
written by the protocol: `ChatRules.completion_prompt`) or turned into chat messages."""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from pipeline.agent.transcript import SPEAKER_PREFIX

DEFAULT_TEMPLATE = "matcha_5shot"
_AI = SPEAKER_PREFIX["ai"]


@dataclass(frozen=True)
class PromptTemplate:
    """A preamble plus example conversations, in the `Human:` / `AI:` line form.

    Completion prompts are the protocol's (the template text, then the episode); the chat rendering
    turns the preamble into the system message and the examples into messages.
    """

    name: str
    text: str

    @classmethod
    def load(cls, name_or_path: str | Path = DEFAULT_TEMPLATE) -> PromptTemplate:
        """A template by packaged name (`prompts/<name>.txt`) or by file path."""
        path = Path(name_or_path)
        if path.suffix == ".txt" or path.exists():
            if not path.is_file():
                raise FileNotFoundError(f"prompt template {path} not found")
            return cls(name=path.stem, text=path.read_text(encoding="utf-8"))
        packaged = resources.files("pipeline.agent").joinpath("prompts", f"{name_or_path}.txt")
        if not packaged.is_file():
            raise FileNotFoundError(
                f"no packaged prompt template {name_or_path!r} (pipeline/agent/prompts/{name_or_path}.txt); "
                "pass a path to a .txt file instead"
            )
        return cls(name=str(name_or_path), text=packaged.read_text(encoding="utf-8"))

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()

    def chat(self, conversation: Sequence[tuple[str, str]]) -> list[dict[str, str]]:
        """The template and an episode's (role, content) turns as chat messages, for servers that
        only offer chat completions (`pipeline.agent.rules.chat_turns` gives the turns).

        The preamble is the system message; in the examples every `AI:` line is an assistant
        message (a `done()` line belongs to the AI's turn) and other lines are user messages;
        consecutive messages of one role are merged.
        """
        preamble, examples = _split_preamble(self.text)
        messages: list[dict[str, str]] = [{"role": "system", "content": preamble}]
        for line in examples:
            if line.startswith(_AI):
                _append(messages, "assistant", line[len(_AI) :].strip())
            elif line.strip() == "done()" and messages[-1]["role"] == "assistant":
                _append(messages, "assistant", line.strip())
            elif line.strip():
                _append(messages, "user", line.strip())
        for role, content in conversation:
            _append(messages, role, content.strip())
        return messages


def _split_preamble(text: str) -> tuple[str, list[str]]:
    lines = text.splitlines()
    human = SPEAKER_PREFIX["human"]
    first = next((i for i, line in enumerate(lines) if line.startswith(human)), len(lines))
    return "\n".join(lines[:first]).strip(), lines[first:]


def _append(messages: list[dict[str, str]], role: str, content: str) -> None:
    if messages[-1]["role"] == role and role != "system":
        messages[-1]["content"] += "\n" + content
    else:
        messages.append({"role": role, "content": content})
