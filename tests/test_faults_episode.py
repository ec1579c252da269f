"""`matcha episode --out FILE` never destroys a file: it refuses an existing one without --force, and
records under a temporary name, so a killed run leaves the previous file whole."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

from benchmarks.workspace import matcha, tool_environment
from pipeline.episodes.output import is_complete

EPISODE = ["episode", "--agent", "bayes", "--sound-mode", "distinct", "--seed", "3"]


def test_an_existing_file_is_refused_without_force(calibrated_repo: Path, tmp_path: Path) -> None:
    mine = tmp_path / "mine.mcap"
    mine.write_bytes(b"my own notes")
    done = matcha(calibrated_repo, *EPISODE, "--out", str(mine))
    assert done.returncode == 2
    assert f"{mine} already exists" in done.stderr and "--force" in done.stderr
    assert mine.read_bytes() == b"my own notes" and list(tmp_path.iterdir()) == [mine]


def test_a_killed_episode_leaves_the_previous_file_whole_and_force_replaces_it(
    calibrated_repo: Path, tmp_path: Path
) -> None:
    previous = tmp_path / "episode.mcap"
    previous.write_bytes(b"the previous recording")
    command = ["matcha", *EPISODE, "--out", str(previous), "--force"]
    process = subprocess.Popen(
        command, cwd=calibrated_repo, env=tool_environment(), stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:  # until the recording has begun
        assert process.poll() is None, "the episode ended before it was killed"
        if len(list(tmp_path.iterdir())) > 1 or previous.read_bytes() != b"the previous recording":
            break
        time.sleep(0.005)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    assert previous.read_bytes() == b"the previous recording"

    done = matcha(calibrated_repo, *command[1:])
    assert done.returncode == 0, done.stderr
    assert is_complete(previous)
    leftovers = [p.name for p in tmp_path.iterdir() if p != previous]
    assert all(name.startswith(".episode.mcap.") and name.endswith(".partial") for name in leftovers)
