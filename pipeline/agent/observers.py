"""Small episode observers: one that does nothing, one that prints the chat, one that fans out, and
one that keeps every event (`EpisodeEvents`), to send them again later (`replay`): a recorder can
then be fed, and timed, apart from the episode that produced the events."""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable
from typing import Any, TextIO

from pipeline.agent.transcript import SPEAKER_PREFIX
from pipeline.printable import printable
from pipeline.types import (
    EpisodeMetadata,
    EpisodeObserver,
    EpisodeOutcome,
    Feedback,
    LLMCall,
    Scene,
    Skill,
    SkillResult,
    Turn,
)

Event = tuple[str, tuple[Any, ...]]  # (EpisodeObserver method, its arguments)


class NullObserver:
    """Ignores every event."""

    def on_scene(self, scene: Scene, metadata: EpisodeMetadata) -> None: ...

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

    def on_scene(self, scene: Scene, metadata: EpisodeMetadata) -> None:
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


class EpisodeEvents:
    """An observer that keeps every event it is sent, in order, and reads them back."""

    def __init__(self, events: tuple[Event, ...] = ()) -> None:
        self.events: list[Event] = list(events)

    def on_scene(self, scene: Scene, metadata: EpisodeMetadata) -> None:
        self.events.append(("on_scene", (scene, metadata)))

    def on_turn(self, turn: Turn) -> None:
        self.events.append(("on_turn", (turn,)))

    def on_llm_call(self, call: LLMCall) -> None:
        self.events.append(("on_llm_call", (call,)))

    def on_skill(self, result: SkillResult, feedback: Feedback) -> None:
        self.events.append(("on_skill", (result, feedback)))

    def on_end(self, outcome: EpisodeOutcome) -> None:
        self.events.append(("on_end", (outcome,)))

    def _arguments(self, name: str) -> list[tuple[Any, ...]]:
        return [arguments for event, arguments in self.events if event == name]

    @property
    def scene(self) -> Scene:
        return self._arguments("on_scene")[0][0]

    @property
    def metadata(self) -> EpisodeMetadata:
        return self._arguments("on_scene")[0][1]

    @property
    def turns(self) -> list[Turn]:
        return [arguments[0] for arguments in self._arguments("on_turn")]

    @property
    def llm_calls(self) -> list[LLMCall]:
        return [arguments[0] for arguments in self._arguments("on_llm_call")]

    @property
    def skills(self) -> list[tuple[SkillResult, Feedback]]:
        return [(result, feedback) for result, feedback in self._arguments("on_skill")]

    @property
    def outcome(self) -> EpisodeOutcome:
        return self._arguments("on_end")[0][0]

    def skill(self, skill: Skill) -> tuple[SkillResult, Feedback]:
        """The first execution of `skill`."""
        return next((result, feedback) for result, feedback in self.skills if result.skill == skill)

    def relabelled(self, **metadata: Any) -> EpisodeEvents:
        """The same events with fields of the metadata replaced (e.g. another episode id)."""
        return EpisodeEvents(
            tuple(
                (name, (arguments[0], dataclasses.replace(arguments[1], **metadata)))
                if name == "on_scene"
                else (name, arguments)
                for name, arguments in self.events
            )
        )

    def replay(
        self, observer: EpisodeObserver, *, outcome: dict[str, Any] | None = None, skills: int | None = None
    ) -> None:
        """Send the events to `observer`; `outcome` changes fields of the outcome; `skills` stops
        after that many skills (no on_end: as if the episode had been cut there)."""
        done = 0
        for name, arguments in self.events:
            if name == "on_end" and outcome:
                arguments = (dataclasses.replace(arguments[0], **outcome),)
            getattr(observer, name)(*arguments)
            done += name == "on_skill"
            if skills is not None and done == skills:
                return
