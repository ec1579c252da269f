"""What every language-model backend offers the chat loop."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Protocol


class LLMBackendError(RuntimeError):
    """A backend could not produce an answer (server down, bad reply, model missing...)."""


class MalformedReply(LLMBackendError):
    """A reply that is not an answer of the expected shape (a field missing or of the wrong type).

    The message names the field; such a reply is never cached, so a fixed server is asked again.
    """


class ReplyTooLong(MalformedReply):
    """A reply longer than its request allows (a server that ignores `max_tokens`): reading stopped at
    the bound, nothing of it is kept or cached, and the message quotes a few words at most."""


class LLMServerDown(LLMBackendError):
    """The server never answered (refused connections, deadlines): every attempt failed without a
    complete reply.

    Distinguished from other backend errors so that `matcha generate` can stop a setting whose server
    is gone instead of spending every retry on every remaining episode.
    """


@dataclass(frozen=True)
class CompletionRequest:
    """One request: completion text or chat messages, and the decoding parameters."""

    prompt: str | list[dict[str, str]]
    max_tokens: int
    temperature: float = 0.0
    stop: tuple[str, ...] = ("\n",)
    seed: int | None = None
    grammar: str | None = None  # GBNF admitting only the scene's commands; None = unconstrained

    def parameters(self) -> dict[str, Any]:
        """The decoding parameters (everything but the prompt), as recorded and cached."""
        params = asdict(self)
        params.pop("prompt")
        params["stop"] = list(self.stop)
        return params


@dataclass(frozen=True)
class Completion:
    """A backend's answer with its cost."""

    text: str
    latency_s: float
    prompt_tokens: int | None = None
    completion_tokens: int | None = None
    cached: bool = False
    extra: dict[str, Any] = field(default_factory=dict)


class Backend(Protocol):
    """A text generator: `name` is the backend kind (openai, gguf, replay), `model` its model.

    `server` says where the answers come from (a server's base URL, a model or replay file), and
    `request_settings` holds the backend's settings that shape a request beyond `CompletionRequest`
    (e.g. the request field a grammar is sent in): both are part of the response cache's key.
    """

    name: str
    model: str
    mode: str  # "completion" (prompt text) or "chat" (messages)
    server: str
    request_settings: dict[str, Any]

    def complete(self, request: CompletionRequest) -> Completion: ...

    def reset(self) -> None:
        """Called at the start of every episode (replay rewinds; others keep their state)."""
        ...
