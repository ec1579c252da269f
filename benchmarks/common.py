"""What the benchmarks share: timing, and the scripted episode they (and the tests) record."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

from pipeline.types import Scene

T = TypeVar("T")


@dataclass(frozen=True)
class Measured(Generic[T]):
    """What an action returned, and how long it took: wall seconds and CPU seconds of this process
    (CPU time is what other work on a shared machine does not skew)."""

    value: T
    wall_s: float
    cpu_s: float


def measure(action: Callable[[], T]) -> Measured[T]:
    """Run `action` once, timed."""
    wall, cpu = time.perf_counter(), time.process_time()
    value = action()
    return Measured(value, time.perf_counter() - wall, time.process_time() - cpu)


def timed(label: str, action: Callable[[], T]) -> T:
    """Run `action`, print how long it took under `label`, return its value."""
    measured = measure(action)
    print(f"{label}: {measured.wall_s:.1f} s")
    return measured.value


def every_skill_script(scene: Scene) -> list[str]:
    """Agent lines that knock on, touch and weigh one object each (in scene order), pick up the
    target and explain: an episode with every kind of recorded message, LLM calls included."""
    names = scene.names
    return [
        f"> robot.knock_on({names[0]})",
        f"> robot.touch({names[1 % len(names)]})",
        f"> robot.weigh({names[2 % len(names)]})",
        f"> robot.pick_up({scene.by_id(scene.target_id).name})",
        "The knock sounded like the material I was asked for.",
    ]
