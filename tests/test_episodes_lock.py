"""The output folder's lock (pipeline/episodes/lock.py): one holder, always named, never through a link."""

from __future__ import annotations

import json
import multiprocessing
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.episodes.lock import LOCK_FILE, FolderBusy, LockUnusable, folder_lock

RACE_ATTEMPTS = 300


def _race(folder: str, attempts: int, refusals: multiprocessing.Queue) -> None:
    taken = 0
    for _ in range(attempts):
        try:
            with folder_lock(Path(folder)):
                taken += 1
        except FolderBusy as busy:
            refusals.put(str(busy))
    refusals.put(f"taken {taken}")


def test_racing_runs_are_always_told_who_holds_the_lock(tmp_path):
    refusals: multiprocessing.Queue = multiprocessing.Queue()
    context = multiprocessing.get_context("fork")
    racers = [context.Process(target=_race, args=(str(tmp_path), RACE_ATTEMPTS, refusals)) for _ in range(3)]
    for racer in racers:
        racer.start()
    busy, taken, finished = [], 0, 0
    while finished < len(racers):
        message = refusals.get(timeout=120)
        if message.startswith("taken "):
            taken, finished = taken + int(message.split()[1]), finished + 1
        else:
            busy.append(message)
    for racer in racers:
        racer.join(timeout=60)
    assert taken + len(busy) == 3 * RACE_ATTEMPTS
    assert busy, "the racers never met: the race tested nothing"
    unnamed = [m for m in busy if f"on {socket.gethostname()}, started 20" not in m]
    assert not unnamed, unnamed[:3]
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
