"""Scenario sampling: materials, colours, shapes, placement of 2-4 objects, determinism."""

from __future__ import annotations

import hashlib
import itertools

import numpy as np
import pytest

from pipeline.params import ParamsError, params_from_mapping
from pipeline.perception.vision import Detection, name_detections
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


@pytest.mark.parametrize("count", [2, 3, 4])
def test_scenes_of_two_three_and_four_objects(count):
    distractors = []
    for seed in range(200):
        scenario = sample_scenario(seed, 0.0, count)
        materials = [o.truth.material for o in scenario.objects]
        assert len(scenario.objects) == count and materials.count(scenario.target_material) == 1
        assert [o.object_id for o in scenario.objects] == [f"obj{i}" for i in range(count)]
        xy = [np.array(o.xy) for o in scenario.objects]
        assert all(np.linalg.norm(a - b) >= MIN_SPACING - 1e-4 for a, b in itertools.combinations(xy, 2))
        distractors += [m for m in materials if m != scenario.target_material]
    assert set(distractors) == set(MATERIALS)
    with pytest.raises(ValueError, match=r"world\.objects"):
        sample_scenario(1, 0.0, 5)


# sha256 of repr(sample_scenario(seed)) for seeds 1000..1099, made by the sampler before the object
# count was a parameter: the default 3-object scenes must stay the same for the same seeds
SCENES_BEFORE_OBJECT_COUNT = "35aea9b746e0195fe85f6fe1cf7a20accc893eabda92ac965d82e963b9a33944"


def test_three_object_scenes_are_those_of_before():
    scenes = "\n".join(repr(sample_scenario(seed, 0.0, 3)) for seed in range(1000, 1100))
    assert hashlib.sha256(scenes.encode()).hexdigest() == SCENES_BEFORE_OBJECT_COUNT


def test_world_objects_parameter_is_validated():
    document = {"seed": 1, "audio": {"source": "clips", "test_source": "test-clips"}}
    assert params_from_mapping(document).world.objects == 3
    assert params_from_mapping({**document, "world": {"objects": 4}}).world.objects == 4
    with pytest.raises(ParamsError, match=r"world\.objects must be 2, 3 or 4"):
        params_from_mapping({**document, "world": {"objects": 5}})


def test_four_look_alikes_get_unique_places_in_their_names():
    def seen(x: float) -> Detection:
        return Detection(
            object_id=str(x), colour="red", shape="block", pixels=100, image_x=x, position=(0, 0, 0)
        )

    four = [d.name for d in name_detections([seen(x) for x in (40, 10, 30, 20)])]
    assert four == [
        "red block on the right",
        "red block on the left",
        "red block second from the right",
        "red block second from the left",
    ]
    three = [d.name for d in name_detections([seen(x) for x in (40, 10, 30)])]
    assert three == ["red block on the right", "red block on the left", "red block in the middle"]
