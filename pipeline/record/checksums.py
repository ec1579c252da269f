"""Whether an MCAP file still holds the bytes it was written with: its checksums, checked.

A finished file ends with a footer whose CRC covers the summary section, and a DataEnd record whose
CRC covers every byte before it (the recorder writes one since issue 21): checking both reads the
file once, without decompressing anything. A file without a data-section CRC (written before, or by
another writer) has each chunk checked against its own CRC instead. A file cut short has no footer:
the reader checks its chunks as it streams them (`pipeline.record.reader`).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path
from typing import BinaryIO

import zstandard
from mcap.exceptions import McapError
from mcap.stream_reader import CRCValidationError, StreamReader

MAGIC = b"\x89MCAP0\r\n"
FOOTER = struct.Struct("<BQQQI")  # opcode, record length, summary_start, summary_offset_start, summary_crc
FOOTER_OPCODE, FOOTER_LENGTH = 0x02, 20
DATA_END = struct.Struct("<BQI")  # opcode, record length, data_section_crc
DATA_END_OPCODE, DATA_END_LENGTH = 0x0F, 4
BLOCK = 1 << 20
# what decoding a chunk whose bytes changed can raise, besides a CRC mismatch
CHUNK_ERRORS = (CRCValidationError, zstandard.ZstdError, McapError, struct.error, ValueError)


class DamagedRecording(ValueError):
    """A recording whose bytes changed after it was written (a checksum does not match)."""

    def __init__(self, path: Path, reason: str) -> None:
        super().__init__(f"{path} is damaged: {reason}; it cannot be trusted (restore it or record it again)")
        self.path = Path(path)
        self.reason = reason


def _crc(stream: BinaryIO, start: int, end: int) -> int:
    """The CRC-32 of bytes [start, end) of the file."""
    stream.seek(start)
    crc, left = 0, end - start
    while left > 0:
        block = stream.read(min(BLOCK, left))
        if not block:
            break
        crc, left = zlib.crc32(block, crc), left - len(block)
    return crc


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
    stream.seek(0)
    try:
        for _record in StreamReader(stream, validate_crcs=True).records:
            pass  # every chunk is decompressed and checked against its CRC
    except CHUNK_ERRORS as error:
        raise DamagedRecording(
            path, f"a chunk does not match its checksum ({type(error).__name__})"
        ) from None
