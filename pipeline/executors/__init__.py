"""Running many independent jobs: in local worker processes or on a Ray cluster.

`make_executor(kind, workers, ray, environment)` picks an implementation from `EXECUTORS`;
`generate.executor` in params.yaml names one of them. The executors know nothing of the jobs they
run: what a job's workers need in their environment comes with the call.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from pipeline.executors.base import Executor
from pipeline.executors.local import LocalExecutor
from pipeline.executors.ray_cluster import RayExecutor
from pipeline.params import RayParams

EXECUTORS: dict[str, Callable[[int, RayParams, Mapping[str, str]], Executor]] = {
    "local": lambda workers, _ray, _environment: LocalExecutor(workers),  # workers inherit this process's
    "ray": lambda workers, ray, environment: RayExecutor(
        workers, address=ray.address, num_cpus=ray.num_cpus, environment=environment
    ),
}


def make_executor(
    kind: str, workers: int, ray: RayParams, environment: Mapping[str, str] | None = None
) -> Executor:
    """The executor named `kind` ('local' or 'ray') with `workers` parallel workers, whose workers
    get `environment` besides the executors' own (`prepare_worker_environment`)."""
    if kind not in EXECUTORS:
        raise ValueError(f"generate.executor must be one of {', '.join(EXECUTORS)}, got {kind!r}")
    if workers < 1:
        raise ValueError(f"generate.workers must be at least 1, got {workers}")
    return EXECUTORS[kind](workers, ray, environment or {})
