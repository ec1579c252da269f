"""One `matcha generate` at a time in a setting's output folder.

Two runs writing one folder would race for the same episode files. A run holds an exclusive
`flock` on `DIR/.generate.lock` from before it looks at the folder until it has written its last
recording; the file also names the holder (pid, host, start time), so a second run refuses with a
message saying who is writing. The name is written before the file takes the lock's name (a
prepared file, locked, then hard-linked or renamed into place), so no run ever finds the lock
held by a file that does not yet say whose it is. The kernel drops the lock when its holder dies,
even by `kill -9`: the next run takes it over and says whose it was. The lock never follows a
symbolic link: a link at the lock's path is refused, not written through.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path

LOCK_FILE = ".generate.lock"  # hidden: neither DVC (.dvcignore) nor the index read it
_PREPARED_PREFIX = f"{LOCK_FILE}."  # a lock being prepared: `.generate.lock.<random>` (also ignored)
_DEAD_HOLDER_WAIT_S = 1.0  # how long a lock held by a process that no longer runs is waited on


class FolderBusy(Exception):
    """Another live run holds the folder's lock; nothing was changed."""


class LockUnusable(Exception):
    """The folder's lock cannot be taken (its path is a folder, a link, or not writable); nothing was
    changed."""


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
        return None  # not written by us


def _unusable(path: Path, error: OSError) -> LockUnusable:
    if error.errno == errno.ELOOP or path.is_symlink():
        why = "is a symbolic link (the lock never follows one); remove it"
    elif error.errno == errno.EISDIR or path.is_dir():
        why = "is a folder, not a lock file; remove or rename it"
    elif error.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        why = f"cannot be written ({error.strerror}); make {path.parent} writable"
    else:
        why = f"cannot be used ({error.strerror})"
    return LockUnusable(f"the lock {path} {why}; nothing was changed. Or choose another --out")


def _prepared_lock(folder: Path, holder: LockHolder) -> tuple[int, Path]:
    """A new file in `folder`, locked by us and already naming `holder`."""
    fd, name = tempfile.mkstemp(prefix=_PREPARED_PREFIX, dir=folder)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # nobody else knows the file: never busy
        os.write(fd, json.dumps(asdict(holder)).encode())
        os.fsync(fd)
        os.fchmod(fd, 0o644)
    except BaseException:
        os.close(fd)
        os.unlink(name)
        raise
    return fd, Path(name)


def _same_file(path: Path, fd: int) -> bool:
    try:
        return os.stat(path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
    except FileNotFoundError:
        return False


def _acquire(path: Path) -> tuple[int, LockHolder | None]:
    """An fd holding the lock on `path` and the holder it had before, if any; FolderBusy if held."""
    fd, prepared = _prepared_lock(path.parent, LockHolder.this_process())
    dead_since: float | None = None
    try:
        while True:
            try:
                os.link(prepared, path, follow_symlinks=False)  # atomic: only where no lock file is
                return fd, None
            except FileExistsError:
                pass
            try:
                old = os.open(path, os.O_RDWR | os.O_NOFOLLOW)
            except FileNotFoundError:
                continue  # its holder removed it just now: place ours
            try:
                try:
                    fcntl.flock(old, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    holder = _read_holder(old)
                    if not _same_file(path, old):
                        continue  # replaced while we looked: look at the new one
                    if holder is not None and holder.is_running() is False:
                        # a dead run's file that a live run is replacing right now: wait for its name
                        dead_since = dead_since or time.monotonic()
                        if time.monotonic() - dead_since < _DEAD_HOLDER_WAIT_S:
                            time.sleep(0.01)
                            continue
                    who = str(holder) if holder else "a holder whose lock file names nobody"
                    raise FolderBusy(
                        f"{path.parent} is being written by another `matcha generate` ({who}); "
                        "nothing was changed. Wait for it to finish, or choose another --out"
                    ) from None
                if not _same_file(path, old):
                    continue  # its holder removed it between our open and our flock
                previous = _read_holder(old)  # a holder that ended without unlocking
                os.rename(prepared, path)  # ours, already naming us, replaces it in one step
                return fd, previous
            finally:
                os.close(old)
    except OSError as error:
        os.close(fd)
        raise _unusable(path, error) from None
    except BaseException:
        os.close(fd)
        raise
    finally:
        with suppress(FileNotFoundError):
            os.unlink(prepared)


@contextmanager
def folder_lock(folder: Path) -> Iterator[list[str]]:
    """Hold `folder`'s lock for the `with` block; yields notes (a dead holder's lock taken over).

    Raises FolderBusy, changing nothing in the folder, while another live run holds it, and
    LockUnusable when the lock's path is a folder or a link, or the folder is not writable.
    """
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_FILE
    try:
        fd, previous = _acquire(path)
    except OSError as error:  # the prepared file could not be made: the folder is not writable
        raise _unusable(path, error) from None
    notes = []
    if previous is not None:
        why = "no longer running" if previous.is_running() is False else "which no longer holds it"
        notes.append(f"took over the lock of {previous}, {why} (a run that was killed)")
    try:
        yield notes
    finally:
        os.unlink(path)  # before the lock goes: a run that opens the file now locks a new one
        os.close(fd)
