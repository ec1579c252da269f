"""Damaging MCAP files the way a disk or a copy does (a flipped bit at a chosen place), or the way a
hostile user would (sparse files of gigabytes that start like a recording): test helpers."""

from __future__ import annotations

import os
import struct
from pathlib import Path

from mcap.reader import make_reader

FOOTER_BYTES = 8 + 1 + 8 + 20  # magic, opcode, length, summary_start / summary_offset_start / summary_crc
MAGIC = b"\x89MCAP0\r\n"
HEADER_OPCODE, ATTACHMENT_OPCODE = 0x01, 0x09


def flip_bit(path: Path, offset: int, bit: int = 0) -> None:
    """Invert one bit of the file at byte `offset` (negative: from the end)."""
    data = bytearray(path.read_bytes())
    data[offset] ^= 1 << bit
    path.write_bytes(bytes(data))


def largest_chunk_middle(path: Path) -> int:
    """The byte offset of the middle of the file's largest chunk (bulk sensor data, compressed)."""
    with path.open("rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    largest = max(chunks, key=lambda chunk: chunk.chunk_length)
    return largest.chunk_start_offset + largest.chunk_length // 2


def value_offset(path: Path, text: bytes) -> int:
    """Where `text` first occurs in the file (a metadata value, which no chunk holds)."""
    return path.read_bytes().index(text)


def footer_offset(path: Path) -> int:
    """The offset of the footer's summary_start field."""
    return path.stat().st_size - FOOTER_BYTES + 1 + 8


def summary_start(path: Path) -> int:
    """Where the summary section begins (from the footer)."""
    return int.from_bytes(path.read_bytes()[footer_offset(path) : footer_offset(path) + 8], "little")


def without_data_checksum(path: Path) -> None:
    """Zero the data-section CRC of the DataEnd record (which precedes the summary), as writers that
    do not compute one leave it: a valid file, checked by its chunk CRCs alone."""
    data = bytearray(path.read_bytes())
    crc_at = summary_start(path) - 4
    data[crc_at : crc_at + 4] = bytes(4)
    path.write_bytes(bytes(data))


def reads_through(path: Path) -> bool:
    """Whether mcap's own stream reader reads every record of the file with every checksum checked
    (a check independent of the project's reader)."""
    from mcap.stream_reader import StreamReader

    try:
        with path.open("rb") as stream:
            for _record in StreamReader(stream, validate_crcs=True).records:
                pass
    except Exception:
        return False
    return True


def _record(opcode: int, body: bytes, claimed: int | None = None) -> bytes:
    """One MCAP record: opcode, length (`claimed`, else the body's) and body."""
    return struct.pack("<BQ", opcode, len(body) if claimed is None else claimed) + body


def header_then_zeros(path: Path, size: int) -> Path:
    """An MCAP file of `size` bytes: the magic and a Header record, then zeros up to `size` (a
    sparse file: the zeros take no disk)."""
    header_body = struct.pack("<I", 0) + struct.pack("<I", 4) + b"test"  # profile "", library "test"
    path.write_bytes(MAGIC + _record(HEADER_OPCODE, header_body))
    os.truncate(path, size)
    return path


def record_claiming(path: Path, claimed: int, size: int) -> Path:
    """An MCAP file of `size` bytes whose first record (an attachment) claims `claimed` bytes, all
    zeros but its header (a sparse file)."""
    path.write_bytes(MAGIC + _record(ATTACHMENT_OPCODE, b"", claimed=claimed))
    os.truncate(path, size)
    return path
