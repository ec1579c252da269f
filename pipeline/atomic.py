"""File writes that never leave a half-written file behind under the final name."""

from __future__ import annotations

import os
import secrets
from pathlib import Path

TEMPORARY_SUFFIX = ".partial"


def temporary_path(path: Path) -> Path:
    """The hidden name a file is written under before it is renamed to `path`."""
    return path.with_name(f".{path.name}{TEMPORARY_SUFFIX}")


def unique_temporary_path(path: Path) -> Path:
    """A hidden name beside `path` that no other process writes: `.<name>.<pid>-<random>.partial`."""
    return path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}{TEMPORARY_SUFFIX}")


def write_atomically(path: Path, data: bytes | str) -> None:
    """Write `data` under a temporary name of its own in the same folder, then rename it to `path`.

    A killed process leaves at most a `.<name>.<pid>-<random>.partial` file, never a truncated `path`;
    two processes writing the same `path` at once each rename a whole file of their own.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = unique_temporary_path(path)
    try:
        with open(os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), "wb") as handle:
            handle.write(data.encode() if isinstance(data, str) else data)
            handle.flush()
            os.fsync(handle.fileno())
        temporary.replace(path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
