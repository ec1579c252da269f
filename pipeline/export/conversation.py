"""One recorded episode as the chat conversation an LLM agent sees.

The messages are those `PromptTemplate.chat` renders for the LLM agents: the template's preamble
as the system message, every agent line (and the explanation) as an assistant message, the other
turns as user messages written as the recording's protocol writes them, consecutive ones merged.
The turn texts are exactly as recorded, unless a `Rewording` re-words the feedback of an
extended-protocol episode for training (`pipeline.export.wording`), which may also give it reading
drills (`pipeline.export.drills`). An agent line the loop rejected
(answered by its `system` turn) carries `"weight": 0`, as in OpenAI's fine-tuning format: it stays
in the conversation, and a fine-tune learns the correction that follows it, not the mistake.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pipeline.agent.prompt import PromptTemplate
from pipeline.agent.rules import ASSISTANT_SPEAKERS, ChatRules, chat_turns
from pipeline.agent.transcript import Transcript
from pipeline.export.drills import Drill, Message, reading_drills
from pipeline.export.wording import Rewording, Surface
from pipeline.record import topics as s
from pipeline.record.reader import EpisodeRecord, read_episode

DEFAULT_PROTOCOL = "extended"  # recordings made before the paper protocol existed


class IncompleteEpisode(ValueError):
    """An episode file of ours whose episode did not complete (cut short, crashed, or failed before
    its scene): no conversation to learn from, skipped and counted by `matcha export`."""

    def __init__(self, path: Path) -> None:
        super().__init__(f"{path}: the episode is incomplete (no complete outcome record)")
        self.path = Path(path)


@dataclass(frozen=True)
class Conversation:
    """One episode's identity and outcome, and its chat messages."""

    episode_id: str
    setting: str
    agent: str
    protocol: str
    sound_mode: str
    objects: int  # objects in the scene
    seed: int
    success: bool
    messages: tuple[Message, ...]
    surfaces: tuple[Surface, ...] = ()  # the feedback's surface forms, where it was re-worded
    drills: tuple[Drill, ...] = ()  # its reading drills (`pipeline.export.drills`), for training only

    @property
    def reworded(self) -> bool:
        return bool(self.surfaces)

    @property
    def assistant_turns(self) -> int:
        return sum(message["role"] == "assistant" for message in self.messages)

    @property
    def rejected_turns(self) -> int:
        return sum(message.get("weight") == 0 for message in self.messages)


def transcript_of(record: EpisodeRecord) -> Transcript:
    """The recorded turns as a transcript (instruction and names from the scene metadata)."""
    episode = record.episode
    return Transcript(instruction=episode.instruction if episode else "", names=(), turns=record.turns)


def read_conversation(
    path: Path,
    template: PromptTemplate,
    chat_rules: Callable[[str], ChatRules],
    rewording: Rewording | None = None,
) -> Conversation:
    """The conversation of one complete episode file (`chat_rules`: a protocol name's conversation
    rules; `rewording`: how its feedback is re-worded, None: as recorded); an incomplete or foreign
    file is an error."""
    return conversation_of(read_episode(path, topics=(s.TOPIC_CHAT,)), template, chat_rules, rewording)


def conversation_of(
    record: EpisodeRecord,
    template: PromptTemplate,
    chat_rules: Callable[[str], ChatRules],
    rewording: Rewording | None = None,
) -> Conversation:
    """The conversation of a read episode file (its chat topic read), its feedback re-worded by
    `rewording` where that chooses the episode, with the reading drills it asks for: an
    IncompleteEpisode when the episode did not complete (`EpisodeRecord.complete`), a ValueError
    when it is no episode file."""
    path = record.path
    episode, outcome = record.episode, record.outcome
    scene = record.metadata.get(s.META_SCENE, {})
    if episode is None and outcome is None:
        raise ValueError(f"{path}: no '{s.META_EPISODE}' metadata record (not an episode file?)")
    if episode is None or outcome is None or not record.complete:
        raise IncompleteEpisode(path)
    protocol = episode.protocol or DEFAULT_PROTOCOL
    rules = chat_rules(protocol)
    recorded = transcript_of(record)
    transcript, surfaces, drills = recorded, (), ()
    if rewording is not None:
        transcript, surfaces = rewording.transcript(protocol, episode.setting, episode.seed, recorded)
        drills = reading_drills(
            rewording,
            protocol,
            episode.setting,
            episode.seed,
            recorded,
            lambda reworded: conversation_messages(template, rules, reworded),
        )
    return Conversation(
        episode_id=episode.episode_id,
        setting=episode.setting,
        agent=episode.agent,
        protocol=protocol,
        sound_mode=episode.sound_mode,
        objects=len(json.loads(scene.get("names", "[]"))),
        seed=episode.seed,
        success=outcome.success,
        messages=tuple(conversation_messages(template, rules, transcript)),
        surfaces=surfaces,
        drills=drills,
    )


def rejected_lines(transcript: Transcript) -> list[bool]:
    """For every assistant turn in order, whether the loop rejected it (its reply is a `system` turn)."""
    turns = transcript.turns
    return [
        index + 1 < len(turns) and turns[index + 1].speaker == "system"
        for index, turn in enumerate(turns)
        if turn.speaker in ASSISTANT_SPEAKERS
    ]


def conversation_messages(
    template: PromptTemplate, rules: ChatRules, transcript: Transcript
) -> list[Message]:
    """The chat messages of a transcript, its rejected lines with `"weight": 0` (the template's
    examples come first, so the transcript's assistant lines are the last ones)."""
    messages: list[Message] = list(template.chat(chat_turns(rules, transcript)))
    rejected = rejected_lines(transcript)
    assistant = [i for i, message in enumerate(messages) if message["role"] == "assistant"]
    for index, is_rejected in zip(assistant[len(assistant) - len(rejected) :], rejected, strict=True):
        if is_rejected:
            messages[index] = {**messages[index], "weight": 0}
    return messages
