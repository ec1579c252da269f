"""SHA-256 digests of files and folders, read in blocks (a large model or recording is never held whole)."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path


def file_sha256(path: Path) -> str:
    """The sha256 of a file's bytes."""
    with Path(path).open("rb") as handle:
        return hashlib.file_digest(handle, "sha256").hexdigest()


def tree_sha256(root: Path, files: Iterable[Path] | None = None) -> str:
    """The sha256 of files under `root` (default: every file below it), names and contents, in name
    order: a folder's identity, which changes when any file is renamed, added or edited."""
    root = Path(root)
    chosen = sorted(files if files is not None else (p for p in root.rglob("*") if p.is_file()))
    digest = hashlib.sha256()
    for path in chosen:
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        with path.open("rb") as handle:
            digest.update(hashlib.file_digest(handle, "sha256").digest())
    return digest.hexdigest()
