"""Fetching the release's clips into the user cache with pooch.

pooch downloads each file to a temporary name beside its final one, checks its sha256 against the
release manifest and only then moves it into place, retrying a failed download; a clip already in
the cache with the right sha256 is not downloaded again. Each try of a file is one request with one
deadline for all of it (`audio.fetch.timeout_s`, `pipeline.http_deadline`), so a server that trickles
cannot hold the fetch, and reads no more than the manifest's size of the clip, so a server that
sends more costs neither memory nor disk.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator
from pathlib import Path

import httpcore
import pooch
from tqdm import tqdm

from pipeline.audio.release import RELEASE_MANIFEST, Release, ReleaseClip
from pipeline.audio.sources import visible_files
from pipeline.digests import file_sha256
from pipeline.http_deadline import NO_ANSWER_ERRORS, DeadlineClient, ResponseTooLarge
from pipeline.params import FetchParams

CACHE_ENV = "MATCHA_AUDIO_CACHE"
LOCAL_COPY = (
    "To work offline, set audio.source (audio.test_source) in params.yaml to a local copy of the "
    "clips (a folder of <material>/Clip_N.wav files, e.g. the release's "
    "Sound/resources/<material>/train (/test))."
)


class FetchError(RuntimeError):
    """A release clip that could not be fetched or verified; the message names the URL or file."""


class DownloadFailed(ValueError):
    """One try of one download that failed, saying why (a ValueError: pooch tries again)."""


class ClipDownloader:
    """pooch's downloader of one clip: one request within `timeout_s`, at most the clip's manifest size."""

    def __init__(self, client: DeadlineClient, clip: ReleaseClip, timeout_s: float) -> None:
        self.client = client
        self.clip = clip
        self.timeout_s = timeout_s

    def __call__(self, url: str, output_file: str, pooch_instance: object) -> None:
        """Write the clip at `url` to `output_file`; DownloadFailed saying why it could not."""
        try:
            response = self.client.request("GET", url, self.timeout_s, max_bytes=self.clip.size)
        except ResponseTooLarge as error:
            raise DownloadFailed(
                f"the server sent more than the manifest's {self.clip.size} bytes (HTTP {error.status}); "
                "reading stopped there"
            ) from None
        except httpcore.TimeoutException:
            raise DownloadFailed(
                f"not all of it within {self.timeout_s:g} s (audio.fetch.timeout_s, the deadline of one try)"
            ) from None
        except NO_ANSWER_ERRORS as error:
            raise DownloadFailed(f"cannot connect ({type(error).__name__}: {error})") from None
        if response.status != 200:
            raise DownloadFailed(f"the server answered HTTP {response.status} {response.reason}")
        Path(output_file).write_bytes(response.content)


def cache_root(fetch: FetchParams) -> Path:
    """Where fetched releases are kept: `audio.fetch.cache`, else $MATCHA_AUDIO_CACHE, else the user
    cache folder (`~/.cache/matcha-pipeline/ycb_impact_sounds` on Linux)."""
    if fetch.cache is not None:
        return fetch.cache.expanduser()
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    return pooch.os_cache("matcha-pipeline") / "ycb_impact_sounds"


def release_folder(release: Release, fetch: FetchParams, test: bool = False) -> Path:
    """The cache folder of the release's train clips (`<commit>`) or of its test clips
    (`<commit>-test`), laid out as `prepare` reads them."""
    return cache_root(fetch) / (f"{release.commit}-test" if test else release.commit)


def fetch_release(release: Release, fetch: FetchParams, test: bool = False) -> Path:
    """The cache folder holding every train clip (with `test`: every test clip) of `release`, after
    downloading the ones it lacks.

    A file there that is not the release's, or a clip whose bytes differ from the manifest, is an
    error naming it (and is left alone); a failed download is an error naming its URL.
    """
    folder = release_folder(release, fetch, test)
    clips = release.part(test)
    check_no_strangers(folder, clips)
    missing = [clip for clip in clips if not is_cached(folder, release, clip)]
    if missing:
        download(release, missing, folder, fetch)
    return folder


def check_no_strangers(folder: Path, clips: tuple[ReleaseClip, ...]) -> None:
    """`prepare` reads every file of the folder, so one the manifest does not name is an error."""
    if not folder.is_dir():
        return
    named = {clip.path for clip in clips}
    strangers = [path for path in visible_files(folder) if path.relative_to(folder).as_posix() not in named]
    if strangers:
        raise FetchError(
            f"{strangers[0]} is not a clip of the release manifest {RELEASE_MANIFEST} (left by an "
            f"interrupted download?): delete it ({len(strangers)} such file(s) in {folder})"
        )


def is_cached(folder: Path, release: Release, clip: ReleaseClip) -> bool:
    """Whether `clip` is in the cache; one with other bytes than the manifest's is an error."""
    path = folder / clip.path
    if not path.is_file():
        return False
    found = file_sha256(path)
    if found != clip.sha256:
        raise FetchError(
            f"{path} holds other bytes than clip {clip.path} of {release.repository}@{release.commit} "
            f"(sha256 {found}, expected {clip.sha256}, {clip.size} bytes): delete it to fetch it again. "
            f"{LOCAL_COPY}"
        )
    return True


def download(release: Release, clips: list[ReleaseClip], folder: Path, fetch: FetchParams) -> None:
    """Download `clips` into `folder`, each verified before it is moved into place."""
    urls = {clip.path: release.url(fetch.base_url, clip) for clip in clips}
    cache = pooch.create(
        path=folder,
        base_url=fetch.base_url,
        registry={clip.path: f"sha256:{clip.sha256}" for clip in clips},
        urls=urls,
        retry_if_failed=fetch.retries,
        allow_updates=False,  # a clip with other bytes is never overwritten (is_cached reports it)
    )
    total = sum(clip.size for clip in clips)
    label = f"fetching {len(clips)} clip(s) of {release.repository}@{release.commit[:7]}"
    with (
        DeadlineClient(fetch.base_url, {}) as client,
        quiet(pooch.get_logger()),
        tqdm(total=total, desc=label, unit="B", unit_scale=True) as progress,
    ):
        for clip in clips:
            try:
                cache.fetch(clip.path, downloader=ClipDownloader(client, clip, fetch.timeout_s))
            except ValueError as error:
                raise FetchError(failure(release, clip, urls[clip.path], error, fetch.retries)) from None
            progress.update(clip.size)


def failure(release: Release, clip: ReleaseClip, url: str, error: ValueError, retries: int) -> str:
    """What went wrong with one download, what was expected, and how to do without the network."""
    if isinstance(error, DownloadFailed):
        what = str(error)
    else:  # pooch's hash check
        what = f"the downloaded bytes are not the release's: {error}"
    return (
        f"could not fetch {url} ({what}). Expected clip {clip.path} of "
        f"{release.repository}@{release.commit}: {clip.size} bytes, sha256 {clip.sha256}; "
        f"tried {1 + retries} time(s), nothing of the failed download was kept. {LOCAL_COPY}"
    )


@contextlib.contextmanager
def quiet(logger: logging.Logger) -> Iterator[None]:
    """Silence pooch's line per downloaded file while the progress bar shows the same."""
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        yield
    finally:
        logger.setLevel(level)
