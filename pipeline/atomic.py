"""Writes that never leave a half-written file or folder behind under the final name.

Everything is first written under a hidden temporary name of its own beside the target
(`.<name>.<pid>-<random>.partial`, unique per process and call) and renamed when complete: a killed
process leaves at most that temporary, two processes writing one target each rename a whole
result of their own. Nothing here follows a link: a link where a folder is to be replaced is an
error, and `temporary_target` names only temporaries of that exact form.
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

TEMPORARY_SUFFIX = ".partial"
_TEMPORARY_NAME = re.compile(rf"\.(?P<name>.+)\.[0-9]+-[0-9a-f]{{8}}{re.escape(TEMPORARY_SUFFIX)}")


def unique_temporary_path(path: Path) -> Path:
    """A hidden name beside `path` that no other process writes: `.<name>.<pid>-<random>.partial`."""
    return path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}{TEMPORARY_SUFFIX}")


def temporary_target(path: Path) -> Path | None:
    """The path a temporary of `unique_temporary_path` stands for; None for any other name."""
    match = _TEMPORARY_NAME.fullmatch(path.name)
    return path.with_name(match["name"]) if match else None


def plain_file(path: Path) -> bool:
    """Whether `path` is a regular file itself, not a link to one."""
    return path.is_file() and not path.is_symlink()


def plain_folder(path: Path) -> bool:
    """Whether `path` is a folder itself, not a link to one."""
    return path.is_dir() and not path.is_symlink()


@contextmanager
def written_atomically(path: Path) -> Iterator[Path]:
    """A temporary path to write the file `path` under; renamed to `path` when the block ends, deleted
    when it raises (for writers that want a path: a recorder, a GGUF writer, a viewer's save)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = unique_temporary_path(path)
    try:
        yield temporary
        temporary.replace(path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_atomically(path: Path, data: bytes | str) -> None:
    """Write `data` to `path` through a temporary file of its own, flushed to disk before the rename."""
    with written_atomically(path) as temporary, open(_created(temporary), "wb") as handle:
        handle.write(data.encode() if isinstance(data, str) else data)
        handle.flush()
        os.fsync(handle.fileno())


def _created(path: Path) -> int:
    """A descriptor of `path`, made here (never an existing file)."""
    return os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)


@contextmanager
def folder_written_atomically(path: Path) -> Iterator[Path]:
    """A temporary folder to fill in place of the folder `path`; when the block ends, it replaces
    `path` (which must be the caller's own output: it is removed first), and when it raises it is
    removed, leaving `path` as it was. A `path` that is a link or not a folder is a ValueError
    before anything is written."""
    path = Path(path)
    if (path.exists() or path.is_symlink()) and not plain_folder(path):
        raise ValueError(f"{path} is not a folder (a file or a link): it cannot be replaced")
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = unique_temporary_path(path)
    temporary.mkdir()
    try:
        yield temporary
    except BaseException:
        shutil.rmtree(temporary, ignore_errors=True)
        raise
    if path.exists():
        shutil.rmtree(path)
    temporary.rename(path)
