"""Running many independent jobs: in local worker processes or on a Ray cluster.

`make_executor(kind, workers, ray)` picks an implementation from `EXECUTORS`; `generate.executor`
in params.yaml names one of them.
"""

from __future__ import annotations

from collections.abc import Callable

from pipeline.executors.base import Executor
from pipeline.executors.local import LocalExecutor
from pipeline.executors.ray_cluster import RayExecutor
from pipeline.params import RayParams

EXECUTORS: dict[str, Callable[[int, RayParams], Executor]] = {
    "local": lambda workers, _ray: LocalExecutor(workers),
    "ray": lambda workers, ray: RayExecutor(workers, address=ray.address, num_cpus=ray.num_cpus),
}


def make_executor(kind: str, workers: int, ray: RayParams) -> Executor:
    """The executor named `kind` ('local' or 'ray') with `workers` parallel workers."""
    if kind not in EXECUTORS:
        raise ValueError(f"generate.executor must be one of {', '.join(EXECUTORS)}, got {kind!r}")
    if workers < 1:
        raise ValueError(f"generate.workers must be at least 1, got {workers}")
    return EXECUTORS[kind](workers, ray)
