"""One recorded episode as the chat conversation an LLM agent sees, and back to transcript lines.

The messages are those `PromptTemplate.chat` renders for the LLM agents: the template's preamble
as the system message, every `AI:` line (and the explanation) as an assistant message, human and
feedback lines as user messages, consecutive ones merged. The turn texts are exactly as recorded.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from pipeline.agent.prompt import PromptTemplate
from pipeline.agent.transcript import LINE_PREFIX, Transcript
from pipeline.record import topics as s
from pipeline.record.reader import EpisodeRecord, read_episode

Message = dict[str, str]
DEFAULT_PROTOCOL = "extended"  # recordings made before the paper protocol existed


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

    @property
    def assistant_turns(self) -> int:
        return sum(message["role"] == "assistant" for message in self.messages)


def transcript_of(record: EpisodeRecord) -> Transcript:
    """The recorded turns as a transcript (instruction and names from the scene metadata)."""
    episode = record.metadata.get(s.META_EPISODE, {})
    return Transcript(instruction=episode.get("instruction", ""), names=(), turns=record.turns)


def read_conversation(path: Path, template: PromptTemplate) -> Conversation:
    """The conversation of one complete episode file; an incomplete or foreign file is an error."""
    record = read_episode(path, topics=(s.TOPIC_CHAT,))
    episode = record.metadata.get(s.META_EPISODE)
    scene = record.metadata.get(s.META_SCENE, {})
    outcome = record.outcome
    if episode is None:
        raise ValueError(f"{path}: no '{s.META_EPISODE}' metadata record (not an episode file?)")
    if record.truncated or outcome is None or outcome.get("complete") != "true":
        raise ValueError(f"{path}: the episode is incomplete (no complete outcome record)")
    return Conversation(
        episode_id=episode["episode_id"],
        setting=episode["setting"],
        agent=episode["agent"],
        protocol=episode.get("protocol", DEFAULT_PROTOCOL),
        sound_mode=episode["sound_mode"],
        objects=len(json.loads(scene.get("names", "[]"))),
        seed=int(episode["seed"]),
        success=outcome.get("success") == "true",
        messages=tuple(template.chat(transcript_of(record))),
    )


def conversation_lines(messages: list[Message] | tuple[Message, ...]) -> list[str]:
    """The transcript lines (`Human: ...`, `AI: ...`, `Feedback: ...`) the messages were made from.

    The inverse of the chat rendering for the conversation part (the system message is dropped):
    user messages split back into their lines, assistant messages get their `AI:` prefix again
    (a `done()` line stays as it was written).
    """
    lines: list[str] = []
    for message in messages:
        if message["role"] == "system":
            continue
        for line in message["content"].split("\n"):
            if message["role"] == "assistant" and line != "done()":
                lines.append(f"{LINE_PREFIX['ai']} {line}".rstrip())
            else:
                lines.append(line)
    return lines
