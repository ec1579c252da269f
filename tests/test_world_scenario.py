"""Scenario sampling (DESIGN.md §4): materials, colours, shapes, placement, determinism."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from pipeline.world.materials import MATERIALS, material, sample_truth
from pipeline.world.scenario import MIN_SPACING, PLACE_X, PLACE_Y, sample_scenario

SEEDS = range(300)


@pytest.fixture(scope="module")
def scenarios():
    return [sample_scenario(seed) for seed in SEEDS]


def test_target_and_distractors_follow_the_paper(scenarios):
    distractor_pairs_equal = 0
    targets = set()
    for scenario in scenarios:
        materials = [o.truth.material for o in scenario.objects]
        assert len(materials) == 3
        assert materials.count(scenario.target_material) == 1
        target = next(o for o in scenario.objects if o.object_id == scenario.target_id)
        assert target.truth.material == scenario.target_material
        distractors = [m for m in materials if m != scenario.target_material]
        assert all(m in MATERIALS for m in distractors)
        distractor_pairs_equal += distractors[0] == distractors[1]
        targets.add(scenario.target_material)
        assert scenario.instruction == f"pick up the {scenario.target_material} block"
    assert targets == set(MATERIALS)
    # drawn with replacement from four: about a quarter of the pairs repeat a material
    assert 0.1 < distractor_pairs_equal / len(scenarios) < 0.45


def test_colours_are_those_allowed_for_each_material(scenarios):
    seen = {name: set() for name in MATERIALS}
    for scenario in scenarios:
        for obj in scenario.objects:
            assert obj.colour in material(obj.truth.material).colours
            seen[obj.truth.material].add(obj.colour)
    assert seen["metal"] == {"yellow", "orange"}
    assert seen["glass"] == {"red", "blue", "yellow", "green"}
    assert len(seen["ceramic"]) == 6


def test_objects_do_not_overlap_and_lie_on_the_table(scenarios):
    for scenario in scenarios:
        xy = [np.array(o.xy) for o in scenario.objects]
        for a, b in itertools.combinations(xy, 2):
            assert np.linalg.norm(a - b) >= MIN_SPACING - 1e-4
        for p in xy:
            assert PLACE_X[0] <= p[0] <= PLACE_X[1] and PLACE_Y[0] <= p[1] <= PLACE_Y[1]


def test_same_seed_same_scenario_and_different_seeds_differ():
    assert sample_scenario(42) == sample_scenario(42)
    assert len({sample_scenario(s).objects for s in range(20)}) == 20


def test_cylinder_fraction_sets_the_shapes():
    assert all(o.shape == "block" for s in range(30) for o in sample_scenario(s, 0.0).objects)
    assert all(o.shape == "cylinder" for s in range(30) for o in sample_scenario(s, 1.0).objects)
    mixed = [o.shape for s in range(60) for o in sample_scenario(s, 0.5).objects]
    assert 0.3 < mixed.count("cylinder") / len(mixed) < 0.7
    with pytest.raises(ValueError, match="cylinder_fraction"):
        sample_scenario(1, 1.5)


def test_material_truths_follow_table_1():
    rng = np.random.default_rng(0)
    for name, row in MATERIALS.items():
        truths = [sample_truth(name, rng) for _ in range(200)]
        masses = np.array([t.mass_kg * 1000 for t in truths])
        assert masses.min() >= row.mass_g * (1 - row.mass_spread) - 1e-9
        assert masses.max() <= row.mass_g * (1 + row.mass_spread) + 1e-9
        assert masses.std() > 0
        softness = {t.soft for t in truths}
        expected = {"fibre": {True}, "plastic": {True, False}}.get(name, {False})
        assert softness == expected
    assert MATERIALS["metal"].effusivity > MATERIALS["glass"].effusivity > MATERIALS["fibre"].effusivity
    with pytest.raises(KeyError, match="known: metal"):
        material("wood")
