"""The Ray executor: one actor per worker on a local Ray or an existing cluster.

`address=None` starts a local Ray with `num_cpus` CPUs; "auto" or "ray://host:port" joins a
cluster. Every node must see the repository at the same path as the driver (shared filesystem
or a checkout with `dvc pull`): actors change to the driver's working directory.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

from pipeline.executors.base import JobFactory, prepare_worker_environment

_FORWARDED_ENV = ("OPENAI_BASE_URL", "OPENAI_API_KEY")  # besides the worker environment


class _Worker:
    """Holds one worker's job function; becomes a Ray actor class in RayExecutor."""

    def __init__(self, factory: JobFactory, working_dir: str) -> None:
        if not os.path.isdir(working_dir):
            raise FileNotFoundError(
                f"Ray worker on {os.uname().nodename}: repository folder {working_dir} not found "
                "(every node needs the repository at the driver's path)"
            )
        os.chdir(working_dir)
        self._job = factory()

    def run(self, index: int, item: Any) -> tuple[int, Any]:
        return index, self._job(item)


class RayExecutor:
    """Runs items on Ray actors (one CPU each); yields results as they finish."""

    def __init__(
        self,
        workers: int,
        address: str | None = None,
        num_cpus: int | None = None,
        environment: Mapping[str, str] | None = None,
    ) -> None:
        self.workers = workers
        self.address = address
        self.num_cpus = num_cpus
        self.environment = dict(environment or {})
        self._started_here = False

    def __enter__(self) -> RayExecutor:
        import ray

        env = prepare_worker_environment(self.environment)
        env.update({name: os.environ[name] for name in _FORWARDED_ENV if name in os.environ})
        if not ray.is_initialized():
            ray.init(
                address=self.address,
                num_cpus=self.num_cpus if self.address is None else None,
                include_dashboard=False,
                log_to_driver=True,
                runtime_env={"env_vars": env},
            )
            self._started_here = True
        return self

    def __exit__(self, *exc_info: object) -> None:
        import ray

        if self._started_here:
            ray.shutdown()
            self._started_here = False

    def run(self, factory: JobFactory, items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """Yield `(index, job(item))` as items finish on the actors."""
        import ray
        from ray.util import ActorPool

        if not items:
            return
        actor_class = ray.remote(num_cpus=1)(_Worker)
        cpus = int(ray.cluster_resources().get("CPU", 1))  # more actors than CPUs would never start
        count = max(1, min(self.workers, len(items), cpus))
        actors = [actor_class.remote(factory, os.getcwd()) for _ in range(count)]
        try:
            pool = ActorPool(actors)
            yield from pool.map_unordered(lambda actor, job: actor.run.remote(*job), list(enumerate(items)))
        except ray.exceptions.RayActorError as error:
            raise RuntimeError(f"a Ray worker died ({error}); results already yielded are kept") from error
        finally:
            for actor in actors:
                ray.kill(actor)
