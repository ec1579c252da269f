"""The local executor: the calling process for one worker, `spawn`ed processes for more.

The processes outlive one `run`: a caller with several batches (one per demonstration cell) keeps
one executor and pays for the processes' start (imports, torch) once. Every item travels with its
job factory; a worker builds the job when the factory differs from its last one.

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

_worker_job: tuple[JobFactory, JobFunction] | None = None  # this worker's job and its factory
PARENT_CHECK_S = 0.5  # how often a worker looks whether its driver still runs
ORPHAN_EXIT_STATUS = 3


def _exit_when_orphaned(parent: int) -> None:
    """Exit this worker process once `parent` is no longer its parent (the driver died)."""
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_S)
    os._exit(ORPHAN_EXIT_STATUS)  # nobody is left to take a result; an episode in flight is abandoned


def _start_worker(parent: int) -> None:
    threading.Thread(target=_exit_when_orphaned, args=(parent,), name="parent-watch", daemon=True).start()


def _run_in_worker(factory: JobFactory, item: Any) -> Any:
    """Run `item` with the job of `factory`, built on its first item here (the previous job, of
    another factory, is closed first if it can be)."""
    global _worker_job
    if _worker_job is None or _worker_job[0] != factory:
        if _worker_job is not None and callable(close := getattr(_worker_job[1], "close", None)):
            close()
        _worker_job = (factory, factory())
    return _worker_job[1](item)


class LocalExecutor:
    """Runs items on this machine: in-process with one worker, else in a process pool.

    Worker processes are started with `spawn` (no forked MuJoCo/torch/OpenGL state), once for
    every `run` until the executor exits, and each builds its job state once per factory. At most
    `workers` items are in flight, so an interrupted run loses only those.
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
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_start_worker,
                initargs=(os.getpid(),),
            )
        pool = self._pool
        pending: dict[Future, int] = {}  # in flight: future → item index
        queue = iter(enumerate(items))
        submitted = 0

        def submit_next() -> None:
            nonlocal submitted
            for index, item in queue:
                pending[pool.submit(_run_in_worker, factory, item)] = index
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
            pool.shutdown(wait=False)
            self._pool = None  # a later run starts new processes
            in_flight = ", ".join(repr(items[i]) for i in sorted(pending.values()))
            raise RuntimeError(
                f"a worker process died while running {in_flight}; {len(items) - submitted} more item(s) "
                "not started (results already yielded are kept)"
            ) from error
        finally:  # a caller that stops early leaves no queued item of this run behind
            for future in pending:
                future.cancel()
