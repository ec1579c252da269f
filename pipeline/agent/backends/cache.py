"""An on-disk response cache in front of any backend: the same request is answered from disk.

The key is a hash of everything that can change an answer: backend kind, server, model, mode, the
backend's request settings, the prompt and every decoding parameter. Re-running a setting costs nothing
and yields the same transcript, while another server or model behind the same name is asked anew.
Entries are small JSON files written atomically (safe with several worker processes sharing the
directory).
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
from pathlib import Path

from pipeline.agent.backends.base import Backend, Completion, CompletionRequest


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
                self.hits += 1
                return Completion(
                    text=entry["text"],
                    latency_s=time.perf_counter() - started,
                    prompt_tokens=entry.get("prompt_tokens"),
                    completion_tokens=entry.get("completion_tokens"),
                    cached=True,
                )
            except (ValueError, KeyError):
                pass  # a damaged entry is recomputed and overwritten
        completion = self.inner.complete(request)
        self.misses += 1
        self._store(path, completion)
        return completion

    def _store(self, path: Path, completion: Completion) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        entry = {
            "server": self.server,  # for whoever reads the cache; the key already holds it
            "model": self.model,
            "text": completion.text,
            "prompt_tokens": completion.prompt_tokens,
            "completion_tokens": completion.completion_tokens,
            "latency_s": completion.latency_s,
        }
        handle, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(handle, "w", encoding="utf-8") as out:
            json.dump(entry, out)
        os.replace(tmp, path)
