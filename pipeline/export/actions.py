"""The actions of one recorded episode: each executed skill with the agent's line, the reply, the
readings, the wrist wrench, the camera frame and the impact audio, read from its MCAP file.

The recorder writes one episode's events in the order they happen (the agent's line, then the
skill's messages, then the reply), so the file's own order says which messages belong to which
round; times cannot (a skill that fails before it moves takes no simulation time, and the impact
audio is stamped before the readings that close the skill).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import SeekingReader

from pipeline.perception.wrench import peak_wrench
from pipeline.record import topics as t
from pipeline.record.foxglove import turn_from_log
from pipeline.record.metadata import start_time_ns
from pipeline.record.reader import EpisodeRecord, MessageDecoders
from pipeline.types import Turn

AGENT_SPEAKER = "ai"


@dataclass(frozen=True)
class RecordedAction:
    """One executed skill of a recording, with what the agent said before it and heard after it."""

    round: int
    line: str  # the agent's line of that round
    reply: str  # the turn that answered it (the note and the feedback sentence)
    skill: str
    object_id: str
    motion_ok: bool
    failure: str | None
    in_container: bool | None  # pick_up only
    t_start: float
    t_end: float
    readings: dict[str, float]
    wrench: np.ndarray | None  # the wrist wrench at the skill's largest force (6,), if any samples
    frame: np.ndarray | None  # the last camera frame of the skill (H, W, 3) uint8
    audio: np.ndarray | None  # the impact audio as recorded: 16-bit PCM samples
    audio_rate: int | None


@dataclass(frozen=True)
class RecordedMedia:
    """The camera frame the scene was described from, and every action of the episode in order."""

    scene_frame: np.ndarray | None
    actions: tuple[RecordedAction, ...]


def _is_media(topic: str) -> bool:
    return topic.startswith((t.TOPIC_READINGS_PREFIX, t.TOPIC_CAMERA_PREFIX)) or topic in (
        t.TOPIC_CHAT,
        t.TOPIC_AUDIO,
        t.TOPIC_WRENCH,
    )


class _Round:
    """The skill messages collected since the agent's last line."""

    def __init__(self, line: Turn | None) -> None:
        self.line = line
        self.readings: Any = None
        self.frame: np.ndarray | None = None
        self.audio: Any = None
        self.wrenches: list[tuple[float, ...]] = []

    def action(self, reply: Turn) -> RecordedAction | None:
        """The action of this round, answered by `reply` (None when no skill ran)."""
        if self.readings is None or self.line is None:
            return None
        readings = self.readings
        audio = None if self.audio is None else np.frombuffer(self.audio.data, dtype="<i2").copy()
        return RecordedAction(
            round=self.line.round,
            line=self.line.text,
            reply=reply.text,
            skill=readings.skill,
            object_id=readings.object_id,
            motion_ok=bool(readings.motion_ok),
            failure=readings.failure or None,
            in_container=None if readings.in_container < 0 else bool(readings.in_container),
            t_start=float(readings.t_start),
            t_end=float(readings.t_end),
            readings=dict(zip(readings.name, map(float, readings.value), strict=True)),
            wrench=peak_wrench(np.array(self.wrenches, dtype=np.float64)),
            frame=self.frame,
            audio=audio,
            audio_rate=None if self.audio is None else int(self.audio.sample_rate),
        )


def _frame(image: Any) -> np.ndarray:
    """A decoded foxglove.RawImage (rgb8) as an (H, W, 3) array."""
    if image.encoding != "rgb8":
        raise ValueError(f"camera frame in encoding {image.encoding!r}; expected rgb8")
    rows = np.frombuffer(image.data, dtype=np.uint8).reshape(image.height, image.step)
    return rows[:, : image.width * 3].reshape(image.height, image.width, 3).copy()


def _wrench(message: Any) -> tuple[float, ...]:
    force, torque = message.wrench.force, message.wrench.torque
    return (force.x, force.y, force.z, torque.x, torque.y, torque.z)


def read_media(record: EpisodeRecord) -> RecordedMedia:
    """The scene frame and the actions of the finished, checked recording `record` (`read_episode`
    checked its checksums); a file that does not hold them as the recorder writes them is a
    ValueError naming it."""
    path = Path(record.path)
    start = start_time_ns(record.metadata)
    with path.open("rb") as stream:
        reader = SeekingReader(stream, decoder_factories=())
        summary = reader.get_summary()
        if summary is None:
            raise ValueError(f"{path}: no summary section (the recording was not finished)")
        topics = sorted({c.topic for c in summary.channels.values() if _is_media(c.topic)})
        decoders = MessageDecoders()
        scene_frame: np.ndarray | None = None
        said = False  # a chat turn was read: frames from here on belong to skills
        current = _Round(None)
        actions: list[RecordedAction] = []
        try:
            for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=False):
                decoded = decoders.decode(schema, channel, message.data)
                topic = channel.topic
                if topic == t.TOPIC_CHAT:
                    turn = turn_from_log(decoded, message.log_time - start)
                    action = current.action(turn)
                    if action is not None:
                        actions.append(action)
                    current = _Round(turn if turn.speaker == AGENT_SPEAKER else None)
                    said = True
                elif topic.startswith(t.TOPIC_READINGS_PREFIX):
                    current.readings = decoded
                elif topic.startswith(t.TOPIC_CAMERA_PREFIX):
                    if said:
                        current.frame = _frame(decoded)
                    else:
                        scene_frame = _frame(decoded)
                elif topic == t.TOPIC_AUDIO:
                    current.audio = decoded
                else:
                    current.wrenches.append(_wrench(decoded))
        except (AttributeError, KeyError, TypeError, ValueError) as error:
            raise ValueError(f"{path}: cannot read its actions ({type(error).__name__}: {error})") from None
    return RecordedMedia(scene_frame, tuple(actions))
