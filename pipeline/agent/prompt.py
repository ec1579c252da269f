"""The few-shot prompt: a swappable template file rendered as completion text or chat messages."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from pipeline.agent.transcript import LINE_PREFIX, Transcript

DEFAULT_TEMPLATE = "matcha_5shot"
_AI = LINE_PREFIX["ai"]


@dataclass(frozen=True)
class PromptTemplate:
    """A preamble plus example conversations, written exactly as the transcript is.

    The completion rendering is the template text, a blank line, the episode's lines and a final
    `AI:` for the model to complete; the chat rendering turns the same text into messages.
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

    @property
    def prefix(self) -> str:
        """The part shared by every prompt of every episode (evaluated once by local backends)."""
        return self.text.rstrip() + "\n\n"

    def completion(self, transcript: Transcript) -> str:
        """The completion-style prompt for the agent's next line."""
        return self.prefix + "\n".join([*transcript.lines(), _AI])

    def chat(self, transcript: Transcript) -> list[dict[str, str]]:
        """The same conversation as chat messages, for servers that only offer chat completions.

        The preamble is the system message; every `AI:` line is an assistant message (a `done()`
        line belongs to the AI's turn); human and feedback lines are user messages, merged when
        consecutive.
        """
        preamble, examples = _split_preamble(self.text)
        messages: list[dict[str, str]] = [{"role": "system", "content": preamble}]
        for line in examples + transcript.lines():
            if line.startswith(_AI):
                _append(messages, "assistant", line[len(_AI) :].strip())
            elif line.strip() == "done()" and messages[-1]["role"] == "assistant":
                _append(messages, "assistant", line.strip())
            elif line.strip():
                _append(messages, "user", line.strip())
        return messages


def _split_preamble(text: str) -> tuple[str, list[str]]:
    lines = text.splitlines()
    human = LINE_PREFIX["human"]
    first = next((i for i, line in enumerate(lines) if line.startswith(human)), len(lines))
    return "\n".join(lines[:first]).strip(), lines[first:]


def _append(messages: list[dict[str, str]], role: str, content: str) -> None:
    if messages[-1]["role"] == role and role != "system":
        messages[-1]["content"] += "\n" + content
    else:
        messages.append({"role": role, "content": content})
