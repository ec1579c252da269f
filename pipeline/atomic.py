"""File writes that never leave a half-written file behind under the final name."""

from __future__ import annotations

import os
from pathlib import Path

TEMPORARY_SUFFIX = ".partial"


def temporary_path(path: Path) -> Path:
    """The hidden name a file is written under before it is renamed to `path`."""
    return path.with_name(f".{path.name}{TEMPORARY_SUFFIX}")


def write_atomically(path: Path, data: bytes | str) -> None:
    """Write `data` to a temporary name in the same folder, then rename it to `path`.

    A killed process leaves at most a `.<name>.partial` file, never a truncated `path`.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = temporary_path(path)
    with temporary.open("wb") as handle:
        handle.write(data.encode() if isinstance(data, str) else data)
        handle.flush()
        os.fsync(handle.fileno())
    temporary.replace(path)
