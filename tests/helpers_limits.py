"""`matcha` in a process of its own, under a memory limit and a deadline (test helpers): a command
that would take the machine's memory or never answer fails its test instead, and fast."""

from __future__ import annotations

import resource
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
_MAIN = "import sys; from pipeline.cli import main; sys.exit(main(sys.argv[1:]))"


def matcha_limited(
    *args: str, memory_bytes: int = 2**30, timeout_s: float = 60.0
) -> subprocess.CompletedProcess[str]:
    """Run `matcha <args>` in the repository root with at most `memory_bytes` of address space;
    subprocess.TimeoutExpired (the process killed) after `timeout_s`."""

    def limit_memory() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (memory_bytes, memory_bytes))

    return subprocess.run(
        [sys.executable, "-c", _MAIN, *args],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        preexec_fn=limit_memory,
    )
