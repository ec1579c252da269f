"""The executors run a job over items: the same results serially, in processes and on Ray."""

from __future__ import annotations

import os
import random
import sys
import time
from dataclasses import dataclass

import pytest

from pipeline.executors import make_executor
from pipeline.params import RayParams


@dataclass(frozen=True)
class SeededJob:
    """A job factory: per-worker state (its pid, a setup counter) and a seeded computation."""

    salt: int

    def __call__(self):
        state = {"pid": os.getpid(), "setups": 1, "runs": 0}

        def run(seed: int) -> tuple[float, int, int]:
            time.sleep(0.1)  # long enough that every worker gets items
            state["runs"] += 1
            rng = random.Random(seed * 7919 + self.salt)
            return sum(rng.random() for _ in range(2000)), state["pid"], state["runs"]

        return run


@dataclass(frozen=True)
class DyingJob:
    """A job whose worker process exits hard on item 3 (like a segfault in native code)."""

    def __call__(self):
        def run(item: int) -> int:
            if item == 3:
                os._exit(13)
            return item

        return run


def _results(kind: str, workers: int, items: list[int]) -> dict[int, tuple[float, int, int]]:
    with make_executor(kind, workers, RayParams(num_cpus=2)) as executor:
        return dict(executor.run(SeededJob(salt=5), items))


def test_process_pool_gives_the_serial_results_and_reuses_worker_state():
    items = list(range(12))
    serial = _results("local", 1, items)
    parallel = _results("local", 2, items)
    assert sorted(serial) == sorted(parallel) == list(range(12))
    assert {i: v[0] for i, v in serial.items()} == {i: v[0] for i, v in parallel.items()}
    pids = {v[1] for v in parallel.values()}
    assert len(pids) == 2 and os.getpid() not in pids  # two spawned workers ...
    for pid in pids:  # ... each set up once and then reused for all its items
        runs = sorted(v[2] for v in parallel.values() if v[1] == pid)
        assert runs == list(range(1, len(runs) + 1))
    assert {v[1] for v in serial.values()} == {os.getpid()}


def test_one_local_executor_keeps_its_processes_across_runs_and_rebuilds_a_changed_job():
    """Several batches on one executor (the demonstration cells): the same worker processes, the
    job rebuilt for another factory and kept for an equal one, a worker dead in one run replaced
    in the next."""
    with make_executor("local", 2, RayParams()) as executor:
        first = dict(executor.run(SeededJob(salt=5), list(range(6))))
        again = dict(executor.run(SeededJob(salt=5), list(range(6, 12))))
        other = dict(executor.run(SeededJob(salt=6), list(range(6))))
        pids = {v[1] for v in first.values()}
        assert {v[1] for v in again.values()} == {v[1] for v in other.values()} == pids
        for pid in pids:  # an equal factory goes on counting; another one starts again
            assert max(v[2] for v in again.values() if v[1] == pid) > max(
                v[2] for v in first.values() if v[1] == pid
            )
        assert min(v[2] for v in other.values()) == 1
        assert {i: v[0] for i, v in other.items()} != {i: v[0] for i, v in first.items()}
        with pytest.raises(RuntimeError, match="worker process died"):
            dict(executor.run(DyingJob(), list(range(6))))
        assert sorted(dict(executor.run(SeededJob(salt=5), list(range(4))))) == [0, 1, 2, 3]


def test_a_worker_that_dies_is_an_error_naming_the_item():
    with (
        make_executor("local", 2, RayParams()) as executor,
        pytest.raises(RuntimeError, match="worker process died") as raised,
    ):
        dict(executor.run(DyingJob(), list(range(6))))
    assert "3" in str(raised.value).split("while running")[1].split(";")[0]


def test_ray_executor_gives_the_local_results():
    import ray

    # Ray workers cannot import this test module by name: ship its code with the job
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    items = list(range(8))
    local = _results("local", 1, items)
    on_ray = _results("ray", 2, items)
    assert {i: v[0] for i, v in on_ray.items()} == {i: v[0] for i, v in local.items()}
    assert len({v[1] for v in on_ray.values()}) == 2  # two actors, each kept its state
    assert os.getpid() not in {v[1] for v in on_ray.values()}


@pytest.mark.parametrize(
    ("kind", "workers", "message"), [("spark", 2, "generate.executor"), ("local", 0, "at least 1")]
)
def test_bad_executor_settings_name_the_field(kind, workers, message):
    with pytest.raises(ValueError, match=message):
        make_executor(kind, workers, RayParams())
