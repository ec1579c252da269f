"""Finding the clips of a source folder: the material is the first folder level below it.

Layouts read:
  <material>/Clip_N.wav                       (the Matcha paper's redistribution)
  <material>/{train,test}/Clip_N.wav          (the original release's split folders)
  <material>/<recording>/Clip_N.wav           (several clips cut from one recording)
Any file name or extension is accepted (the reader looks at the content); hidden files are ignored.
A file longer than `audio.max_clip_seconds` is itself a recording: `prepare` cuts it into one clip
per impact, all in the file's group.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

RELEASE_SPLIT_FOLDERS = frozenset({"train", "test"})
SOURCE_KEY = "audio.source"  # the parameter naming the folder of the clips trained and validated on
TEST_SOURCE_KEY = "audio.test_source"  # the parameter naming the folder of the test clips
# what a clip id and a recording of each folder begin with (a test clip's id never meets a train one)
ORIGIN_PREFIX = {SOURCE_KEY: "", TEST_SOURCE_KEY: "test-"}


@dataclass(frozen=True)
class SourceFolders:
    """The folders `prepare` reads: the train clips, and the test clips under `split.test: release`."""

    source: Path
    test_source: Path | None = None

    def named(self) -> list[tuple[str, Path]]:
        """(parameter, folder) of each folder read."""
        pairs = [(SOURCE_KEY, self.source), (TEST_SOURCE_KEY, self.test_source)]
        return [(key, folder) for key, folder in pairs if folder is not None]


@dataclass(frozen=True)
class SourceClip:
    """One audio file found under a source folder."""

    path: Path  # absolute
    relative: str  # posix path below the source folder, e.g. "glass/train/Clip_3.wav"
    material: str
    recording: str  # the recording the clip was cut from (see `recording_of`)
    origin: str = SOURCE_KEY  # the parameter naming its folder (SOURCE_KEY or TEST_SOURCE_KEY)

    @property
    def clip_id(self) -> str:
        """A file-name-safe id unique within the dataset: 'glass-train-clip_3' ('test-glass-clip_3'
        for a clip of audio.test_source)."""
        stem = str(Path(self.relative).with_suffix(""))
        return ORIGIN_PREFIX[self.origin] + re.sub(r"[^a-z0-9_]+", "-", stem.lower()).strip("-")


@dataclass(frozen=True)
class UnknownMaterial:
    """A top-level folder whose name is not one of the accepted materials."""

    path: Path
    reason: str


def natural_key(text: str) -> list[object]:
    """Sort key that orders 'Clip_2' before 'Clip_10'."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", text)]


def visible_files(folder: Path) -> list[Path]:
    """Every file below `folder` whose path below it has no hidden (dot) part, in natural order."""
    files = [
        path
        for path in folder.rglob("*")
        if path.is_file() and not any(part.startswith(".") for part in path.relative_to(folder).parts)
    ]
    return sorted(files, key=lambda p: natural_key(p.relative_to(folder).as_posix()))


def recording_of(material: str, parts: tuple[str, ...]) -> str:
    """The recording (split group) of a clip at `material/<parts...>`.

    A sub-folder other than the release's train/test folders is one recording; otherwise each file
    is its own recording.
    """
    folders = [part for part in parts[:-1] if part not in RELEASE_SPLIT_FOLDERS]
    if folders:
        return "/".join([material, *folders])
    return f"{material}/{Path(parts[-1]).stem}"


def discover_clips(
    source: Path, materials: list[str], origin: str = SOURCE_KEY
) -> tuple[list[SourceClip], list[UnknownMaterial]]:
    """Every audio file under `source` (the folder parameter `origin` names), and the top-level
    folders that are not known materials.

    A missing or empty source folder, or a material folder without files, is an error naming it.
    """
    source = Path(source)
    if not source.is_dir():
        raise FileNotFoundError(f"audio source folder {source} does not exist (set {origin} in params.yaml)")
    folders = sorted(
        (entry for entry in source.iterdir() if not entry.name.startswith(".")), key=lambda p: p.name
    )
    if not folders:
        raise ValueError(f"audio source folder {source} is empty: expected one folder per material")
    clips: list[SourceClip] = []
    unknown: list[UnknownMaterial] = []
    for folder in folders:
        if not folder.is_dir():
            unknown.append(
                UnknownMaterial(folder, "a file directly in the source folder (expected material folders)")
            )
            continue
        if folder.name not in materials:
            unknown.append(
                UnknownMaterial(
                    folder, f"unknown material folder {folder.name!r}; known: {', '.join(materials)}"
                )
            )
            continue
        files = visible_files(folder)
        if not files:
            raise ValueError(f"material folder {folder} holds no audio files")
        for path in sorted(files, key=lambda p: natural_key(p.relative_to(source).as_posix())):
            parts = path.relative_to(folder).parts
            clips.append(
                SourceClip(
                    path=path.resolve(),
                    relative=path.relative_to(source).as_posix(),
                    material=folder.name,
                    recording=ORIGIN_PREFIX[origin] + recording_of(folder.name, parts),
                    origin=origin,
                )
            )
    return clips, unknown
