"""Reading drills: more readings of re-worded feedback for the fine-tune, for part of an episode's tokens.

Each of an extended-protocol episode's `Rewording.drills` drills is the episode once more with every
feedback sentence drawn anew from the surface forms (a seeded draw of its own), cut after one of its
assistant lines that answer a reading in words (drawn too): the conversation up to a sentence and
the line that restates it and acts. A weight in grams is no cut: every form keeps its digits. Every
line after a reading carries a loss; the opening line, which follows the scene alone, gets
`"weight": 0` as a rejected line does: scored twice, the extended protocol's first choice
outweighed the paper protocol's (a ceramic target touched first under the paper rules, where a
touch cannot tell it). Nothing after the cut (the rest of the episode, the explanation) is
repeated, so a drill costs about half an episode's tokens. Drills go to the training split only
(`matcha export --drills`), never to validation.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from pipeline.agent.planners.gist import evidence_gist
from pipeline.agent.rules import ASSISTANT_SPEAKERS
from pipeline.agent.transcript import Transcript
from pipeline.export.wording import REWORDED_PROTOCOLS, Rewording, Surface

Message = dict[str, str | int]


@dataclass(frozen=True)
class Drill:
    """One reading drill: its messages, and the surface forms of the feedback they hold."""

    index: int  # 1, 2, ...: the episode's k-th drill
    messages: tuple[Message, ...]
    surfaces: tuple[Surface, ...]


def read_in_words(transcript: Transcript) -> list[bool]:
    """For every assistant turn in order, whether it answers a reading in words: a feedback sentence
    with a gist (`pipeline.agent.planners.gist`) but no digits. A weight in grams is read by its
    digits, which every form keeps; a failed skill, the container or a rejection says no gist."""
    turns = transcript.turns
    return [
        index > 0
        and turns[index - 1].speaker == "feedback"
        and bool(gist := evidence_gist(turns[index - 1].text))
        and not any(character.isdigit() for character in gist)
        for index, turn in enumerate(turns)
        if turn.speaker in ASSISTANT_SPEAKERS
    ]


def drill_cuts(messages: Sequence[Message], in_words: Sequence[bool]) -> list[int]:
    """The assistant messages a drill may end on: those that answer a reading in words (`in_words`,
    one per assistant turn of the transcript, the last assistant messages), not a rejected line."""
    assistant = [i for i, message in enumerate(messages) if message["role"] == "assistant"]
    answered = zip(assistant[len(assistant) - len(in_words) :], in_words, strict=True)
    return [i for i, reads in answered if reads and messages[i].get("weight") != 0]


def unscored_opening(messages: Sequence[Message]) -> tuple[Message, ...]:
    """`messages` with the first assistant line, the one before any reading, given `"weight": 0`:
    it is learnt from the episode itself, so a drill does not count the extended protocol's first
    choice twice (where it would outweigh the paper protocol's)."""
    first = min(i for i, message in enumerate(messages) if message["role"] == "assistant")
    return tuple({**message, "weight": 0} if i == first else message for i, message in enumerate(messages))


def kept_surfaces(surfaces: Sequence[Surface], messages: Sequence[Message]) -> tuple[Surface, ...]:
    """The leading `surfaces` (feedback in order) whose sentences the user messages of `messages` hold."""
    text = "\n".join(str(m["content"]) for m in messages if m["role"] == "user")
    kept, start = [], 0
    for surface in surfaces:
        found = text.find(surface.text, start)
        if found < 0:
            break
        kept.append(surface)
        start = found + len(surface.text)
    return tuple(kept)


def reading_drills(
    rewording: Rewording,
    protocol: str,
    setting: str,
    episode_seed: int,
    transcript: Transcript,
    to_messages: Callable[[Transcript], list[Message]],
) -> tuple[Drill, ...]:
    """The reading drills of one episode (none for a protocol whose wording is kept, or an episode
    with no line after a reading); `to_messages` makes a transcript's chat messages."""
    if protocol not in REWORDED_PROTOCOLS:
        return ()
    drills = []
    for index in range(1, rewording.drills + 1):
        rng = rewording.rng(setting, episode_seed, drill=index)
        reworded, surfaces = rewording.reworded(transcript, rng)
        messages = to_messages(reworded)
        cuts = drill_cuts(messages, read_in_words(transcript))
        if not cuts:
            continue
        kept = unscored_opening(messages[: cuts[int(rng.integers(len(cuts)))] + 1])
        drills.append(Drill(index, kept, kept_surfaces(surfaces, kept)))
    return tuple(drills)
