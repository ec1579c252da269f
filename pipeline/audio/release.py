"""The release manifest: the clips fetched when `audio.source` or `audio.test_source` does not
exist, pinned by commit.

`release_clips.yaml` beside this module lists the release's train clips (`clips`, what
`audio.source` holds) and its test clips (`test_clips`, what `audio.test_source` holds). Each
entry names the clip's path below its folder (as `prepare` reads it: `glass/Clip_3.wav`), its path
in the authors' repository at the pinned commit (`Sound/resources/glass/train/Clip_3.wav`), its
size and its sha256.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any
from urllib.parse import quote

import yaml

RELEASE_MANIFEST = Path(__file__).with_name("release_clips.yaml")
CLIP_KEYS = ("path", "release", "size", "sha256")
DOCUMENT_KEYS = ("repository", "commit", "clips", "test_clips")
COMMIT = re.compile(r"[0-9a-f]{40}")
SHA256 = re.compile(r"[0-9a-f]{64}")


@dataclass(frozen=True)
class ReleaseClip:
    """One file of the release."""

    path: str  # below the source folder, e.g. "glass/Clip_3.wav"
    release: str  # in the repository at the commit, e.g. "Sound/resources/glass/train/Clip_3.wav"
    size: int
    sha256: str


@dataclass(frozen=True)
class Release:
    """The pinned release: a repository, a commit and the clips taken from it."""

    repository: str  # "owner/name" on GitHub
    commit: str
    clips: tuple[ReleaseClip, ...]  # the train clips (audio.source)
    test_clips: tuple[ReleaseClip, ...]  # the test clips (audio.test_source)

    def part(self, test: bool) -> tuple[ReleaseClip, ...]:
        """The test clips, or the train clips."""
        return self.test_clips if test else self.clips

    def url(self, base_url: str, clip: ReleaseClip) -> str:
        """Where `clip` is downloaded from: `<base_url>/<commit>/<path in the release>`."""
        return f"{base_url.rstrip('/')}/{self.commit}/{quote(clip.release)}"


def read_release(path: Path = RELEASE_MANIFEST) -> Release:
    """The release manifest at `path`; a malformed one is a ValueError naming the file and entry."""
    path = Path(path)
    document = yaml.safe_load(path.read_text(encoding="utf-8"))
    if not isinstance(document, dict) or set(document) != set(DOCUMENT_KEYS):
        raise ValueError(f"release manifest {path}: expected the keys {', '.join(DOCUMENT_KEYS)}")
    commit = str(document["commit"])
    if not COMMIT.fullmatch(commit):
        raise ValueError(f"release manifest {path}: commit must be 40 hex digits, got {commit!r}")
    return Release(
        repository=str(document["repository"]),
        commit=commit,
        clips=_clips(document, "clips", f"release manifest {path}"),
        test_clips=_clips(document, "test_clips", f"release manifest {path}"),
    )


def _clips(document: dict[str, Any], key: str, where: str) -> tuple[ReleaseClip, ...]:
    """The entries under `key`: a non-empty list, each path listed once."""
    entries = document[key]
    if not isinstance(entries, list) or not entries:
        raise ValueError(f"{where}: {key} must be a non-empty list")
    clips = tuple(_clip(entry, f"{where}: {key}[{i}]") for i, entry in enumerate(entries))
    paths = [clip.path for clip in clips]
    repeated = sorted({p for p in paths if paths.count(p) > 1})
    if repeated:
        raise ValueError(f"{where}: {', '.join(repeated)} listed more than once in {key}")
    return clips


def _clip(entry: Any, where: str) -> ReleaseClip:
    if not isinstance(entry, dict) or set(entry) != set(CLIP_KEYS):
        raise ValueError(f"{where} must have exactly the keys {', '.join(CLIP_KEYS)}, got {entry!r}")
    path = PurePosixPath(str(entry["path"]))
    if path.is_absolute() or ".." in path.parts or len(path.parts) < 2:
        raise ValueError(f"{where}: path must be <material>/<file> below the source folder, got {path}")
    size, sha256 = entry["size"], str(entry["sha256"])
    if isinstance(size, bool) or not isinstance(size, int) or size <= 0:
        raise ValueError(f"{where}: size must be a positive number of bytes, got {size!r}")
    if not SHA256.fullmatch(sha256):
        raise ValueError(f"{where}: sha256 must be 64 hex digits, got {sha256!r}")
    return ReleaseClip(path=str(path), release=str(entry["release"]), size=size, sha256=sha256)
