"""The folders `prepare` reads, and the listing of their files that DVC watches (stage `source`).

`audio.source` and `audio.test_source` may not exist on a machine (they point outside the
repository), and DVC refuses to run a stage with a missing dependency; so `prepare` depends on the
listing instead, which the always-run `source` stage rewrites. Its bytes change exactly when a file
`prepare` reads changes.
"""

from __future__ import annotations

import logging
from pathlib import Path

from pipeline.atomic import write_atomically
from pipeline.audio.fetch import fetch_release, release_folder
from pipeline.audio.release import read_release
from pipeline.audio.sources import SOURCE_KEY, TEST_SOURCE_KEY, SourceFolders, visible_files
from pipeline.digests import file_sha256
from pipeline.params import AudioParams, Params

LOG = logging.getLogger(__name__)


def resolve_sources(params: Params) -> SourceFolders:
    """The train folder, and the test folder when the test split is the release's."""
    audio = params.audio
    test = None
    if params.split.test == "release" and audio.test_source is not None:
        test = resolve_folder(audio, audio.test_source, TEST_SOURCE_KEY)
    return SourceFolders(resolve_folder(audio, audio.source, SOURCE_KEY), test)


def resolve_folder(audio: AudioParams, folder: Path, key: str) -> Path:
    """`folder` (parameter `key`) when it exists; otherwise the release's clips of that folder,
    fetched into the cache as needed."""
    if folder.is_dir():
        return folder
    if folder.exists():
        raise ValueError(f"{key} {folder} is a file, not a folder of <material>/ clips")
    if not audio.fetch.enabled:
        raise FileNotFoundError(
            f"audio source folder {folder} does not exist and audio.fetch.enabled is false: "
            f"set {key} in params.yaml to a folder of <material>/Clip_N.wav files"
        )
    release, test = read_release(), key == TEST_SOURCE_KEY
    LOG.warning(
        "%s %s does not exist: using the %d %s clips of %s@%s in %s",
        key,
        folder,
        len(release.part(test)),
        "test" if test else "train",
        release.repository,
        release.commit[:7],
        release_folder(release, audio.fetch, test),
    )
    return fetch_release(release, audio.fetch, test)


def write_listing(folders: SourceFolders, listing: Path) -> int:
    """Write every file `prepare` would read below the folders, with the parameter naming its
    folder, its size and sha256, as TSV to `listing`; the number of files."""
    rows = []
    for key, folder in folders.named():
        for path in visible_files(folder):
            relative = path.relative_to(folder).as_posix()
            rows.append(f"{key}\t{relative}\t{path.stat().st_size}\t{file_sha256(path)}\n")
    write_atomically(listing, "source\tpath\tsize\tsha256\n" + "".join(rows))
    return len(rows)
