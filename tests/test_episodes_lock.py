"""The output folder's lock (pipeline/episodes/lock.py): one holder, always named, never through a link."""

from __future__ import annotations

import json
import multiprocessing
import os
import socket
import subprocess
import sys
import time
from contextlib import suppress
from pathlib import Path
from typing import Any

import pytest

from pipeline.episodes.lock import LOCK_FILE, FolderBusy, LockUnusable, folder_lock

OBSERVED_READS = 10000  # reads of the lock file while another process takes and releases it
OBSERVE_SECONDS = 20.0


def _take_repeatedly(folder: str, stop: Any) -> None:
    while not stop.is_set():
        with suppress(FolderBusy), folder_lock(Path(folder)):
            pass


def test_the_lock_file_names_its_holder_whenever_it_exists(tmp_path):
    """What a refused run reads: a lock file at its path always holds its holder's whole record."""
    context = multiprocessing.get_context("fork")
    stop = context.Event()
    takers = [context.Process(target=_take_repeatedly, args=(str(tmp_path), stop)) for _ in range(2)]
    for taker in takers:
        taker.start()
    read, unnamed, deadline = 0, [], time.monotonic() + OBSERVE_SECONDS
    try:
        while read < OBSERVED_READS and time.monotonic() < deadline:
            try:
                text = (tmp_path / LOCK_FILE).read_text()
            except FileNotFoundError:
                continue
            read += 1
            try:
                json.loads(text)["pid"]
            except (ValueError, KeyError):
                unnamed.append(text)
    finally:
        stop.set()
        for taker in takers:
            taker.join(timeout=60)
    assert read >= 100, f"the lock file was seen only {read} times: the test tested little"
    assert not unnamed, f"{len(unnamed)} of {read} reads found a lock naming nobody: {unnamed[:3]}"
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no lock and no prepared file is left


def test_a_refusal_names_the_live_holder_and_leaves_nothing_behind(tmp_path):
    with folder_lock(tmp_path):
        with (
            pytest.raises(FolderBusy, match=f"pid {os.getpid()} on {socket.gethostname()}"),
            folder_lock(tmp_path),
        ):
            pass
        assert [p.name for p in tmp_path.iterdir()] == [LOCK_FILE]
    assert list(tmp_path.iterdir()) == []


def test_a_dead_holders_lock_is_taken_over_and_named(tmp_path):
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    (tmp_path / LOCK_FILE).write_text(
        json.dumps({"pid": gone.pid, "host": socket.gethostname(), "started": "x"})
    )
    with folder_lock(tmp_path) as notes:
        assert json.loads((tmp_path / LOCK_FILE).read_text())["pid"] == os.getpid()
    assert notes == [
        f"took over the lock of pid {gone.pid} on {socket.gethostname()}, started x, "
        "no longer running (a run that was killed)"
    ]
    assert list(tmp_path.iterdir()) == []


def test_a_lock_path_that_links_outside_is_refused_and_the_target_untouched(tmp_path):
    folder, outside = tmp_path / "out", tmp_path / "precious.txt"
    folder.mkdir()
    outside.write_text("keep me")
    (folder / LOCK_FILE).symlink_to(outside)
    with pytest.raises(LockUnusable, match=r"is a symbolic link .*nothing was changed"), folder_lock(folder):
        pass
    assert outside.read_text() == "keep me"
    assert [p.name for p in folder.iterdir()] == [LOCK_FILE]


def test_a_symlink_loop_at_the_lock_path_is_a_named_error(tmp_path):
    (tmp_path / LOCK_FILE).symlink_to(tmp_path / LOCK_FILE)
    with pytest.raises(LockUnusable, match=f"{LOCK_FILE} is a symbolic link"), folder_lock(tmp_path):
        pass


def test_a_folder_at_the_lock_path_is_a_named_error(tmp_path):
    (tmp_path / LOCK_FILE).mkdir()
    with pytest.raises(LockUnusable, match=f"{LOCK_FILE} is a folder"), folder_lock(tmp_path):
        pass
    assert [p.name for p in tmp_path.iterdir()] == [LOCK_FILE]
