"""One `matcha generate` at a time in a setting's output folder.

Two runs writing one folder would race for the same episode files. A run holds an exclusive
`flock` on `DIR/.generate.lock` from before it looks at the folder until it has written its last
recording; the file also names the holder (pid, host, start time), so a second run refuses with a
message saying who is writing. The kernel drops the lock when its holder dies, even by `kill -9`:
the next run takes it over and says whose it was.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path

LOCK_FILE = ".generate.lock"  # hidden: neither DVC (.dvcignore) nor the index read it


class FolderBusy(Exception):
    """Another live run holds the folder's lock; nothing was changed."""


@dataclass(frozen=True)
class LockHolder:
    """Who holds (or held) a folder's lock."""

    pid: int
    host: str
    started: str  # UTC, ISO 8601

    @classmethod
    def this_process(cls) -> LockHolder:
        return cls(os.getpid(), socket.gethostname(), datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"))

    def __str__(self) -> str:
        return f"pid {self.pid} on {self.host}, started {self.started}"

    def is_running(self) -> bool | None:
        """Whether the holder's process still runs (None: on another host, which cannot be told)."""
        if self.host != socket.gethostname():
            return None
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:  # a live process of another user
            pass
        return True


def _read_holder(fd: int) -> LockHolder | None:
    os.lseek(fd, 0, os.SEEK_SET)
    try:
        document = json.loads(os.read(fd, 4096))
        return LockHolder(int(document["pid"]), str(document["host"]), str(document["started"]))
    except (ValueError, KeyError, TypeError):
        return None  # empty (just created) or not written by us


def _acquire(path: Path) -> tuple[int, LockHolder | None]:
    """An fd holding the lock on `path` and the holder it had before, if any; FolderBusy if held."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_holder(fd)
            os.close(fd)
            who = str(holder) if holder else "a process that has not yet said who it is"
            raise FolderBusy(
                f"{path.parent} is being written by another `matcha generate` ({who}); nothing was "
                "changed. Wait for it to finish, or choose another --out"
            ) from None
        # the holder before us may have removed the file between our open and our flock: lock anew
        try:
            current = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if current:
            return fd, _read_holder(fd)
        os.close(fd)


@contextmanager
def folder_lock(folder: Path) -> Iterator[list[str]]:
    """Hold `folder`'s lock for the `with` block; yields notes (a dead holder's lock taken over).

    Raises FolderBusy, changing nothing in the folder, while another live run holds it.
    """
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_FILE
    fd, previous = _acquire(path)
    notes = []
    if previous is not None:  # a holder that ended without unlocking: a killed run
        why = "no longer running" if previous.is_running() is False else "which no longer holds it"
        notes.append(f"took over the lock of {previous}, {why} (a run that was killed)")
    me = LockHolder.this_process()
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps(asdict(me)).encode(), 0)
    os.fsync(fd)
    try:
        yield notes
    finally:
        os.unlink(path)  # before the lock goes: a run that opens the file now locks a new one
        os.close(fd)
