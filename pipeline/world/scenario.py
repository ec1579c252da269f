"""Sampling one scenario from a seed: materials, colours, shapes, placement of 2, 3 or 4 objects."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from pipeline.types import GroundTruth
from pipeline.world.materials import MATERIALS, material, sample_truth

OBJECT_HALF_SIZE = 0.02  # every object is 4 cm wide and tall
# Region of the table in front of the arm where objects are placed (world x, y in metres).
PLACE_X = (0.34, 0.50)
PLACE_Y = (-0.17, 0.17)
MIN_SPACING = 0.10  # centre distance that leaves room for the open gripper between objects


@dataclass(frozen=True)
class ObjectSpec:
    """One object to build into the MJCF: identity, look, pose and hidden truth."""

    object_id: str
    colour: str
    shape: Literal["block", "cylinder"]
    xy: tuple[float, float]
    half_size: float
    truth: GroundTruth


@dataclass(frozen=True)
class Scenario:
    """The sampled scenario: instruction, target and the objects (in id order)."""

    seed: int
    target_material: str
    target_id: str
    objects: tuple[ObjectSpec, ...]

    @property
    def instruction(self) -> str:
        return f"pick up the {self.target_material} block"


def scenario_rng(seed: int) -> np.random.Generator:
    """The random stream scenario sampling uses (independent of the sensor-noise streams)."""
    return np.random.default_rng([int(seed), 0])


OBJECT_COUNTS = (2, 3, 4)


def sample_materials(rng: np.random.Generator, count: int = 3) -> tuple[str, list[str]]:
    """Target material and the `count` object materials in object order (target at a random slot;
    the distractors drawn with replacement from the other materials)."""
    if count not in OBJECT_COUNTS:
        raise ValueError(f"world.objects must be one of {OBJECT_COUNTS}, got {count}")
    names = list(MATERIALS)
    target = names[int(rng.integers(len(names)))]
    others = [m for m in names if m != target]
    distractors = [others[int(i)] for i in rng.integers(len(others), size=count - 1)]
    ordered = [target, *distractors]
    order = rng.permutation(count)
    return target, [ordered[int(i)] for i in order]


def sample_positions(
    rng: np.random.Generator, count: int, max_tries: int = 10_000
) -> list[tuple[float, float]]:
    """`count` object centres inside the placement region, pairwise at least MIN_SPACING apart."""
    placed: list[np.ndarray] = []
    for _ in range(max_tries):
        xy = np.array([rng.uniform(*PLACE_X), rng.uniform(*PLACE_Y)])
        if all(np.linalg.norm(xy - p) >= MIN_SPACING for p in placed):
            placed.append(xy)
            if len(placed) == count:
                return [(round(float(p[0]), 4), round(float(p[1]), 4)) for p in placed]
    raise RuntimeError(f"could not place {count} objects {MIN_SPACING} m apart in {PLACE_X} x {PLACE_Y}")


def sample_scenario(seed: int, cylinder_fraction: float = 0.0, objects: int = 3) -> Scenario:
    """The scenario of `seed` with `objects` objects: everything random about a scene comes from this
    one draw (3 objects: the same scenes for the same seeds as before the count was a parameter)."""
    if not 0.0 <= cylinder_fraction <= 1.0:
        raise ValueError(f"world.cylinder_fraction must be in [0, 1], got {cylinder_fraction}")
    rng = scenario_rng(seed)
    target, materials = sample_materials(rng, objects)
    positions = sample_positions(rng, len(materials))
    objects = []
    target_slots = [i for i, m in enumerate(materials) if m == target]
    for i, (name, xy) in enumerate(zip(materials, positions, strict=True)):
        colours = material(name).colours
        objects.append(
            ObjectSpec(
                object_id=f"obj{i}",
                colour=colours[int(rng.integers(len(colours)))],
                shape="cylinder" if rng.random() < cylinder_fraction else "block",
                xy=xy,
                half_size=OBJECT_HALF_SIZE,
                truth=sample_truth(name, rng),
            )
        )
    return Scenario(
        seed=int(seed), target_material=target, target_id=f"obj{target_slots[0]}", objects=tuple(objects)
    )
