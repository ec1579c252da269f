"""Inputs without a bound: counts beyond their bounds are refused before any work, and a file that
only starts like a recording is refused fast, in bounded memory, whatever size it claims or has.

Every probe runs `matcha` in a process of its own under a memory limit and a deadline
(`helpers_limits`), on sparse files: gigabytes that take no disk and no time to make.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from helpers_audio import REPO_PARAMS
from helpers_damage import header_then_zeros, record_claiming
from helpers_limits import matcha_limited

GIGABYTES = 2 * 10**9
ANSWER_S = 20.0  # each probe answers within this (the old reader had no answer after 120 s)


@pytest.mark.parametrize(
    ("options", "message"),
    [  # a plan of 10**12 episodes was built in memory (MemoryError); 1000 local workers were accepted
        (["--episodes", str(10**12)], "--episodes must be at most 100000 per setting and run"),
        (["--workers", "1000", "--episodes", "0"], "--workers must be at most 64 with the local executor"),
    ],
)
def test_generate_refuses_counts_beyond_their_bounds_before_any_work(
    tmp_path: Path, options, message
) -> None:
    out = tmp_path / "episodes"
    generate = ["--params", str(REPO_PARAMS), "generate", "--agent", "random", "--sound-mode", "distinct"]
    done = matcha_limited(*generate, *options, "--out", str(out))
    assert done.returncode == 2 and message in done.stderr, done.stderr[-2000:]
    assert "Traceback" not in done.stderr and not out.exists()


@pytest.mark.parametrize(
    ("make", "reason"),
    [  # the magic (8 bytes) and the Header record (21) come first
        (lambda path: header_then_zeros(path, GIGABYTES), "byte 29 does not start an MCAP record"),
        (
            lambda path: record_claiming(path, 1_900_000_000, GIGABYTES),
            "the record at byte 8 claims 1812.0 MiB, more than a recording's 64.0 MiB",
        ),
    ],
    ids=["header-then-zeros", "record-claiming-1.9GB"],
)
def test_show_refuses_a_huge_file_that_only_starts_like_a_recording_fast(
    tmp_path: Path, make, reason
) -> None:
    path = make(tmp_path / "huge.mcap")
    assert path.stat().st_size == GIGABYTES
    started = time.monotonic()
    done = matcha_limited("show", str(path), memory_bytes=2**30, timeout_s=ANSWER_S)
    assert time.monotonic() - started < ANSWER_S
    assert done.returncode == 2, done.stderr[-2000:]
    assert f"{path} is damaged: {reason}" in done.stderr and "Traceback" not in done.stderr
