"""What every executor does: run one job function over many items, in worker processes.

A *job factory* is a picklable callable run once per worker; it returns the function that runs
one item in that worker (so a worker builds its expensive state — a MuJoCo world, a model —
once and reuses it). Executors yield `(index, result)` pairs as items finish, in any order.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol

from pipeline.world.gl import GL_BACKEND

JobFunction = Callable[[Any], Any]
JobFactory = Callable[[], JobFunction]
# Set in every worker before numpy, MuJoCo or OpenGL load: head-less rendering, and one thread per
# library (BLAS, OpenMP, Mesa's software rasteriser) so that workers do not compete for cores and
# thread counts — hence results — are the same whatever the number of workers.
WORKER_ENVIRONMENT = {
    "MUJOCO_GL": GL_BACKEND,
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "LP_NUM_THREADS": "1",
}


def prepare_worker_environment() -> dict[str, str]:
    """Apply WORKER_ENVIRONMENT to this process (values already set win); return what is in effect.

    Call before the heavy libraries are imported: spawned local workers inherit it, Ray actors
    receive it through their runtime environment.
    """
    for name, value in WORKER_ENVIRONMENT.items():
        os.environ.setdefault(name, value)
    return {name: os.environ[name] for name in WORKER_ENVIRONMENT}


class Executor(Protocol):
    """Runs a job over items; a context manager that releases its workers on exit."""

    workers: int

    def run(self, factory: JobFactory, items: Sequence[Any]) -> Iterator[tuple[int, Any]]: ...

    def __enter__(self) -> Executor: ...

    def __exit__(self, *exc_info: object) -> None: ...
