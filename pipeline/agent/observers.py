"""Small episode observers: one that does nothing, one that prints the chat, one that fans out."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any, TextIO

from pipeline.agent.transcript import SPEAKER_PREFIX
from pipeline.printable import printable
from pipeline.types import EpisodeObserver, EpisodeOutcome, Feedback, LLMCall, Scene, SkillResult, Turn


class NullObserver:
    """Ignores every event."""

    def on_scene(self, scene: Scene, metadata: dict[str, Any]) -> None: ...

    def on_turn(self, turn: Turn) -> None: ...

    def on_llm_call(self, call: LLMCall) -> None: ...

    def on_skill(self, result: SkillResult, feedback: Feedback) -> None: ...

    def on_end(self, outcome: EpisodeOutcome) -> None: ...


def speaker_line(turn: Turn) -> str:
    """A turn with its speaker's prefix (`Human:` / `AI:` / `Feedback:`)."""
    return f"{SPEAKER_PREFIX[turn.speaker]} {turn.text}".rstrip()


class TranscriptPrinter(NullObserver):
    """Prints each chat turn as it happens, as `turn_line` writes it (the protocol's lines), control
    characters written as escapes (an LLM's escape sequences are not obeyed)."""

    def __init__(self, stream: TextIO | None = None, turn_line: Callable[[Turn], str] = speaker_line) -> None:
        self.stream = stream or sys.stdout
        self.turn_line = turn_line

    def on_turn(self, turn: Turn) -> None:
        print(printable(self.turn_line(turn)), file=self.stream, flush=True)


class FanOut:
    """Forwards every event to several observers, in order."""

    def __init__(self, *observers: EpisodeObserver) -> None:
        self.observers = observers

    def on_scene(self, scene: Scene, metadata: dict[str, Any]) -> None:
        for observer in self.observers:
            observer.on_scene(scene, metadata)

    def on_turn(self, turn: Turn) -> None:
        for observer in self.observers:
            observer.on_turn(turn)

    def on_llm_call(self, call: LLMCall) -> None:
        for observer in self.observers:
            observer.on_llm_call(call)

    def on_skill(self, result: SkillResult, feedback: Feedback) -> None:
        for observer in self.observers:
            observer.on_skill(result, feedback)

    def on_end(self, outcome: EpisodeOutcome) -> None:
        for observer in self.observers:
            observer.on_end(outcome)
