"""The `extended` protocol: the project's extension of the paper's conditions.

Sentences say what the readings measure (`pipeline.perception.measured`), the prompt is the
project's (`protocols.extended.prompt`), a line that is not exactly one executable command is
rejected with a message saying why (`pipeline.agent.commands.StrictCommands`), and every episode
ends with the human asking for a one-sentence explanation.
"""

from __future__ import annotations

from collections.abc import Sequence

from pipeline.agent.commands import StrictCommands
from pipeline.agent.observers import speaker_line
from pipeline.agent.rules import ChatLimits, Decoding
from pipeline.agent.transcript import SPEAKER_PREFIX, Transcript
from pipeline.params import ExtendedProtocolParams
from pipeline.types import Protocol, Turn


class ExtendedChat:
    """Turns as `Human:` / `AI:` / `Feedback:` lines, strict commands, the limits of params.yaml."""

    name = Protocol.EXTENDED

    def __init__(self, params: ExtendedProtocolParams) -> None:
        self.params = params
        self.limits = ChatLimits(params.max_rounds, params.max_invalid)

    def scene_text(self, instruction: str, names: Sequence[str]) -> str:
        return f'"{instruction}" in the scene contains [{", ".join(names)}]'

    def commands(self, seed: int) -> StrictCommands:
        return StrictCommands()

    def closing_question(self, picked: str | None) -> str | None:
        if picked is None:
            return "You did not pick up any object. Explain in one sentence what you found out."
        return f"Explain in one sentence why you picked up the {picked}."

    def answer_line(self, completion: str) -> str:
        lines = completion.strip().splitlines()
        return lines[0].strip() if lines else ""

    def decoding(self, transcript: Transcript, explaining: bool) -> Decoding:
        tokens = self.params.explain_max_tokens if explaining else self.params.max_tokens
        return Decoding(tokens, self.params.temperature)

    def turn_line(self, turn: Turn) -> str:
        return speaker_line(turn)

    def completion_prompt(self, template_text: str, transcript: Transcript) -> str:
        lines = [self.turn_line(turn) for turn in transcript.turns]
        return template_text.rstrip() + "\n\n" + "\n".join([*lines, SPEAKER_PREFIX["ai"]])
