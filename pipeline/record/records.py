"""An MCAP file's records front to back, each one read within bounds.

mcap's own `StreamReader` trusts the lengths a file states: a record header claiming 1.9 GB is
read into memory, and a run of zero bytes reads as billions of empty records. `iter_records` reads
a record only once the file is known to hold all of it (a file that ends inside a record is a
file cut short: `EndOfFile`, as from mcap), and refuses, naming the byte, a record of opcode 0
(no MCAP record has it), one longer than `MAX_RECORD_BYTES` and a chunk that would decompress to
more than that. It yields the records inside chunks, as mcap's reader does, and checks the same
checksums when asked: every chunk's, and the data section's at its DataEnd record.
"""

from __future__ import annotations

import contextlib
import io
import struct
import zlib
from collections.abc import Iterator
from typing import BinaryIO

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import CRCValidationError, breakup_chunk

MAGIC = b"\x89MCAP0\r\n"
RECORD_HEADER = struct.Struct("<BQ")  # opcode, record length
# the recorder writes chunks of 512 KiB (plus one message, a camera frame at most) and small
# attachments: a record (or a chunk's content) beyond this is not one of a recording
MAX_RECORD_BYTES = 64 * 2**20
RESERVED_OPCODE = 0x00

# how each record the format defines is read (Message also needs its length)
_RECORD_KINDS: dict[int, type[McapRecord]] = {
    Opcode.ATTACHMENT: Attachment,
    Opcode.ATTACHMENT_INDEX: AttachmentIndex,
    Opcode.CHANNEL: Channel,
    Opcode.CHUNK: Chunk,
    Opcode.CHUNK_INDEX: ChunkIndex,
    Opcode.DATA_END: DataEnd,
    Opcode.FOOTER: Footer,
    Opcode.HEADER: Header,
    Opcode.MESSAGE_INDEX: MessageIndex,
    Opcode.METADATA: Metadata,
    Opcode.METADATA_INDEX: MetadataIndex,
    Opcode.SCHEMA: Schema,
    Opcode.STATISTICS: Statistics,
    Opcode.SUMMARY_OFFSET: SummaryOffset,
}


class UnreadableRecord(McapError):
    """Bytes where a record starts that no recording holds; the message names the byte."""


def _size(count: int) -> str:
    return f"{count / 2**20:.1f} MiB" if count >= 2**20 else f"{count} bytes"


def _parse(opcode: int, body: bytes, offset: int) -> McapRecord | None:
    """The record of `opcode` in `body` (None: an opcode this reader skips, as the format allows)."""
    kind = Message if opcode == Opcode.MESSAGE else _RECORD_KINDS.get(opcode)
    if kind is None:
        return None
    data = ReadDataStream(io.BytesIO(body))
    try:
        return Message.read(data, len(body)) if kind is Message else kind.read(data)
    except (EndOfFile, struct.error) as error:
        raise UnreadableRecord(
            f"the record at byte {offset} ({Opcode(opcode).name}) is shorter than its fields"
        ) from error


def _chunk_records(chunk: Chunk, offset: int, validate_crcs: bool) -> list[McapRecord]:
    """The records inside `chunk`, refused when it would decompress to more than MAX_RECORD_BYTES
    (what it says it holds, or what its zstd frame says)."""
    claimed = chunk.uncompressed_size
    if chunk.compression == "zstd" and chunk.data:
        with contextlib.suppress(zstandard.ZstdError):  # not a zstd frame: decompressing it fails
            claimed = max(claimed, zstandard.frame_content_size(chunk.data))
    if claimed > MAX_RECORD_BYTES:
        raise UnreadableRecord(
            f"the chunk at byte {offset} would decompress to {_size(claimed)}, more than a recording's "
            f"{_size(MAX_RECORD_BYTES)} per record"
        )
    return breakup_chunk(chunk, validate_crc=validate_crcs)


def iter_records(stream: BinaryIO, size: int, validate_crcs: bool = True) -> Iterator[McapRecord]:
    """Every record of the MCAP file open as `stream` (`size` bytes), read from its start.

    Ends after the footer and the magic that closes the file; raises EndOfFile where the file
    ends first, UnreadableRecord at bytes no recording holds, CRCValidationError (when
    `validate_crcs`) where a chunk or the data section does not match its checksum.
    """
    stream.seek(0)
    magic = stream.read(len(MAGIC))
    if magic != MAGIC:
        raise InvalidMagic(magic)
    offset, crc = len(MAGIC), zlib.crc32(MAGIC)
    while True:
        header = stream.read(RECORD_HEADER.size)
        if len(header) < RECORD_HEADER.size:
            raise EndOfFile()
        opcode, length = RECORD_HEADER.unpack(header)
        if opcode == RESERVED_OPCODE:
            raise UnreadableRecord(f"byte {offset} does not start an MCAP record (opcode 0x00)")
        if length > MAX_RECORD_BYTES:
            raise UnreadableRecord(
                f"the record at byte {offset} claims {_size(length)}, more than a recording's "
                f"{_size(MAX_RECORD_BYTES)} per record"
            )
        if length > size - offset - RECORD_HEADER.size:
            raise EndOfFile()  # the file ends inside this record
        body = stream.read(length)
        if len(body) < length:
            raise EndOfFile()
        record = _parse(opcode, body, offset)
        if validate_crcs and isinstance(record, DataEnd) and record.data_section_crc not in (0, crc):
            raise CRCValidationError(expected=record.data_section_crc, actual=crc, record=record)
        if validate_crcs:
            crc = zlib.crc32(body, zlib.crc32(header, crc))
        if isinstance(record, Chunk):
            yield from _chunk_records(record, offset, validate_crcs)
        elif record is not None:
            yield record
        offset += RECORD_HEADER.size + length
        if isinstance(record, Footer):
            closing = stream.read(len(MAGIC))
            if len(closing) < len(MAGIC):
                raise EndOfFile()
            if closing != MAGIC:
                raise InvalidMagic(closing)
            return
