"""`replay:<file>`: plays back one agent line per turn from a text file (debugging and tests)."""

from __future__ import annotations

from pathlib import Path

from pipeline.agent.backends.base import Completion, CompletionRequest, LLMBackendError


class ReplayBackend:
    """Answers the n-th request of an episode with the n-th line of the file (the explanation too)."""

    name = "replay"
    mode = "completion"

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"replay file {self.path} not found")
        self.lines = self.path.read_text(encoding="utf-8").splitlines()
        self.model = self.path.name
        self.server = str(self.path.resolve())
        self.request_settings: dict[str, object] = {}
        self._next = 0

    def reset(self) -> None:
        """Start again from the first line (each episode replays the whole file)."""
        self._next = 0

    def complete(self, request: CompletionRequest) -> Completion:
        """The next line of the file; running out of lines is an error naming the file."""
        if self._next >= len(self.lines):
            raise LLMBackendError(
                f"replay file {self.path} has {len(self.lines)} line(s); turn {self._next + 1} needs one more"
            )
        line = self.lines[self._next]
        self._next += 1
        return Completion(text=line, latency_s=0.0)
