"""The local executor: the calling process for one worker, `spawn`ed processes for more.

A worker exits by itself when its driver is gone: a driver killed with `kill -9` never closes the
queue its workers wait on, so each worker watches its parent process (`PARENT_CHECK_S`).
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from pipeline.executors.base import JobFactory, JobFunction

_worker_job: JobFunction | None = None  # the job function of this worker process
PARENT_CHECK_S = 0.5  # how often a worker looks whether its driver still runs
ORPHAN_EXIT_STATUS = 3


def _exit_when_orphaned(parent: int) -> None:
    """Exit this worker process once `parent` is no longer its parent (the driver died)."""
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_S)
    os._exit(ORPHAN_EXIT_STATUS)  # nobody is left to take a result; an episode in flight is abandoned


def _start_worker(factory: JobFactory, parent: int) -> None:
    global _worker_job
    threading.Thread(target=_exit_when_orphaned, args=(parent,), name="parent-watch", daemon=True).start()
    _worker_job = factory()


def _run_in_worker(item: Any) -> Any:
    assert _worker_job is not None, "worker initialiser did not run"
    return _worker_job(item)


class LocalExecutor:
    """Runs items on this machine: in-process with one worker, else in a process pool.

    Worker processes are started with `spawn` (no forked MuJoCo/torch/OpenGL state) and each
    builds its own job state once. At most `workers` items are in flight, so an interrupted run
    loses only those.
    """

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc_info: object) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def run(self, factory: JobFactory, items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """Yield `(index, job(item))` as items finish."""
        if not items:
            return
        if self.workers == 1:
            job = factory()
            for index, item in enumerate(items):
                yield index, job(item)
            return
        yield from self._run_in_pool(factory, items)

    def _run_in_pool(self, factory: JobFactory, items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        pool = self._pool = ProcessPoolExecutor(
            max_workers=min(self.workers, len(items)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_start_worker,
            initargs=(factory, os.getpid()),
        )
        pending: dict[Future, int] = {}  # in flight: future → item index
        queue = iter(enumerate(items))
        submitted = 0

        def submit_next() -> None:
            nonlocal submitted
            for index, item in queue:
                pending[pool.submit(_run_in_worker, item)] = index
                submitted += 1
                return

        try:
            for _ in range(self.workers):
                submit_next()
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    result = future.result()
                    yield pending.pop(future), result
                    submit_next()
        except BrokenProcessPool as error:
            in_flight = ", ".join(repr(items[i]) for i in sorted(pending.values()))
            raise RuntimeError(
                f"a worker process died while running {in_flight}; {len(items) - submitted} more item(s) "
                "not started (results already yielded are kept)"
            ) from error
