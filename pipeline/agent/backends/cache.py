"""An on-disk response cache in front of any backend: the same request is answered from disk.

The key is a hash of everything that can change an answer: backend kind, server, model, mode, the
backend's request settings, the prompt and every decoding parameter. Re-running a setting costs nothing
and yields the same transcript, while another server or model behind the same name is asked anew.
Entries are small JSON files written atomically (safe with several worker processes sharing the
directory). Only a well-formed answer is stored (text, whole token counts): a malformed one is a
`MalformedReply` and is asked again next time; a stored entry of the wrong shape counts as missing.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

from pipeline.agent.backends.base import Backend, Completion, CompletionRequest, MalformedReply
from pipeline.atomic import write_atomically


def cache_key(backend: Backend, request: CompletionRequest) -> str:
    """The hex digest identifying one request to one model on one server."""
    material = {
        "backend": backend.name,
        "server": backend.server,
        "model": backend.model,
        "mode": backend.mode,
        "settings": backend.request_settings,
        "prompt": request.prompt,
        "parameters": request.parameters(),
    }
    return hashlib.sha256(json.dumps(material, sort_keys=True).encode("utf-8")).hexdigest()


class CachedBackend:
    """Wraps `inner`; answers repeated requests from `directory` with `cached=True`."""

    def __init__(self, inner: Backend, directory: str | Path) -> None:
        self.inner = inner
        self.directory = Path(directory)
        self.name = inner.name
        self.model = inner.model
        self.mode = inner.mode
        self.server = inner.server
        self.request_settings = inner.request_settings
        self.hits = 0
        self.misses = 0

    def reset(self) -> None:
        self.inner.reset()

    def _path(self, key: str) -> Path:
        return self.directory / key[:2] / f"{key}.json"

    def complete(self, request: CompletionRequest) -> Completion:
        """The stored answer if there is one, else the inner backend's (then stored)."""
        started = time.perf_counter()
        path = self._path(cache_key(self.inner, request))
        if path.is_file():
            try:
                entry = json.loads(path.read_text(encoding="utf-8"))
            except (ValueError, UnicodeDecodeError):
                entry = None
            if _entry_problem(entry) is None:  # else a damaged entry: recomputed and overwritten
                self.hits += 1
                return Completion(
                    text=entry["text"],
                    latency_s=time.perf_counter() - started,
                    prompt_tokens=entry.get("prompt_tokens"),
                    completion_tokens=entry.get("completion_tokens"),
                    cached=True,
                )
        completion = self.inner.complete(request)
        self.misses += 1
        self._store(path, completion)
        return completion

    def _store(self, path: Path, completion: Completion) -> None:
        entry = {
            "server": self.server,  # for whoever reads the cache; the key already holds it
            "model": self.model,
            "text": completion.text,
            "prompt_tokens": completion.prompt_tokens,
            "completion_tokens": completion.completion_tokens,
            "latency_s": completion.latency_s,
        }
        problem = _entry_problem(entry)
        if problem is not None:
            raise MalformedReply(
                f"{self.name} model {self.model} gave a malformed answer, {problem}; not cached"
            )
        write_atomically(path, json.dumps(entry))


def _entry_problem(entry: object) -> str | None:
    """What is wrong with a cache entry (text and token counts of an answer), or None."""
    if not isinstance(entry, dict):
        return "not a JSON object"
    if not isinstance(entry.get("text"), str):
        return f"text must be text, got {type(entry.get('text')).__name__}"
    for name in ("prompt_tokens", "completion_tokens"):
        count = entry.get(name)
        if count is not None and (isinstance(count, bool) or not isinstance(count, int)):
            return f"{name} must be a whole number or null, got {type(count).__name__}"
    return None
