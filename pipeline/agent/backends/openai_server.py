"""`openai:<model>`: any OpenAI-compatible server (OpenAI, vLLM, llama.cpp server, Ollama) over HTTP.

Completion mode (as the paper) posts to `/completions`, chat mode to `/chat/completions`. Each attempt
has one deadline for the whole request (`agent.openai.timeout_s`, `http_deadline`), so a server that
trickles its answer cannot hold an episode for ever. Transient failures (HTTP 429, 5xx, deadlines,
refused connections) are retried with exponential backoff; when no attempt got a complete reply the
error is `LLMServerDown`. A reply that is not an answer of the expected shape is a `MalformedReply`;
one longer than its `max_tokens` allows (in bytes of the HTTP body, in characters of the answer) is a
`ReplyTooLong`, read no further than the bound. The API key is sent as a header only and never
appears in errors, records or `repr`; a key that cannot be sent as it is (a line break, a space) is
a `MalformedAPIKey` before any request, naming the variable, not the key. What the server sends back
is quoted in errors with its control characters made visible.
"""

from __future__ import annotations

import json
import os
import time
import urllib.parse
from typing import Any

import httpcore

from pipeline.agent.backends.base import (
    Completion,
    CompletionRequest,
    LLMBackendError,
    LLMServerDown,
    MalformedReply,
    ReplyTooLong,
)
from pipeline.http_deadline import NO_ANSWER_ERRORS, BoundedResponse, DeadlineClient, ResponseTooLarge
from pipeline.params import OpenAIParams
from pipeline.printable import excerpt

MODES = ("completion", "chat")
QUOTED_CHARACTERS = 300  # of a server's reply, in an error message
RETRY_AFTER_CAP_S = 30.0
API_KEY_VARIABLE = "OPENAI_API_KEY"
# the longest answer a server that honours max_tokens can send: no tokenizer's token spells more
# characters than this; the reply's JSON holds the answer escaped (\uXXXX: 6 bytes a character) and
# an envelope (ids, usage, finish reason) of a few hundred bytes
CHARACTERS_PER_TOKEN = 256
JSON_BYTES_PER_CHARACTER = 6
REPLY_ENVELOPE_BYTES = 64 * 1024


class MalformedAPIKey(ValueError):
    """An API key that cannot be sent as it is (a line break, a space, a control or non-ASCII
    character): the message says what and where, never the key."""


def checked_api_key(key: str | None) -> str | None:
    """`key` (None when empty) if an Authorization header can carry it as it is; else a
    MalformedAPIKey that shows none of it."""
    if not key:
        return None
    bad = [index for index, character in enumerate(key) if not "!" <= character <= "~"]
    if not bad:
        return key
    first, hint = bad[0], ""
    if set(key[first:]) <= {"\r", "\n"}:
        problem = "ends with a line break (as `cat key.txt` leaves it)"
        hint = '. Set it without one, e.g. export OPENAI_API_KEY="$(cat key.txt)"'
    elif key[first] in "\r\n":
        problem = f"holds a line break (CR or LF) at character {first + 1}"
    else:
        problem = f"holds a space, control or non-ASCII character at character {first + 1}"
    raise MalformedAPIKey(
        f"{API_KEY_VARIABLE} {problem}: an HTTP header cannot carry it, so nothing was sent and the key "
        f"is not shown{hint}"
    )


def api_key_from_environment() -> str | None:
    """OPENAI_API_KEY, checked (`checked_api_key`); None when it is not set."""
    return checked_api_key(os.environ.get(API_KEY_VARIABLE))


def reply_bounds(max_tokens: int) -> tuple[int, int]:
    """The most characters of answer and bytes of reply body a request for `max_tokens` may get."""
    characters = max_tokens * CHARACTERS_PER_TOKEN
    return characters, REPLY_ENVELOPE_BYTES + JSON_BYTES_PER_CHARACTER * characters


class OpenAIBackend:
    """A client for one model on one OpenAI-compatible server."""

    name = "openai"

    def __init__(
        self,
        model: str,
        *,
        base_url: str,
        api_key: str | None,
        mode: str,
        timeout_s: float,
        retries: int,
        backoff_s: float,
        grammar_field: str,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"agent.openai.mode must be one of {', '.join(MODES)}, not {mode!r}")
        if not model:
            raise ValueError("openai agent spec needs a model name: openai:<model>")
        api_key = checked_api_key(api_key)
        if "@" in urllib.parse.urlsplit(base_url).netloc:
            raise ValueError(
                "the server's URL (OPENAI_BASE_URL or agent.openai.base_url) holds a user name or password "
                "(user:password@host): this client sends none, and the URL is recorded with every "
                "episode; give the key in OPENAI_API_KEY instead (the URL is not shown)"
            )
        self.model = model
        self.mode = mode
        self.base_url = base_url.rstrip("/")
        self.server = self.base_url
        self.retries = int(retries)
        self.backoff_s = float(backoff_s)
        self.grammar_field = grammar_field
        self.request_settings: dict[str, Any] = {"grammar_field": grammar_field}
        headers = {"Accept": "application/json"} | ({"Authorization": f"Bearer {api_key}"} if api_key else {})
        self._client = DeadlineClient(self.base_url, headers)
        self.timeout_s = float(timeout_s)

    @classmethod
    def from_params(cls, model: str, openai_params: OpenAIParams) -> OpenAIBackend:
        """Build from `agent.openai`; OPENAI_BASE_URL overrides its base_url, the key is OPENAI_API_KEY."""
        base_url = os.environ.get("OPENAI_BASE_URL") or openai_params.base_url
        if not base_url:
            raise ValueError("no server for openai agent: set OPENAI_BASE_URL or agent.openai.base_url")
        return cls(
            model,
            base_url=base_url,
            api_key=os.environ.get(API_KEY_VARIABLE),
            mode=openai_params.mode,
            timeout_s=openai_params.timeout_s,
            retries=openai_params.retries,
            backoff_s=openai_params.backoff_s,
            grammar_field=openai_params.grammar_field,
        )

    def __repr__(self) -> str:
        return f"OpenAIBackend(model={self.model!r}, base_url={self.base_url!r}, mode={self.mode!r})"

    @property
    def worst_case_s(self) -> float:
        """How long one call can take against a server that never answers: every attempt's deadline
        plus the backoff between them."""
        return (self.retries + 1) * self.timeout_s + self.backoff_s * (2**self.retries - 1)

    def reset(self) -> None:
        """Nothing to rewind between episodes."""

    def _body(self, request: CompletionRequest) -> tuple[str, dict[str, Any]]:
        body: dict[str, Any] = {
            "model": self.model,
            "max_tokens": request.max_tokens,
            "temperature": request.temperature,
            "stop": list(request.stop),
        }
        if request.seed is not None:
            body["seed"] = request.seed
        if request.grammar is not None:
            body[self.grammar_field] = request.grammar
        if self.mode == "chat":
            if isinstance(request.prompt, str):
                raise ValueError("openai backend in chat mode needs chat messages, got completion text")
            body["messages"] = request.prompt
            return f"{self.base_url}/chat/completions", body
        if not isinstance(request.prompt, str):
            raise ValueError("openai backend in completion mode needs prompt text, got chat messages")
        body["prompt"] = request.prompt
        return f"{self.base_url}/completions", body

    def complete(self, request: CompletionRequest) -> Completion:
        """One completion; retries transient failures, then raises LLMBackendError saying why
        (LLMServerDown when no attempt got a complete reply, MalformedReply for a reply of the wrong
        shape, its ReplyTooLong for one longer than `request.max_tokens` allows)."""
        url, body = self._body(request)
        max_characters, max_bytes = reply_bounds(request.max_tokens)
        attempts = self.retries + 1
        problem = "no attempt made"
        replied = False
        started = time.perf_counter()
        for attempt in range(attempts):
            delay = self.backoff_s * 2**attempt
            try:
                response = self._client.post_json(url, body, self.timeout_s, max_bytes)
            except ResponseTooLarge as error:
                raise ReplyTooLong(
                    f"server {url} sent more than the {max_bytes} bytes a reply for max_tokens="
                    f"{request.max_tokens} may have (HTTP {error.status}; a server that ignores "
                    "max_tokens?): reading stopped there, nothing of it was kept"
                ) from None
            except httpcore.TimeoutException:
                problem = f"no complete answer within {self.timeout_s:g} s (agent.openai.timeout_s)"
            except NO_ANSWER_ERRORS as error:
                problem = f"cannot connect ({type(error).__name__}: {excerpt(str(error), QUOTED_CHARACTERS)})"
            else:
                replied = True
                text = response.content.decode("utf-8", errors="replace")
                if response.status == 429 or response.status >= 500:
                    problem = f"HTTP {response.status}: {excerpt(text, 200)}"
                    delay = max(delay, _retry_after(response))
                elif response.status >= 400:
                    raise LLMBackendError(
                        f"server {url} refused the request for model {self.model!r}: "
                        f"HTTP {response.status}: {excerpt(text, QUOTED_CHARACTERS)}"
                    )
                else:
                    return self._completion(text, url, time.perf_counter() - started, max_characters)
            if attempt + 1 < attempts:
                time.sleep(delay)
        error_class = LLMBackendError if replied else LLMServerDown
        raise error_class(
            f"OpenAI-compatible server {url} failed {attempts} time(s): {problem} (after "
            f"{time.perf_counter() - started:.1f} s; a silent server costs at most {self.worst_case_s:g} s). "
            "Check that it is running, or set OPENAI_BASE_URL / agent.openai.base_url"
        )

    def _completion(self, text: str, url: str, latency_s: float, max_characters: int) -> Completion:
        try:
            answer, usage = _answer_and_usage(json.loads(text), self.mode)
        except (ValueError, MalformedReply) as error:
            reason = str(error) if isinstance(error, MalformedReply) else "not JSON"
            raise MalformedReply(
                f"server {url} sent a malformed reply, {reason}: {excerpt(text, QUOTED_CHARACTERS)}"
            ) from None
        if len(answer) > max_characters:
            raise ReplyTooLong(
                f"server {url} sent an answer of {len(answer)} characters, more than the {max_characters} "
                f"its max_tokens allows ({CHARACTERS_PER_TOKEN} a token; a server that ignores max_tokens?): "
                f"not kept. It begins {excerpt(answer, 60)}"
            )
        return Completion(
            text=answer,
            latency_s=latency_s,
            prompt_tokens=usage.get("prompt_tokens"),
            completion_tokens=usage.get("completion_tokens"),
        )


def _answer_and_usage(payload: Any, mode: str) -> tuple[str, dict[str, int | None]]:
    """The answer text and token counts of a parsed reply; MalformedReply naming the field at fault."""
    if not isinstance(payload, dict):
        raise MalformedReply(f"the reply must be a JSON object, got {type(payload).__name__}")
    field, key = ("message.content", "content") if mode == "chat" else ("text", "text")
    choices = payload.get("choices")
    if not isinstance(choices, list) or not choices:
        raise MalformedReply(
            f"without choices[0].{field}: choices must be a non-empty list, got {_shown(choices)}"
        )
    holder = choices[0].get("message") if mode == "chat" and isinstance(choices[0], dict) else choices[0]
    if not isinstance(holder, dict) or key not in holder:
        raise MalformedReply(f"without choices[0].{field}")
    answer = "" if holder[key] is None else holder[key]  # some servers send null for an empty answer
    if not isinstance(answer, str):
        raise MalformedReply(f"choices[0].{field} must be text, got {_shown(answer)}")
    usage = {} if payload.get("usage") is None else payload["usage"]
    if not isinstance(usage, dict):
        raise MalformedReply(f"usage must be a mapping, got {_shown(usage)}")
    counts = {name: usage.get(name) for name in ("prompt_tokens", "completion_tokens")}
    for name, count in counts.items():
        if count is not None and (isinstance(count, bool) or not isinstance(count, int) or count < 0):
            raise MalformedReply(f"usage.{name} must be a whole number or null, got {_shown(count)}")
    return answer, counts


def _shown(value: Any) -> str:
    return f"{excerpt(repr(value), 60)} ({type(value).__name__})"


def _retry_after(response: BoundedResponse) -> float:
    """The server's Retry-After seconds (capped at 30 s), or 0."""
    for name, value in response.headers:
        if name.lower() == b"retry-after":
            try:
                return min(float(value), RETRY_AFTER_CAP_S)
            except ValueError:
                return 0.0
    return 0.0
