"""What a protocol tells the chat loop and the LLM agents (the protocols in `pipeline.protocols`
implement these): how each turn is written, what an agent's line leads to, how long an answer may
be and when the conversation gives up."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from pipeline.agent.grammar import Command
from pipeline.agent.transcript import Transcript
from pipeline.types import Protocol as ProtocolName
from pipeline.types import Turn


@dataclass(frozen=True)
class ChatLimits:
    """When an episode gives up: after `max_rounds` agent turns or `max_invalid` rejected commands."""

    max_rounds: int
    max_invalid: int


@dataclass(frozen=True)
class Resolution:
    """What one agent line leads to."""

    command: Command | None  # what is executed; None: nothing, `reply` (if any) is said instead
    invalid: bool  # the line counts as an invalid command
    reply: str | None = None  # the loop's rejection, said instead of executing (None: nothing is said)
    note: str | None = None  # said before the feedback of the executed command
    forced: bool = False  # the paper's forced pick_up after too many invalid lines

    @property
    def command_line(self) -> bool:
        """The line was read as a command (executed, substituted or rejected), not passed over as
        text without one (the paper's line without ` robot.`)."""
        return self.command is not None or self.invalid


class CommandRules(Protocol):
    """Turns each agent line of one episode into a Resolution (one instance per episode)."""

    def resolve(self, line: str, names: Sequence[str], invalid_so_far: int) -> Resolution: ...


@dataclass(frozen=True)
class Decoding:
    """How an LLM answers one turn."""

    max_tokens: int
    temperature: float


class ChatRules(Protocol):
    """One protocol's conversation: lines, command handling, decoding and limits."""

    name: ProtocolName
    limits: ChatLimits

    def scene_text(self, instruction: str, names: Sequence[str]) -> str:
        """The text of the human's first turn."""
        ...

    def commands(self, seed: int) -> CommandRules:
        """The command handling of one episode (seeded: a random substitute is the episode's)."""
        ...

    def closing_question(self, picked: str | None) -> str | None:
        """What the human asks once the episode is over (None: nothing, the agent just continues)."""
        ...

    def answer_line(self, completion: str) -> str:
        """The line an LLM's completion text gives (the loop reads nothing else of it)."""
        ...

    def decoding(self, transcript: Transcript, explaining: bool) -> Decoding:
        """Token limit and temperature of the next answer."""
        ...

    def turn_line(self, turn: Turn) -> str:
        """One turn as a line of text with its speaker's prefix (transcripts shown to people, chat
        messages)."""
        ...

    def completion_prompt(self, template_text: str, transcript: Transcript) -> str:
        """The completion-style prompt for the next answer: the prompt template, then the episode."""
        ...


ASSISTANT_SPEAKERS = ("ai", "explanation")


def chat_turns(rules: ChatRules, transcript: Transcript) -> list[tuple[str, str]]:
    """The episode's turns as (role, content) chat messages: the agent's lines (as said) are the
    assistant's, every other turn is the user's, written as `rules` write it."""
    return [
        ("assistant", turn.text.strip())
        if turn.speaker in ASSISTANT_SPEAKERS
        else ("user", rules.turn_line(turn))
        for turn in transcript.turns
    ]
