"""An on-disk response cache in front of any backend: the same request is answered from disk.

The key is a hash of backend kind, model, mode, prompt and every decoding parameter, so re-running a
setting costs nothing and yields the same transcript. Entries are small JSON files written
atomically (safe with several worker processes sharing the directory).
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
from pathlib import Path

from pipeline.agent.backends.base import Backend, Completion, CompletionRequest


def cache_key(backend: str, model: str, mode: str, request: CompletionRequest) -> str:
    """The hex digest identifying one request to one model."""
    material = {
        "backend": backend,
        "model": model,
        "mode": mode,
        "prompt": request.prompt,
        **request.parameters(),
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
        self.hits = 0
        self.misses = 0

    def reset(self) -> None:
        self.inner.reset()

    def _path(self, key: str) -> Path:
        return self.directory / key[:2] / f"{key}.json"

    def complete(self, request: CompletionRequest) -> Completion:
        """The stored answer if there is one, else the inner backend's (then stored)."""
        started = time.perf_counter()
        path = self._path(cache_key(self.name, self.model, self.mode, request))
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
            "text": completion.text,
            "prompt_tokens": completion.prompt_tokens,
            "completion_tokens": completion.completion_tokens,
            "latency_s": completion.latency_s,
        }
        handle, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(handle, "w", encoding="utf-8") as out:
            json.dump(entry, out)
        os.replace(tmp, path)
