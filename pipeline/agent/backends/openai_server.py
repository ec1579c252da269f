"""`openai:<model>`: any OpenAI-compatible server (OpenAI, vLLM, llama.cpp server, Ollama) over HTTP.

Completion mode (as the paper) posts to `/completions`, chat mode to `/chat/completions`. Transient
failures (HTTP 429, 5xx, timeouts, refused connections) are retried with exponential backoff; when no
attempt got a reply at all the error is `LLMServerDown`. The API key is sent as a header only and never
appears in errors, records or `repr`.
"""

from __future__ import annotations

import os
import time
from typing import Any

import httpx

from pipeline.agent.backends.base import Completion, CompletionRequest, LLMBackendError, LLMServerDown
from pipeline.params import OpenAIParams

MODES = ("completion", "chat")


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
        self.model = model
        self.mode = mode
        self.base_url = base_url.rstrip("/")
        self.server = self.base_url
        self.retries = int(retries)
        self.backoff_s = float(backoff_s)
        self.grammar_field = grammar_field
        self.request_settings: dict[str, Any] = {"grammar_field": grammar_field}
        headers = {"Authorization": f"Bearer {api_key}"} if api_key else {}
        self._client = httpx.Client(timeout=httpx.Timeout(float(timeout_s)), headers=headers)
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
            api_key=os.environ.get("OPENAI_API_KEY"),
            mode=openai_params.mode,
            timeout_s=openai_params.timeout_s,
            retries=openai_params.retries,
            backoff_s=openai_params.backoff_s,
            grammar_field=openai_params.grammar_field,
        )

    def __repr__(self) -> str:
        return f"OpenAIBackend(model={self.model!r}, base_url={self.base_url!r}, mode={self.mode!r})"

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
        (LLMServerDown when no attempt got a reply)."""
        url, body = self._body(request)
        attempts = self.retries + 1
        problem = "no attempt made"
        replied = False
        started = time.perf_counter()
        for attempt in range(attempts):
            delay = self.backoff_s * 2**attempt
            try:
                response = self._client.post(url, json=body)
            except httpx.TimeoutException:
                problem = f"no answer within {self.timeout_s:g} s (timeout)"
            except httpx.TransportError as error:
                problem = f"cannot connect ({type(error).__name__}: {error})"
            else:
                replied = True
                if response.status_code == 429 or response.status_code >= 500:
                    problem = f"HTTP {response.status_code}: {response.text[:200]}"
                    delay = max(delay, _retry_after(response))
                elif response.status_code >= 400:
                    raise LLMBackendError(
                        f"server {url} refused the request for model {self.model!r}: "
                        f"HTTP {response.status_code}: {response.text[:300]}"
                    )
                else:
                    return self._completion(response, url, time.perf_counter() - started)
            if attempt + 1 < attempts:
                time.sleep(delay)
        error_class = LLMBackendError if replied else LLMServerDown
        raise error_class(
            f"OpenAI-compatible server {url} failed {attempts} time(s): {problem}. "
            "Check that it is running, or set OPENAI_BASE_URL / agent.openai.base_url"
        )

    def _completion(self, response: httpx.Response, url: str, latency_s: float) -> Completion:
        try:
            payload = response.json()
            choice = payload["choices"][0]
            text = choice["message"]["content"] if self.mode == "chat" else choice["text"]
        except (ValueError, KeyError, IndexError, TypeError) as error:
            field = "message.content" if self.mode == "chat" else "text"
            raise LLMBackendError(
                f"server {url} sent a reply without choices[0].{field} ({type(error).__name__}): "
                f"{response.text[:300]}"
            ) from None
        usage = payload.get("usage") or {}
        return Completion(
            text=text or "",
            latency_s=latency_s,
            prompt_tokens=usage.get("prompt_tokens"),
            completion_tokens=usage.get("completion_tokens"),
        )


def _retry_after(response: httpx.Response) -> float:
    """The server's Retry-After seconds (capped at 30 s), or 0."""
    try:
        return min(float(response.headers.get("retry-after", 0)), 30.0)
    except ValueError:
        return 0.0
