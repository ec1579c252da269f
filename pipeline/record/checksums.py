"""Whether an MCAP file still holds the bytes it was written with: its checksums, checked.

A finished file ends with a footer whose CRC covers the summary section, and a DataEnd record whose
CRC covers every byte before it (the recorder writes one): checking both reads the
file once, without decompressing anything. A file without a data-section CRC (written before, or by
another writer) has each chunk and attachment checked against its own CRC instead, found through
the summary's indexes (its metadata records carry no CRC of their own). A file cut short has no
footer: the reader checks its chunks as it streams them (`pipeline.record.reader`).
"""

from __future__ import annotations

import io
import mmap
import os
import struct
import zlib
from pathlib import Path
from typing import BinaryIO

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Chunk
from mcap.stream_reader import CRCValidationError, get_chunk_data_stream

from pipeline.files import open_regular
from pipeline.record.records import MAGIC, MAX_RECORD_BYTES, RECORD_HEADER, UnreadableRecord, iter_records

FOOTER = struct.Struct("<BQQQI")  # opcode, record length, summary_start, summary_offset_start, summary_crc
FOOTER_OPCODE, FOOTER_LENGTH = 0x02, 20
DATA_END = struct.Struct("<BQI")  # opcode, record length, data_section_crc
DATA_END_OPCODE, DATA_END_LENGTH = 0x0F, 4
# what decoding a chunk whose bytes changed can raise, besides a CRC mismatch
CHUNK_ERRORS = (CRCValidationError, zstandard.ZstdError, McapError, struct.error, ValueError)


class DamagedRecording(ValueError):
    """A recording whose bytes changed after it was written (a checksum does not match)."""

    def __init__(self, path: Path, reason: str) -> None:
        super().__init__(f"{path} is damaged: {reason}; it cannot be trusted (restore it or record it again)")
        self.path = Path(path)
        self.reason = reason


def _crc(stream: BinaryIO, start: int, end: int) -> int:
    """The CRC-32 of bytes [start, end) of the file (mapped, not copied)."""
    with (
        mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ) as mapped,
        memoryview(mapped) as whole,
        whole[start:end] as part,
    ):
        return zlib.crc32(part)


def file_crc32(path: Path) -> int:
    """The CRC-32 of every byte of the file (mapped, not copied): what a re-index compares before it
    reuses what it read from the file before."""
    with open_regular(Path(path)) as stream:  # a FIFO or a device is named, never read
        size = os.fstat(stream.fileno()).st_size
        return _crc(stream, 0, size) if size else 0


def is_finished(stream: BinaryIO, size: int) -> bool:
    """Whether the file ends with the MCAP magic (its writer finished it)."""
    if size < 2 * len(MAGIC) + FOOTER.size:
        return False
    stream.seek(size - len(MAGIC))
    return stream.read(len(MAGIC)) == MAGIC


def check_finished(path: Path, stream: BinaryIO, size: int) -> None:
    """Check the footer, summary and data section of a finished file; DamagedRecording if one fails."""
    footer_at = size - len(MAGIC) - FOOTER.size
    stream.seek(footer_at)
    opcode, length, summary_start, _offsets, summary_crc = FOOTER.unpack(stream.read(FOOTER.size))
    if (opcode, length) != (FOOTER_OPCODE, FOOTER_LENGTH):
        raise DamagedRecording(path, "its footer record is not where the file ends")
    if summary_start and not len(MAGIC) + DATA_END.size <= summary_start <= footer_at:
        raise DamagedRecording(path, f"its footer points outside the file (summary at byte {summary_start})")
    summary_end = summary_start or footer_at
    if summary_crc and _crc(stream, summary_end, size - len(MAGIC) - 4) != summary_crc:
        raise DamagedRecording(path, "the checksum of its summary section (or footer) does not match")
    stream.seek(summary_end - DATA_END.size)
    opcode, length, data_crc = DATA_END.unpack(stream.read(DATA_END.size))
    if (opcode, length) != (DATA_END_OPCODE, DATA_END_LENGTH):
        raise DamagedRecording(path, "no data end record before its summary section")
    if data_crc:
        if _crc(stream, 0, summary_end - DATA_END.size) != data_crc:
            raise DamagedRecording(path, "the checksum of its data section does not match")
        return
    try:
        _check_records(stream, size)
    except CHUNK_ERRORS as error:
        raise DamagedRecording(
            path, f"a chunk does not match its checksum ({type(error).__name__})"
        ) from None


def _record(stream: BinaryIO, offset: int, length: int) -> bytes:
    """The body of the record of `length` bytes (header included) at `offset`."""
    if length > RECORD_HEADER.size + MAX_RECORD_BYTES:
        raise UnreadableRecord(
            f"the record at byte {offset} is indexed as {length} bytes, more than a recording's"
        )
    stream.seek(offset)
    data = stream.read(length)
    if len(data) != length:
        raise McapError(f"a record at byte {offset} runs past the end of the file")
    return data[RECORD_HEADER.size :]


def _check_records(stream: BinaryIO, size: int) -> None:
    """Check every chunk and attachment against its own CRC (a file without a data-section CRC)."""
    stream.seek(0)
    summary = SeekingReader(stream).get_summary()
    if summary is None or not summary.chunk_indexes:  # no index to find them by: read the file through
        for _record_read in iter_records(stream, size, validate_crcs=True):
            pass
        return
    for index in summary.chunk_indexes:
        body = _record(stream, index.chunk_start_offset, index.chunk_length)
        get_chunk_data_stream(Chunk.read(ReadDataStream(io.BytesIO(body))), validate_crc=True)
    for index in summary.attachment_indexes:
        body = _record(stream, index.offset, index.length)
        stored = int.from_bytes(body[-4:], "little")
        if stored and zlib.crc32(body[:-4]) != stored:
            raise McapError(f"the attachment {index.name!r} does not match its checksum")
