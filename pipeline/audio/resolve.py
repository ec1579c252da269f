"""The folder `prepare` reads, and the listing of its files that DVC watches (stage `source`).

`audio.source` may not exist on a machine (it points outside the repository), and DVC refuses to
run a stage with a missing dependency; so `prepare` depends on the listing instead, which the
always-run `source` stage rewrites. Its bytes change exactly when a file `prepare` reads changes.
"""

from __future__ import annotations

import logging
from pathlib import Path

from pipeline.atomic import write_atomically
from pipeline.audio.fetch import fetch_release, release_folder
from pipeline.audio.release import read_release
from pipeline.audio.sources import visible_files
from pipeline.digests import file_sha256
from pipeline.params import AudioParams

LOG = logging.getLogger(__name__)


def resolve_source(audio: AudioParams) -> Path:
    """`audio.source` when it exists; otherwise the release's clips, fetched into the cache as needed."""
    if audio.source.is_dir():
        return audio.source
    if audio.source.exists():
        raise ValueError(f"audio.source {audio.source} is a file, not a folder of <material>/ clips")
    if not audio.fetch.enabled:
        raise FileNotFoundError(
            f"audio source folder {audio.source} does not exist and audio.fetch.enabled is false: "
            "set audio.source in params.yaml to a folder of <material>/Clip_N.wav files"
        )
    release = read_release()
    LOG.warning(
        "audio.source %s does not exist: using the %d clips of %s@%s in %s",
        audio.source,
        len(release.clips),
        release.repository,
        release.commit[:7],
        release_folder(release, audio.fetch),
    )
    return fetch_release(release, audio.fetch)


def write_listing(folder: Path, listing: Path) -> int:
    """Write every file `prepare` would read below `folder`, with its size and sha256, as TSV to
    `listing`; the number of files."""
    files = visible_files(folder)
    rows = [f"{p.relative_to(folder).as_posix()}\t{p.stat().st_size}\t{file_sha256(p)}\n" for p in files]
    write_atomically(listing, "path\tsize\tsha256\n" + "".join(rows))
    return len(files)
