"""Reading episode MCAP files back: metadata, attachments, chat, LLM calls, decoded messages.

Message times come back as simulation time (ns): the file's log times minus its
`start_time_ns` (pipeline.record.writer explains the clocks). A finished file has its checksums
checked (`pipeline.record.checksums`), then is read through its summary and indexes (only the
chunks of the wanted topics are decompressed). A file cut short (a killed writer) has no summary:
it is read front to back with mcap's stream reader up to the last complete record, every chunk
checked against its CRC, and `EpisodeRecord.truncated` says so. A damaged file (a checksum that
does not match) is a `DamagedRecording`, any other file that cannot be read a ValueError, both
naming the file.
"""

from __future__ import annotations

import json
import os
import struct
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

from pipeline.files import open_regular
from pipeline.record import topics as t
from pipeline.record.checksums import CHUNK_ERRORS, MAGIC, DamagedRecording, check_finished, is_finished
from pipeline.record.foxglove import turn_from_log
from pipeline.record.metadata import parse_episode, parse_outcome, start_time_ns
from pipeline.record.records import MAX_RECORD_BYTES, UnreadableRecord, iter_records
from pipeline.types import EpisodeMetadata, EpisodeOutcome, Turn

# errors mcap raises at a cut: EndOfFile mid-record, struct.error in a partial footer
_TRUNCATION_ERRORS = (McapError, struct.error, EOFError)
# what decoding records whose checksums passed can still raise (a file written by something else)
_DECODING_ERRORS = (McapError, struct.error, EOFError, UnicodeDecodeError, DecodeError, KeyError, ValueError)
SUMMARY_TOPICS = (t.TOPIC_CHAT, t.TOPIC_LLM, t.TOPIC_RECORDING)


@dataclass
class EpisodeRecord:
    """What an episode file holds, decoded for the topics that were asked for."""

    path: Path
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)  # topic → (sim ns, decoded)
    message_counts: Counter[str] = field(default_factory=Counter)
    sim_end_ns: int = 0  # simulation time of the last message in the file
    truncated: bool = False

    @property
    def turns(self) -> list[Turn]:
        """The chat transcript from /chat."""
        return [turn_from_log(log, sim_ns) for sim_ns, log in self.messages.get(t.TOPIC_CHAT, [])]

    @property
    def knock_recordings(self) -> list[tuple[int, Any]]:
        """(simulation ns, decoded matcha_msgs/msg/KnockRecording) of every knock, from /audio/recording."""
        return list(self.messages.get(t.TOPIC_RECORDING, []))

    @property
    def llm_calls(self) -> list[dict[str, Any]]:
        return [call for _, call in self.messages.get(t.TOPIC_LLM, [])]

    @property
    def episode(self) -> EpisodeMetadata | None:
        """Who ran the episode, under what (None: the file has no episode record)."""
        record = self.metadata.get(t.META_EPISODE)
        if record is None:
            return None
        prompt = self.attachments.get(t.ATTACHMENT_PROMPT, b"").decode("utf-8", errors="replace")
        return _parsed(self.path, parse_episode, record, prompt)

    @property
    def outcome(self) -> EpisodeOutcome | None:
        """How the episode ended (None: the file ends before its outcome record)."""
        record = self.metadata.get(t.META_OUTCOME)
        return None if record is None else _parsed(self.path, parse_outcome, record)

    @property
    def complete(self) -> bool:
        """Whether the file holds a finished episode: read to its end (a file cut anywhere, even in
        its summary, is not) and with an outcome that says the episode completed. The one definition
        of complete that `generate`, `index` and `export` share."""
        outcome = self.outcome
        return not self.truncated and outcome is not None and outcome.complete

    @property
    def start_time_ns(self) -> int:
        """The wall clock (ns since 1970) at simulation time 0: log time = this + simulation time."""
        return start_time_ns(self.metadata)

    def _to_simulation_time(self, end_log_time_ns: int) -> None:
        """Turn the log times read so far into simulation times."""
        start = self.start_time_ns
        self.sim_end_ns = max(end_log_time_ns - start, 0) if end_log_time_ns else 0
        for topic, messages in self.messages.items():
            self.messages[topic] = sorted(((log_ns - start, m) for log_ns, m in messages), key=_first)


def _first(entry: tuple[int, Any]) -> int:
    return entry[0]


def _parsed(path: Path, parse: Callable[..., Any], *arguments: Any) -> Any:
    """`parse(*arguments)`; a record it cannot read is a ValueError naming the file."""
    try:
        return parse(*arguments)
    except (ValueError, TypeError, AttributeError) as error:
        raise ValueError(f"{path}: an unreadable metadata record: {error}") from error


class MessageDecoders:
    """Decodes ROS 2 (cdr), protobuf and JSON messages from the schemas stored in the file."""

    def __init__(self) -> None:
        self._ros2 = Ros2DecoderFactory()
        self._cache: dict[tuple[int, int], Callable[[bytes], Any]] = {}

    def decode(self, schema: Schema | None, channel: Channel, data: bytes) -> Any:
        key = (channel.id, schema.id if schema else 0)
        decoder = self._cache.get(key)
        if decoder is None:
            decoder = self._decoder(schema, channel)
            self._cache[key] = decoder
        return decoder(data)

    def _decoder(self, schema: Schema | None, channel: Channel) -> Callable[[bytes], Any]:
        if channel.message_encoding == "json":
            return json.loads
        if channel.message_encoding == "protobuf" and schema is not None:
            return _protobuf_class(schema).FromString
        if channel.message_encoding == "cdr" and schema is not None:
            decoder = self._ros2.decoder_for("cdr", schema)
            if decoder is not None:
                return decoder
        raise ValueError(
            f"channel {channel.topic}: no decoder for encoding {channel.message_encoding!r}"
            f" with schema {schema.name if schema else None!r}"
        )


def _protobuf_class(schema: Schema) -> type:
    files = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def open_episode_file(path: Path) -> BinaryIO:
    """`path` opened for reading: a missing file is a FileNotFoundError naming it, a folder, a FIFO
    or a device a `NotARegularFile` saying which (`pipeline.files.open_regular`: never waited on)."""
    try:
        return open_regular(path)
    except FileNotFoundError:
        raise FileNotFoundError(f"episode file {path} not found") from None
    except OSError as error:
        raise ValueError(f"episode file {path} cannot be read ({error.strerror})") from None


def read_episode(
    path: Path | str, topics: Iterable[str] | None = SUMMARY_TOPICS, *, check: bool = True
) -> EpisodeRecord:
    """Metadata, attachments and decoded messages of `topics` (None: every topic).

    A missing file is a FileNotFoundError, a file that is not MCAP a ValueError (a folder, a FIFO
    or a device a `NotARegularFile`, never read), a damaged one a DamagedRecording; all name it.
    `check=False` skips the checksums of a finished file (to learn what a damaged file claims to be).
    """
    path = Path(path)
    wanted = None if topics is None else set(topics)
    with open_episode_file(path) as stream:
        size = os.fstat(stream.fileno()).st_size
        if stream.read(len(MAGIC)) != MAGIC:
            what = "it is empty" if size == 0 else "it does not start with the MCAP magic bytes"
            raise ValueError(f"{path} is not an MCAP file ({what})")
        try:
            if is_finished(stream, size):
                if check:
                    check_finished(path, stream, size)
                stream.seek(0)
                try:
                    return _read_indexed(path, stream, wanted)
                except _TRUNCATION_ERRORS:  # e.g. a finished file without a summary
                    pass
            return _read_stream(path, stream, size, wanted, check)
        except DamagedRecording:
            raise
        except _DECODING_ERRORS as error:
            raise ValueError(f"cannot read {path}: {type(error).__name__}: {error}") from None


def _read_indexed(path: Path, stream: Any, wanted: set[str] | None) -> EpisodeRecord:
    reader = SeekingReader(stream, decoder_factories=())
    summary = reader.get_summary()
    if summary is None:
        raise McapError(f"{path} has no summary section")
    _refuse_oversized(summary)
    record = EpisodeRecord(path)
    record.metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    record.attachments = {a.name: bytes(a.data) for a in reader.iter_attachments()}
    end_log_time = 0
    if summary.statistics is not None:
        end_log_time = summary.statistics.message_end_time
        for channel_id, count in summary.statistics.channel_message_counts.items():
            record.message_counts[summary.channels[channel_id].topic] += count
    topics = [c.topic for c in summary.channels.values() if wanted is None or c.topic in wanted]
    decoders = MessageDecoders()
    if topics:
        for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=True):
            _add_message(record, decoders, schema, channel, message)
    record._to_simulation_time(end_log_time)
    return record


def _refuse_oversized(summary: Any) -> None:
    """UnreadableRecord when the summary indexes a record larger than a recording holds (read
    through the indexes, it would be loaded whole)."""
    sizes = [(f"the chunk at byte {c.chunk_start_offset}", max(c.chunk_length, c.uncompressed_size))
             for c in summary.chunk_indexes]  # fmt: skip
    sizes += [(f"the attachment at byte {a.offset}", a.length) for a in summary.attachment_indexes]
    sizes += [(f"the metadata at byte {m.offset}", m.length) for m in summary.metadata_indexes]
    for what, size in sizes:
        if size > MAX_RECORD_BYTES:
            raise UnreadableRecord(f"{what} is indexed as {size} bytes, more than a recording's record")


def _add_message(
    record: EpisodeRecord,
    decoders: MessageDecoders,
    schema: Schema | None,
    channel: Channel,
    message: Message,
) -> None:
    decoded = decoders.decode(schema, channel, message.data)
    record.messages.setdefault(channel.topic, []).append((message.log_time, decoded))


def _read_stream(path: Path, stream: Any, size: int, wanted: set[str] | None, check: bool) -> EpisodeRecord:
    record = EpisodeRecord(path, truncated=True)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders = MessageDecoders()
    end_log_time = 0
    item: Any = None
    try:
        for item in iter_records(stream, size, validate_crcs=check):
            if isinstance(item, Schema):
                schemas[item.id] = item
            elif isinstance(item, Channel):
                channels[item.id] = item
            elif isinstance(item, Message):
                channel = channels[item.channel_id]
                record.message_counts[channel.topic] += 1
                end_log_time = max(end_log_time, item.log_time)
                if wanted is None or channel.topic in wanted:
                    _add_message(record, decoders, schemas.get(channel.schema_id), channel, item)
            elif isinstance(item, Metadata):
                record.metadata[item.name] = dict(item.metadata)
            elif isinstance(item, Attachment):
                record.attachments[item.name] = bytes(item.data)
    except (EndOfFile, struct.error, EOFError):
        pass  # the file ends here; everything before the cut has been read
    except CHUNK_ERRORS as error:
        if check:
            raise DamagedRecording(path, _damage(error, item)) from None
    else:
        record.truncated = False
    record._to_simulation_time(end_log_time)
    return record


def _damage(error: Exception, last_read: Any) -> str:
    """Why reading a file front to back failed, for DamagedRecording."""
    if isinstance(error, UnreadableRecord):
        return str(error)
    if isinstance(last_read, Footer):  # the whole file was read, its footer too
        return "the magic bytes that end it are damaged"
    return f"a record does not match its checksum or cannot be decoded ({type(error).__name__})"
