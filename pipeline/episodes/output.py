"""The output folder of one setting: what is already recorded, what is stale, what is not ours.

`generation.json` in the folder names the setting and holds a fingerprint of everything its
recordings were made from (the parameters episodes read, model and calibration files, the clip
manifest, the code). A recording is *ours* when that file names this setting and the recording's
own metadata says it is this setting's episode of the seed its name gives.

Nothing is ever deleted. With a matching fingerprint a re-run keeps every recording and resumes
(recordings outside the planned seeds stay too); with a different one our recordings are stale and
are moved to `.superseded/<UTC time>/`. Recordings that are not ours make the command refuse, naming
`--replace`, which moves them aside as well. Workers record into the hidden `.partial/` folder;
what a killed run left there is cleaned at the start of the next one. A recording counts as
complete only when every checksum of the file matches and its outcome says so: one that a disk or
a second run damaged is recorded again.

No link is ever followed: a link named like a recording is not ours (it is never read, and moved
aside only as the link itself), only regular files with our names are cleaned, and a `.partial`
or `.superseded` that is a link or a file makes the command refuse, changing nothing.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from pipeline.atomic import TEMPORARY_SUFFIX, plain_file, plain_folder, temporary_target, write_atomically
from pipeline.digests import file_sha256, tree_sha256
from pipeline.episodes.spec import episode_id
from pipeline.record.reader import DamagedRecording, EpisodeRecord, read_episode

FINGERPRINT_FILE = "generation.json"
EPISODE_SUFFIX = ".mcap"
SUPERSEDED_DIR = ".superseded"  # hidden: neither DVC (.dvcignore) nor the index read it
PARTIAL_DIR = ".partial"  # the workers' scratch recordings
SHOWN_NAMES = 3


class OutputConflict(Exception):
    """The output folder holds recordings that this setting did not make; nothing was changed."""


@dataclass(frozen=True)
class Recording:
    """An `.mcap` file of the folder, as its own metadata describes it."""

    path: Path
    setting: str | None  # None when the file cannot be read or has no episode metadata
    seed: int | None
    complete: bool
    intact: bool = True  # False when a checksum of the file does not match

    def made_for(self, setting: str) -> bool:
        """Whether this is `setting`'s episode of its seed, under that episode's file name."""
        return (
            self.setting == setting
            and self.seed is not None
            and self.path.name == f"{episode_id(setting, self.seed)}{EPISODE_SUFFIX}"
        )


def _code_digest(packages: Iterable[Path]) -> str:
    """The digest of every Python source of `packages`."""
    packages = [Path(p) for p in packages]
    if not packages:
        return tree_sha256(Path("."), [])
    root = packages[0].parent
    return tree_sha256(root, [source for package in packages for source in package.rglob("*.py")])


def fingerprint(
    setting: str, episode_params: dict[str, Any], input_files: Iterable[Path], code_packages: Iterable[Path]
) -> dict[str, Any]:
    """What a setting's recordings depend on; missing input files are recorded as missing."""
    inputs = {str(p): (file_sha256(p) if p.is_file() else "missing") for p in input_files}
    document = {
        "setting": setting,
        "params": hashlib.sha256(
            json.dumps(episode_params, sort_keys=True, default=str).encode()
        ).hexdigest(),
        "inputs": inputs,
        "code": _code_digest(code_packages),
    }
    document["key"] = hashlib.sha256(json.dumps(document, sort_keys=True).encode()).hexdigest()
    return document


def _read_checked(path: Path) -> tuple[EpisodeRecord | None, bool]:
    """The file's metadata and whether its checksums match (a damaged file still says what it was)."""
    try:
        return read_episode(path, topics=()), True
    except DamagedRecording:
        pass
    except Exception:  # unreadable: it identifies as nothing
        return None, True
    try:
        return read_episode(path, topics=(), check=False), False
    except Exception:
        return None, False


def read_recording(path: Path) -> Recording:
    """The setting, seed and completeness an episode file records (read through the recorder's
    reader, every checksum checked: a damaged file is never complete). A link is never read: it
    identifies as nothing."""
    if path.is_symlink():
        return Recording(path, None, None, False)
    record, intact = _read_checked(path)
    if record is None:
        return Recording(path, None, None, False, intact)
    try:
        episode, complete = record.episode, record.complete
    except ValueError:  # an unreadable metadata record: not one of ours
        return Recording(path, None, None, False, intact)
    return Recording(
        path,
        episode.setting if episode else None,
        episode.seed if episode and episode.seed >= 0 else None,
        intact and complete,
        intact,
    )


def is_complete(path: Path) -> bool:
    """Whether an episode file holds a finished, complete outcome."""
    return read_recording(path).complete


def _names(paths: Iterable[Path]) -> str:
    names = sorted(path.name for path in paths)
    more = f" and {len(names) - SHOWN_NAMES} more" if len(names) > SHOWN_NAMES else ""
    return ", ".join(names[:SHOWN_NAMES]) + more


def _superseded_folder(out_dir: Path) -> Path:
    """A new folder `.superseded/<UTC time>[-n]/` in `out_dir`."""
    stamp = datetime.now(UTC).strftime("%Y-%m-%dT%H-%M-%SZ")
    for attempt in range(1000):
        folder = out_dir / SUPERSEDED_DIR / (stamp if attempt == 0 else f"{stamp}-{attempt}")
        try:
            folder.mkdir(parents=True)
        except FileExistsError:
            continue
        return folder
    raise FileExistsError(f"cannot make a new folder in {out_dir / SUPERSEDED_DIR}")


def _move_aside(out_dir: Path, paths: list[Path]) -> Path:
    """Move `paths` into a new superseded folder (never onto an existing file); return that folder."""
    folder = _superseded_folder(out_dir)
    for path in paths:
        path.rename(folder / path.name)
    return folder


def _check_own_folders(out_dir: Path) -> None:
    """An OutputConflict unless `.partial` and `.superseded` in `out_dir` are absent or folders
    themselves: through a link, cleaning or moving aside would reach files outside `out_dir`."""
    for name in (PARTIAL_DIR, SUPERSEDED_DIR):
        folder = out_dir / name
        if (folder.exists() or folder.is_symlink()) and not plain_folder(folder):
            raise OutputConflict(
                f"{folder} is {'a link' if folder.is_symlink() else 'not a folder'}, not the folder "
                f"`matcha generate` makes there; nothing was changed. Remove it or choose another --out"
            )


def _is_our_leftover(path: Path) -> bool:
    """Whether `path` in an output folder is a temporary of our writers: a regular file named
    `.<episode>.mcap.<pid>-<random>.partial` or `.generation.json.<pid>-<random>.partial` (or
    `.<name>.partial`, the name older versions used)."""
    target = temporary_target(path)
    if target is not None:
        name = target.name
    elif path.name.startswith(".") and path.name.endswith(TEMPORARY_SUFFIX):
        name = path.name[1 : -len(TEMPORARY_SUFFIX)]
    else:
        return False
    return (name.endswith(EPISODE_SUFFIX) or name == FINGERPRINT_FILE) and plain_file(path)


def clean_partials(out_dir: Path) -> None:
    """Remove what a killed run of ours left: workers' scratch recordings and half-written files
    (regular files of our names only, never through a link)."""
    partial = out_dir / PARTIAL_DIR
    if plain_folder(partial):
        for leftover in partial.glob(f"*{EPISODE_SUFFIX}"):
            if plain_file(leftover):
                leftover.unlink()
        if not any(partial.iterdir()):
            partial.rmdir()
    for leftover in out_dir.glob(".*"):
        if _is_our_leftover(leftover):
            leftover.unlink()


def _conflict(out_dir: Path, setting: str, previous: dict[str, Any] | None, blocking: list[Path]) -> str:
    if previous is None:
        why = f"and no {FINGERPRINT_FILE} written by `matcha generate`"
    elif previous.get("setting", setting) != setting:
        why = f"and its {FINGERPRINT_FILE} is for the setting {previous['setting']!r}"
    else:
        why = f"whose metadata does not say they are {setting}'s episodes of the planned seeds"
    return (
        f"{out_dir} holds {len(blocking)} file(s) ({_names(blocking)}) {why}; nothing was changed. "
        f"Choose another --out, or pass --replace to move them to {out_dir / SUPERSEDED_DIR}/<UTC time>/"
    )


def prepare_output(
    out_dir: Path, setting: str, episode_ids: list[str], current: dict[str, Any], *, replace: bool = False
) -> tuple[set[str], list[str]]:
    """Make `out_dir` ready for the planned episodes; return (complete ids, notes on what changed).

    Raises OutputConflict, changing nothing, when recordings that are not ours are in the way
    (all of them when the folder has no fingerprint of this setting; else those under a planned
    episode's name) unless `replace`, which moves them aside, and when `.partial` or `.superseded`
    is a link or a file. Our stale recordings are moved aside; everything else stays. Then cleans a
    killed run's partial files and writes the fingerprint.
    """
    _check_own_folders(out_dir)
    fingerprint_path = out_dir / FINGERPRINT_FILE
    previous = _read_fingerprint(fingerprint_path)
    # a fingerprint without a setting was written before fingerprints named theirs: the files say
    folder_is_ours = previous is not None and previous.get("setting", setting) == setting
    recordings = [read_recording(path) for path in sorted(out_dir.glob(f"*{EPISODE_SUFFIX}"))]
    own = [r for r in recordings if folder_is_ours and r.made_for(setting)]
    foreign = [r.path for r in recordings if not (folder_is_ours and r.made_for(setting))]
    planned = {f"{name}{EPISODE_SUFFIX}" for name in episode_ids}
    blocking = foreign if not folder_is_ours else [path for path in foreign if path.name in planned]
    if not folder_is_ours and fingerprint_path.exists():  # another setting's (or nobody's) fingerprint
        blocking = [*blocking, fingerprint_path]
    if blocking and not replace:
        raise OutputConflict(_conflict(out_dir, setting, previous, blocking))

    notes: list[str] = []
    out_dir.mkdir(parents=True, exist_ok=True)
    if blocking:
        folder = _move_aside(out_dir, blocking)
        notes.append(f"--replace: moved {len(blocking)} file(s) not made for {setting} to {folder}")
    if own and previous is not None and previous.get("key") != current["key"]:
        folder = _move_aside(out_dir, [r.path for r in own])
        notes.append(f"inputs changed since the {len(own)} recording(s) were made; moved them to {folder}")
        own = []
    left = [path for path in foreign if path not in blocking]
    if left:
        notes.append(f"left {len(left)} file(s) not made for {setting} untouched: {_names(left)}")
    outside = [r for r in own if r.path.name not in planned]
    if outside:
        notes.append(f"kept {len(outside)} recording(s) outside the planned seeds in {out_dir}")
    damaged = [r.path for r in own if not r.intact and r.path.name in planned]
    if damaged:
        notes.append(
            f"{len(damaged)} recording(s) fail their checksums and are recorded again: {_names(damaged)}"
        )
    clean_partials(out_dir)
    write_atomically(fingerprint_path, json.dumps(current, indent=2, sort_keys=True) + "\n")
    return {r.path.name[: -len(EPISODE_SUFFIX)] for r in own if r.complete and r.path.name in planned}, notes


def _read_fingerprint(path: Path) -> dict[str, Any] | None:
    try:
        document = json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError, UnicodeDecodeError):
        return None
    return document if isinstance(document, dict) and "key" in document else None


def episode_path(out_dir: Path, episode: str) -> Path:
    """Where an episode's recording lives in its setting's folder."""
    return out_dir / f"{episode}{EPISODE_SUFFIX}"


def partial_folder(out_dir: Path) -> Path:
    """Where the workers record an episode before the driver writes it under its final name."""
    return out_dir / PARTIAL_DIR
