"""The `extended` protocol: the project's extension of the paper's conditions.

Sentences say what the readings measure (`pipeline.perception.measured`), the prompt is the
project's (`protocols.extended.prompt`), a line that is not exactly one executable command is
rejected with a message saying why (`pipeline.agent.commands.StrictCommands`), and every episode
ends with the human asking for a one-sentence explanation.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import product

from pipeline.agent.commands import StrictCommands
from pipeline.agent.observers import speaker_line
from pipeline.agent.planners.outcomes import vocabulary_sentences
from pipeline.agent.rules import ChatLimits, Decoding
from pipeline.agent.transcript import SPEAKER_PREFIX, Transcript
from pipeline.params import ExtendedProtocolParams
from pipeline.perception.measured import failure_sentence, pick_sentence
from pipeline.types import EXPLORING_SKILLS, FailureKind, Protocol, Skill, Turn

# (skill, description mode) of every sentence form the extended protocol's sentence model writes
SENTENCE_FORMS = (
    ("knock_on", "distinct"),
    ("knock_on", "indistinct"),
    ("touch", None),
    ("weigh", "adjective"),
    ("weigh", "numeric"),
)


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


def extended_sentences() -> list[str]:
    """Every sentence the extended protocol can say, in a fixed order: each skill's sentence forms in
    every mode (numbers as the planners enumerate them: every gram, one pair of percentages), then
    what it answers every kind of failure and pick."""
    said = [sentence for skill, mode in SENTENCE_FORMS for sentence in vocabulary_sentences(skill, mode)]
    skills = [*EXPLORING_SKILLS, Skill.PICK_UP]
    said += [failure_sentence(skill, kind) for skill, kind in product(skills, FailureKind)]
    said += [pick_sentence(inside) for inside in (True, False)]
    return list(dict.fromkeys(said))
