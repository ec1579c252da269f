"""The release's clips when `audio.source` (`audio.test_source`) does not exist: pinned by the
manifest, fetched into the cache, verified, kept only when complete, fetched once; every failure
names the URL or file.

The release is served from 127.0.0.1 (helpers_release_server, a copy of the real clips laid out as
the repository is); nothing here touches the internet or the real user cache.
"""

from __future__ import annotations

import dataclasses
import socket
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import soundfile as sf
import yaml
from helpers_audio import knock, project_params, write_source
from helpers_deadline import finishes_within
from helpers_release_server import ENDLESS_GIVES_UP_BYTES, release_copy, serve_release, served_path

from benchmarks.workspace import REPO_ROOT, copy_repo, merge, run_dvc
from pipeline.audio.fetch import CACHE_ENV, FetchError, cache_root, fetch_release
from pipeline.audio.prepare import prepare_dataset
from pipeline.audio.release import RELEASE_MANIFEST, read_release
from pipeline.audio.resolve import resolve_folder, resolve_sources, write_listing
from pipeline.audio.sources import SOURCE_KEY, TEST_SOURCE_KEY, SourceFolders, visible_files
from pipeline.cli import main
from pipeline.digests import file_sha256
from pipeline.params import FetchParams

RELEASE = read_release()
CORRUPT, MISSING, DROPPED = RELEASE.clips[5], RELEASE.clips[20], RELEASE.clips[40]


@pytest.fixture
def server(tmp_path, shared_clips, shared_test_clips):
    """The release at its commit, served from 127.0.0.1 (a fresh copy per test)."""
    with serve_release(release_copy(tmp_path / "www", RELEASE, shared_clips, shared_test_clips)) as served:
        yield served


def fetch_params(server, tmp_path: Path, **changes) -> FetchParams:
    settings = {"base_url": server.url, "cache": tmp_path / "cache", "retries": 0, "timeout_s": 10.0}
    return FetchParams(**{**settings, **changes})


def every_file(folder: Path) -> dict[str, str]:
    """Every file below `folder`, hidden ones included, with its sha256."""
    return {p.relative_to(folder).as_posix(): file_sha256(p) for p in folder.rglob("*") if p.is_file()}


def assert_only_verified_clips(folder: Path) -> None:
    """Nothing but complete clips of the release, under their own names: no partial download."""
    expected = {clip.path: clip.sha256 for clip in RELEASE.clips}
    for name, sha256 in every_file(folder).items():
        assert expected.get(name) == sha256, f"{name} in the cache is not a verified clip"


# 1. the manifest -----------------------------------------------------------------------------


@pytest.mark.parametrize(("test", "count"), [(False, 64), (True, 15)])
def test_the_manifest_names_every_shared_clip_with_its_size_and_sha256(
    shared_clips, shared_test_clips, test, count
):
    assert (RELEASE.repository, RELEASE.commit) == (
        "xf-zhao/Matcha-agent",
        "4b198ba531136ef0adeaca3c3ac94b2a732dafd1",
    )
    folder = shared_test_clips if test else shared_clips
    shared = {p.relative_to(folder).as_posix(): p for p in visible_files(folder)}
    clips = RELEASE.part(test)
    assert sorted(clip.path for clip in clips) == sorted(shared) and len(clips) == count
    for clip in clips:
        material, name = clip.path.split("/")
        assert clip.release == f"Sound/resources/{material}/{'test' if test else 'train'}/{name}"
        assert (clip.size, clip.sha256) == (shared[clip.path].stat().st_size, file_sha256(shared[clip.path]))


def test_the_manifest_script_rewrites_the_committed_manifest(shared_clips, shared_test_clips, tmp_path):
    out = tmp_path / "release_clips.yaml"
    script = [sys.executable, "scripts/release_manifest.py", str(shared_clips), str(shared_test_clips)]
    done = subprocess.run(
        [*script, "--out", str(out)],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert out.read_bytes() == RELEASE_MANIFEST.read_bytes()


def test_a_clip_url_is_the_raw_file_of_the_release_at_its_commit():
    clip = RELEASE.clips[0]
    expected = (
        "https://raw.githubusercontent.com/xf-zhao/Matcha-agent/"
        f"4b198ba531136ef0adeaca3c3ac94b2a732dafd1/Sound/resources/{clip.path.split('/')[0]}/train/"
        f"{clip.path.split('/')[1]}"
    )
    assert RELEASE.url(FetchParams().base_url, clip) == expected
    assert RELEASE.url(FetchParams().base_url + "/", clip) == expected


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        ({"commit": "main"}, r"commit must be 40 hex digits, got 'main'"),
        ({"clips": [{"path": "glass/Clip_1.wav"}]}, r"clips\[0\] must have exactly the keys"),
        ("sha256", r"clips\[1\]: sha256 must be 64 hex digits"),
        ("escape", r"clips\[1\]: path must be <material>/<file> below the source folder, got \.\./x\.wav"),
        ("repeat", r"ceramic/Clip_1\.wav listed more than once in clips"),
        ({"test_clips": []}, r"test_clips must be a non-empty list"),
        ("no test clips", r"expected the keys repository, commit, clips, test_clips"),
    ],
)
def test_a_malformed_manifest_names_the_file_and_entry(tmp_path, damage, message):
    document = yaml.safe_load(RELEASE_MANIFEST.read_text())
    if isinstance(damage, dict):
        document.update(damage)
    elif damage == "sha256":
        document["clips"][1]["sha256"] = "abc"
    elif damage == "escape":
        document["clips"][1]["path"] = "../x.wav"
    elif damage == "no test clips":
        del document["test_clips"]
    else:
        document["clips"][1]["path"] = document["clips"][0]["path"]
    path = tmp_path / "manifest.yaml"
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ValueError, match=rf"release manifest {path}.*{message}"):
        read_release(path)


# 2. fetching -----------------------------------------------------------------------------------


def test_fetch_gets_every_clip_verified_and_a_second_run_downloads_nothing(
    server, tmp_path, shared_clips, capsys
):
    fetch = fetch_params(server, tmp_path)
    folder = fetch_release(RELEASE, fetch)
    assert folder == tmp_path / "cache" / RELEASE.commit
    assert every_file(folder) == {clip.path: file_sha256(shared_clips / clip.path) for clip in RELEASE.clips}
    assert sorted(server.requests) == sorted(served_path(RELEASE, clip) for clip in RELEASE.clips)
    assert set(server.requests.values()) == {1}
    assert f"fetching {len(RELEASE.clips)} clip(s) of xf-zhao/Matcha-agent@4b198ba" in capsys.readouterr().err

    assert fetch_release(RELEASE, fetch) == folder
    assert sum(server.requests.values()) == len(RELEASE.clips)  # not one request more


def test_the_test_clips_are_fetched_verified_into_a_folder_of_their_own(server, tmp_path, shared_test_clips):
    fetch = fetch_params(server, tmp_path)
    folder = fetch_release(RELEASE, fetch, test=True)
    assert folder == tmp_path / "cache" / f"{RELEASE.commit}-test"
    assert every_file(folder) == {
        clip.path: file_sha256(shared_test_clips / clip.path) for clip in RELEASE.test_clips
    }
    assert sorted(server.requests) == sorted(served_path(RELEASE, clip) for clip in RELEASE.test_clips)
    assert all("/test/" in path for path in server.requests) and len(server.requests) == 15
    assert not (tmp_path / "cache" / RELEASE.commit).exists()  # the train clips were not asked for
    fetch_release(RELEASE, fetch, test=True)
    assert sum(server.requests.values()) == 15  # nothing fetched twice


def test_a_corrupt_test_clip_is_an_error_naming_its_url_and_is_not_kept(server, tmp_path):
    corrupt = RELEASE.test_clips[3]
    server.corrupt.add(served_path(RELEASE, corrupt))
    with pytest.raises(FetchError, match=r"does not match the known hash") as caught:
        fetch_release(RELEASE, fetch_params(server, tmp_path), test=True)
    assert RELEASE.url(server.url, corrupt) in str(caught.value)
    assert "/test/" in RELEASE.url(server.url, corrupt)
    assert not (tmp_path / "cache" / f"{RELEASE.commit}-test" / corrupt.path).exists()


def test_a_corrupt_file_is_an_error_naming_its_url_and_is_not_kept(server, tmp_path):
    server.corrupt.add(served_path(RELEASE, CORRUPT))
    with pytest.raises(FetchError) as caught:
        fetch_release(RELEASE, fetch_params(server, tmp_path))
    message = str(caught.value)
    assert f"could not fetch {RELEASE.url(server.url, CORRUPT)}" in message
    assert f"does not match the known hash: expected sha256:{CORRUPT.sha256}" in message
    assert "set audio.source (audio.test_source) in params.yaml to a local copy" in message
    folder = tmp_path / "cache" / RELEASE.commit
    assert not (folder / CORRUPT.path).exists()
    assert_only_verified_clips(folder)


def test_a_missing_file_is_an_error_naming_its_url(server, tmp_path):
    (server.root / served_path(RELEASE, MISSING)).unlink()
    with pytest.raises(FetchError, match=r"HTTP 404 Not Found") as caught:
        fetch_release(RELEASE, fetch_params(server, tmp_path))
    message = str(caught.value)
    assert RELEASE.url(server.url, MISSING) in message
    assert f"{MISSING.size} bytes, sha256 {MISSING.sha256}" in message
    assert_only_verified_clips(tmp_path / "cache" / RELEASE.commit)


def test_a_connection_dropped_mid_file_keeps_nothing_half_downloaded(server, tmp_path):
    server.drops[served_path(RELEASE, DROPPED)] = 1
    with pytest.raises(FetchError, match=r"nothing of the failed download was kept") as caught:
        fetch_release(RELEASE, fetch_params(server, tmp_path))
    assert RELEASE.url(server.url, DROPPED) in str(caught.value)
    folder = tmp_path / "cache" / RELEASE.commit
    assert not (folder / DROPPED.path).exists()
    assert_only_verified_clips(folder)

    fetch_release(RELEASE, fetch_params(server, tmp_path))  # the next run fetches only what is missing
    assert server.requests[served_path(RELEASE, DROPPED)] == 2
    assert server.requests[served_path(RELEASE, RELEASE.clips[0])] == 1
    assert_only_verified_clips(folder)
    assert len(every_file(folder)) == len(RELEASE.clips)


def test_a_dropped_connection_is_retried(server, tmp_path):
    server.drops[served_path(RELEASE, DROPPED)] = 1
    folder = fetch_release(RELEASE, fetch_params(server, tmp_path, retries=1))
    assert server.requests[served_path(RELEASE, DROPPED)] == 2
    assert file_sha256(folder / DROPPED.path) == DROPPED.sha256


def test_a_server_sending_more_than_the_manifests_size_is_cut_there_and_nothing_is_kept(server, tmp_path):
    first = RELEASE.clips[0]
    server.endless.add(served_path(RELEASE, first))  # the clip, then zeros without end
    with pytest.raises(FetchError, match=rf"the server sent more than the manifest's {first.size} bytes"):
        fetch_release(RELEASE, fetch_params(server, tmp_path))
    # the client hung up at the manifest's size (what was sent past it is what the sockets buffered)
    assert server.sent[served_path(RELEASE, first)] < ENDLESS_GIVES_UP_BYTES / 2
    assert every_file(tmp_path / "cache") == {}


def test_a_server_that_trickles_a_file_is_cut_at_the_deadline_of_one_try(server, tmp_path):
    server.trickles.add(served_path(RELEASE, RELEASE.clips[0]))  # a byte every 50 ms: no read waits 1 s
    fetch = fetch_params(server, tmp_path, timeout_s=1.0)
    raised, seconds = finishes_within(10, lambda: fetch_release(RELEASE, fetch))
    assert isinstance(raised, FetchError), raised
    assert "not all of it within 1 s (audio.fetch.timeout_s, the deadline of one try)" in str(raised)
    assert seconds < 1.0 + 2
    assert every_file(tmp_path / "cache") == {}


def test_offline_is_an_error_naming_the_url_and_the_local_copy_way(tmp_path):
    with socket.socket() as probe:  # a port nothing listens on
        probe.bind(("127.0.0.1", 0))
        closed = f"http://127.0.0.1:{probe.getsockname()[1]}"
    fetch = FetchParams(base_url=closed, cache=tmp_path / "cache", retries=0, timeout_s=5)
    with pytest.raises(FetchError, match=r"cannot connect \(ConnectError") as caught:
        fetch_release(RELEASE, fetch)
    message = str(caught.value)
    assert f"could not fetch {RELEASE.url(closed, RELEASE.clips[0])}" in message
    assert "To work offline, set audio.source (audio.test_source) in params.yaml to a local copy" in message
    assert every_file(tmp_path / "cache") == {}


def test_a_cached_clip_with_other_bytes_is_an_error_and_left_alone(server, tmp_path):
    folder = fetch_release(RELEASE, fetch_params(server, tmp_path))
    edited = folder / RELEASE.clips[3].path
    edited.write_bytes(b"edited by hand")
    expected = RELEASE.clips[3].sha256
    with pytest.raises(FetchError, match=rf"{edited} holds other bytes .* expected {expected}"):
        fetch_release(RELEASE, fetch_params(server, tmp_path))
    assert edited.read_bytes() == b"edited by hand"
    assert sum(server.requests.values()) == len(RELEASE.clips)


def test_a_file_the_manifest_does_not_name_in_the_cache_is_an_error(server, tmp_path):
    folder = fetch_release(RELEASE, fetch_params(server, tmp_path))
    stray = folder / "metal" / "tmpk2j4x9"  # what a killed download would leave
    stray.write_bytes(b"half")
    with pytest.raises(FetchError, match=rf"{stray} is not a clip of the release manifest"):
        fetch_release(RELEASE, fetch_params(server, tmp_path))
    assert stray.read_bytes() == b"half"


def test_the_cache_folder_is_the_parameter_else_the_environment_else_the_user_cache(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "from-env"))
    assert cache_root(FetchParams(cache=tmp_path / "param")) == tmp_path / "param"
    assert cache_root(FetchParams()) == tmp_path / "from-env"
    monkeypatch.delenv(CACHE_ENV)
    default = cache_root(FetchParams())
    assert default.is_absolute() and "matcha-pipeline" in default.parts
    assert not default.is_relative_to(REPO_ROOT)


# 3. resolving audio.source, and the listing DVC watches ----------------------------------------


def params_with(source: Path, test_source: Path, fetch: FetchParams, split_test: str = "release"):
    params = project_params()
    audio = dataclasses.replace(params.audio, source=source, test_source=test_source, fetch=fetch)
    return dataclasses.replace(params, audio=audio, split=dataclasses.replace(params.split, test=split_test))


def test_existing_sources_are_used_as_they_are_and_nothing_is_fetched(server, tmp_path):
    local, tests = write_source(tmp_path / "mine"), write_source(tmp_path / "tests")  # no manifest applies
    params = params_with(local, tests, fetch_params(server, tmp_path))
    assert resolve_sources(params) == SourceFolders(local, tests)
    assert not server.requests and not (tmp_path / "cache").exists()


def test_missing_sources_mean_the_release_fetched_into_the_cache(server, tmp_path):
    params = params_with(tmp_path / "nowhere", tmp_path / "nowhere-test", fetch_params(server, tmp_path))
    folders = resolve_sources(params)
    assert folders == SourceFolders(
        tmp_path / "cache" / RELEASE.commit, tmp_path / "cache" / f"{RELEASE.commit}-test"
    )
    assert sum(server.requests.values()) == len(RELEASE.clips) + len(RELEASE.test_clips)


def test_under_the_seeded_split_the_test_source_is_neither_read_nor_fetched(server, tmp_path):
    local = write_source(tmp_path / "mine")
    params = params_with(local, tmp_path / "nowhere-test", fetch_params(server, tmp_path), "seeded")
    assert resolve_sources(params) == SourceFolders(local, None)
    assert not server.requests


def test_with_fetch_disabled_a_missing_source_is_an_error(server, tmp_path):
    audio = params_with(tmp_path / "nowhere", tmp_path, fetch_params(server, tmp_path, enabled=False)).audio
    with pytest.raises(
        FileNotFoundError,
        match=r"nowhere does not exist and audio\.fetch\.enabled is false: set audio\.test_source",
    ):
        resolve_folder(audio, tmp_path / "nowhere", TEST_SOURCE_KEY)
    assert not server.requests


def test_a_source_that_is_a_file_is_an_error_not_a_download(server, tmp_path):
    (tmp_path / "clips.zip").write_bytes(b"PK")
    audio = params_with(tmp_path, tmp_path, fetch_params(server, tmp_path)).audio
    with pytest.raises(
        ValueError, match=r"audio\.source .*clips\.zip is a file, not a folder of <material>/ clips"
    ):
        resolve_folder(audio, tmp_path / "clips.zip", SOURCE_KEY)
    assert not server.requests


def test_the_listing_changes_exactly_when_a_file_prepare_reads_changes(tmp_path):
    source, tests = write_source(tmp_path / "src"), write_source(tmp_path / "tests", per_material=1)
    listing = tmp_path / "source.tsv"

    def listed() -> bytes:
        write_listing(SourceFolders(source, tests), listing)
        return listing.read_bytes()

    first = listed()
    assert first.splitlines()[0] == b"source\tpath\tsize\tsha256" and len(first.splitlines()) == 21
    assert b"audio.source\tglass/Clip_2.wav\t" in first and b"audio.test_source\tglass/Clip_1.wav\t" in first
    (tests / "metal" / "Clip_1.wav").write_bytes((source / "metal" / "Clip_2.wav").read_bytes())
    changed = listed()
    assert changed != first
    (tests / "metal" / "Clip_1.wav").write_bytes((source / "metal" / "Clip_1.wav").read_bytes())
    assert listed() == first
    (source / ".DS_Store").write_bytes(b"hidden: prepare ignores it")
    (source / "glass" / "Clip_1.wav").touch()  # a new time, the same bytes
    assert listed() == first
    (source / "glass" / "Clip_5.wav").write_bytes((source / "glass" / "Clip_1.wav").read_bytes())
    added = listed()
    assert added != first and b"glass/Clip_5.wav\t" in added
    sf.write(source / "glass" / "Clip_5.wav", knock("glass", 9), 48000, subtype="PCM_16")
    assert listed() not in (first, added)


def test_matcha_source_offline_fails_naming_the_url_and_writes_no_listing(tmp_path, capsys):
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        closed = f"http://127.0.0.1:{probe.getsockname()[1]}"
    fetch = {"base_url": closed, "cache": str(tmp_path / "cache"), "retries": 0}
    document = merge(
        yaml.safe_load((REPO_ROOT / "params.yaml").read_text()),
        {"audio": {"source": str(tmp_path / "nowhere"), "fetch": fetch}},
    )
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(document, sort_keys=False))
    listing = tmp_path / "source.tsv"
    assert main(["--params", str(params), "source", "--listing", str(listing)]) == 2
    error = capsys.readouterr().err
    assert f"matcha source: error: could not fetch {closed}/{RELEASE.commit}/Sound/resources/" in error
    assert not listing.exists()


# 4. end to end: `dvc repro prepare` without the source folder ----------------------------------


@pytest.mark.slow
def test_dvc_repro_prepare_without_the_source_folders_matches_the_shared_clips(
    server, tmp_path, shared_clips, shared_test_clips
):
    fetch = {"base_url": server.url, "cache": str(tmp_path / "cache"), "retries": 0}
    absent = {"source": str(tmp_path / "absent"), "test_source": str(tmp_path / "absent-test")}
    repo = copy_repo(tmp_path, params={"audio": {**absent, "fetch": fetch}})
    printed = run_dvc(repo, "repro", "prepare").stdout
    assert "Running stage 'source'" in printed and "Running stage 'prepare'" in printed
    fetched = len(RELEASE.clips) + len(RELEASE.test_clips)
    assert sum(server.requests.values()) == fetched

    params = project_params()
    reference = tmp_path / "reference"
    sources = SourceFolders(shared_clips, shared_test_clips)
    prepare_dataset(sources, reference, params.audio, params.split, params.seed, False)
    dataset = repo / "datasets" / "ycb_impact"
    assert (dataset / "clips.parquet").read_bytes() == (reference / "clips.parquet").read_bytes()
    assert every_file(dataset / "clips") == every_file(reference / "clips")

    again = run_dvc(repo, "repro", "prepare").stdout
    assert "Stage 'prepare' didn't change, skipping" in again
    assert sum(server.requests.values()) == fetched  # nothing downloaded again
    assert "up to date" in run_dvc(repo, "status", "prepare").stdout


@pytest.mark.slow
def test_dvc_notices_a_change_in_a_local_source_folder(tmp_path):
    source = write_source(tmp_path / "mine")
    repo = copy_repo(tmp_path, params={"audio": {"source": str(source)}, "split": {"test": "seeded"}})
    run_dvc(repo, "repro", "prepare")
    manifest = repo / "datasets" / "ycb_impact" / "clips.parquet"
    assert len(pd.read_parquet(manifest)) == 16

    assert "Stage 'prepare' didn't change, skipping" in run_dvc(repo, "repro", "prepare").stdout
    (source / "glass" / "Clip_5.wav").write_bytes((source / "glass" / "Clip_1.wav").read_bytes())
    assert "Running stage 'prepare'" in run_dvc(repo, "repro", "prepare").stdout
    assert len(pd.read_parquet(manifest)) == 17
