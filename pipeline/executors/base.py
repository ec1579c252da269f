"""What every executor does: run one job function over many items, in worker processes.

A *job factory* is a picklable callable run once per worker; it returns the function that runs
one item in that worker (so a worker builds its expensive state — a MuJoCo world, a model —
once and reuses it). Executors yield `(index, result)` pairs as items finish, in any order.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any, Protocol

JobFunction = Callable[[Any], Any]
JobFactory = Callable[[], JobFunction]
# One thread per numerical library (BLAS, OpenMP) in every worker, so that workers do not compete
# for cores and thread counts — hence results — are the same whatever the number of workers. A
# caller adds what its jobs need (`prepare_worker_environment(extra)`).
WORKER_ENVIRONMENT = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


def prepare_worker_environment(extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """Apply WORKER_ENVIRONMENT and `extra` to this process (values already set win); return what
    is in effect, which executors forward to their workers.

    Call before the heavy libraries are imported: spawned local workers inherit it, Ray actors
    receive it through their runtime environment.
    """
    wanted = {**WORKER_ENVIRONMENT, **(extra or {})}
    for name, value in wanted.items():
        os.environ.setdefault(name, value)
    return {name: os.environ[name] for name in wanted}


class Executor(Protocol):
    """Runs a job over items; a context manager that releases its workers on exit."""

    workers: int

    def run(self, factory: JobFactory, items: Sequence[Any]) -> Iterator[tuple[int, Any]]: ...

    def __enter__(self) -> Executor: ...

    def __exit__(self, *exc_info: object) -> None: ...
