"""The growing conversation of one episode, as the agent sees it."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from pipeline.agent.grammar import Command
from pipeline.types import Speaker, Turn

# Each speaker's prefix where turns are shown to people (the extended protocol writes its prompt so).
SPEAKER_PREFIX: dict[str, str] = {
    "human": "Human:",
    "ai": "AI:",
    "feedback": "Feedback:",
    "system": "Feedback:",  # the loop's messages (e.g. an invalid command) read as feedback
    "explanation": "AI:",
}

_INSTRUCTION = re.compile(r"pick up the (?P<material>\w+) (?P<shape>\w+)")


def instructed_material(instruction: str) -> str:
    """The material asked for by an instruction of the form 'pick up the <material> block'."""
    match = _INSTRUCTION.search(instruction.lower())
    if match is None:
        raise ValueError(f"instruction {instruction!r} is not of the form 'pick up the <material> block'")
    return match["material"]


@dataclass(frozen=True)
class Observation:
    """One executed command and the feedback sentence it produced."""

    command: Command
    feedback: str


@dataclass
class Transcript:
    """Every turn of one episode so far, plus the executed commands with their feedback."""

    instruction: str
    names: tuple[str, ...]
    turns: list[Turn] = field(default_factory=list)
    observations: list[Observation] = field(default_factory=list)

    @property
    def target_material(self) -> str:
        return instructed_material(self.instruction)

    def add(self, round_: int, speaker: Speaker, text: str, sim_time: float) -> Turn:
        """Append a turn and return it (the caller emits it to the observer)."""
        turn = Turn(round=round_, speaker=speaker, text=text, sim_time=sim_time)
        self.turns.append(turn)
        return turn
