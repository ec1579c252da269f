"""Timing a call that may never return (a client reading a hostile server), without hanging the test."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


def finishes_within(seconds: float, call: Callable[[], object]) -> tuple[BaseException | None, float]:
    """Run `call` in a thread; (what it raised, its duration). Fails if it still runs after `seconds`."""
    raised: list[BaseException | None] = [None]

    def run() -> None:
        try:
            call()
        except BaseException as error:
            raised[0] = error

    started = time.monotonic()
    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(seconds)
    assert not worker.is_alive(), f"still waiting for the server after {seconds} s"
    return raised[0], time.monotonic() - started
