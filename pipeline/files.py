"""Opening a file someone named, which may be no file at all: a folder, a FIFO, a device.

Opening a FIFO waits for a writer and reading `/dev/zero` never ends, so what a path names is
found out without reading it: `special_kind` names a mode that is not a regular file's, and
`open_regular` opens without blocking and checks what it opened before anything is read.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import BinaryIO

SPECIAL_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
)


class NotARegularFile(ValueError):
    """A path that names a folder, a FIFO, a device or a socket where a file was meant."""

    def __init__(self, path: Path, kind: str) -> None:
        super().__init__(f"{path} is not a regular file: {kind}")
        self.path = Path(path)
        self.kind = kind


def special_kind(mode: int) -> str | None:
    """What a file of `mode` (`os.stat(...).st_mode`) is when it is not a regular file ("a folder",
    "a FIFO", ...); None for a regular file."""
    if stat.S_ISREG(mode):
        return None
    return next((name for test, name in SPECIAL_KINDS if test(mode)), "a special file")


def open_regular(path: Path) -> BinaryIO:
    """`path` opened for reading in binary. A missing file is a FileNotFoundError; anything but a
    regular file is a NotARegularFile saying what it is, found on the opened descriptor (no race
    with a rename) and opened without blocking, so a FIFO is named, never waited on."""
    descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        kind = special_kind(os.fstat(descriptor).st_mode)
        if kind is not None:
            raise NotARegularFile(path, kind)
        os.set_blocking(descriptor, True)
        return os.fdopen(descriptor, "rb")
    except BaseException:
        os.close(descriptor)
        raise
