"""Vision: colour names from pixels, unique names with left/right, positions, unknown names."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pipeline.params import load_params
from pipeline.perception.scene import observe_scene
from pipeline.perception.vision import Detection, colour_name, name_detections
from pipeline.world.materials import COLOUR_RGBA
from pipeline.world.scenario import sample_scenario
from pipeline.world.world import World


def test_every_world_colour_is_named_back():
    for name, rgba in COLOUR_RGBA.items():
        assert colour_name(np.array(rgba[:3]) * 255) == name
        assert colour_name(np.array(rgba[:3]) * 160) == name  # in shade
    assert colour_name(np.array([128, 128, 128])) == "grey"


def _det(object_id, colour, x, shape="block"):
    return Detection(
        object_id=object_id, colour=colour, shape=shape, pixels=100, image_x=x, position=(0, 0, 0)
    )


def test_duplicate_colours_get_left_and_right():
    names = [
        d.name
        for d in name_detections([_det("a", "yellow", 200), _det("b", "blue", 50), _det("c", "yellow", 80)])
    ]
    assert names == ["yellow block on the right", "blue block", "yellow block on the left"]
    triple = [
        d.name for d in name_detections([_det("a", "red", 3), _det("b", "red", 1), _det("c", "red", 2)])
    ]
    assert triple == ["red block on the right", "red block on the left", "red block in the middle"]
    mixed = [d.name for d in name_detections([_det("a", "red", 3), _det("b", "red", 1, "cylinder")])]
    assert mixed == ["red block", "red cylinder"]


@pytest.fixture(scope="module")
def world(repo_root):
    world = World(load_params(repo_root / "params.yaml").world, render=False)
    yield world
    world.close()


def test_rendered_scenes_are_named_by_their_true_colours(world):
    for seed in range(4):
        scene, _ = observe_scene(world, seed)
        scenario = sample_scenario(seed)
        for obj, spec in zip(scene.objects, scenario.objects, strict=True):
            assert obj.colour == spec.colour
            assert obj.name.startswith(f"{spec.colour} block")
            # depth-based position: within 2 cm of the object's centre in the table plane
            assert np.hypot(obj.position[0] - spec.xy[0], obj.position[1] - spec.xy[1]) < 0.02
        assert len(set(scene.names)) == 3


def test_duplicate_colours_in_a_rendered_scene(world):
    seed = next(s for s in range(500) if len({o.colour for o in sample_scenario(s).objects}) == 2)
    scene, _ = observe_scene(world, seed)
    pair = [o for o in scene.objects if "on the" in o.name]
    assert len(pair) == 2
    left = next(o for o in pair if o.name.endswith("on the left"))
    right = next(o for o in pair if o.name.endswith("on the right"))
    # the camera looks back at the arm: image right is world +y
    assert left.position[1] < right.position[1]
    assert scene.by_name(left.name) is left


def test_unknown_object_name_lists_the_valid_names(world):
    scene, _ = observe_scene(world, 2)
    with pytest.raises(KeyError) as error:
        scene.by_name("pink block")
    for name in scene.names:
        assert name in str(error.value)


def test_cylinders_are_detected_touched_and_weighed(repo_root):
    params = replace(load_params(repo_root / "params.yaml").world, cylinder_fraction=1.0)
    seed = next(s for s in range(100) if len({o.truth.soft for o in sample_scenario(s, 1.0).objects}) == 2)
    world = World(params, render=False)
    scene, _ = observe_scene(world, seed)
    assert all(o.shape == "cylinder" and " cylinder" in o.name for o in scene.objects)
    stiffness = {True: [], False: []}
    for obj in scene.objects:
        touch = world.execute("touch", obj.object_id)
        weigh = world.execute("weigh", obj.object_id)
        assert touch.motion_ok and weigh.motion_ok
        stiffness[obj.truth.soft].append(touch.readings.stiffness)
        assert weigh.readings.mass_g == pytest.approx(obj.truth.mass_kg * 1000, rel=0.05)
    assert max(stiffness[True]) < 1000.0 < min(stiffness[False])
    world.close()
