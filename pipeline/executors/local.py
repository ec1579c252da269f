"""The local executor: the calling process for one worker, `spawn`ed processes for more."""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from pipeline.executors.base import JobFactory, JobFunction

_worker_job: JobFunction | None = None  # the job function of this worker process


def _start_worker(factory: JobFactory) -> None:
    global _worker_job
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
            initargs=(factory,),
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
