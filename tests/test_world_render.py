"""Headless rendering: the world renders camera frames without a display."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

SCRIPT = """
from pipeline.params import load_params
from pipeline.perception.scene import observe_scene
from pipeline.world.world import World
world = World(load_params("params.yaml").world, render=True)
scene, scene_frame = observe_scene(world, 8)
frame = world.render()
assert frame.rgb.shape == (240, 320, 3) and frame.rgb.dtype.name == "uint8", frame.rgb.shape
assert frame.rgb.std() > 10, "blank frame"
assert (scene_frame.rgb == frame.rgb).mean() > 0.99, "same view before any motion"
result = world.execute("knock_on", scene.objects[0].object_id)
assert len(result.frames) == 1 and result.frames[0].time == result.t_end
print("rendered", os.environ.get("MUJOCO_GL"))
"""


def test_rendering_without_a_display(repo_root):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MUJOCO_GL"] = "egl"
    done = subprocess.run(
        [sys.executable, "-c", "import os\n" + SCRIPT],
        cwd=repo_root,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "rendered egl" in done.stdout


def test_the_offscreen_renderer_draws_what_mujocos_renderer_draws_across_scenes():
    """One GL context for every scene (a new model each reset): colour, segmentation and depth as
    `mujoco.Renderer` makes them with a context of its own, scene after scene."""
    import mujoco
    import numpy as np

    from pipeline.params import load_params
    from pipeline.world.mjcf import CAMERA
    from pipeline.world.world import World

    world = World(load_params("params.yaml").world, render=True)
    for seed in (3, 4):
        world.reset(seed)
        world.execute("weigh", world.scenario.objects[0].object_id)  # the arm and an object moved
        ours = world._require_renderer()
        with mujoco.Renderer(world.model, ours.height, ours.width) as theirs:
            theirs.update_scene(world.data, camera=CAMERA)
            assert np.array_equal(ours.rgb(world.data, CAMERA), theirs.render())
            theirs.enable_segmentation_rendering()
            segmentation = ours.segmentation(world.data, CAMERA)
            assert np.array_equal(segmentation, theirs.render())
            assert len(np.unique(segmentation[..., 0])) > 5  # table, arm links, objects, background
            theirs.disable_segmentation_rendering()
            theirs.enable_depth_rendering()
            depth = ours.depth(world.data, CAMERA)
            assert np.array_equal(depth, theirs.render())
            assert 0.3 < float(np.median(depth)) < 3.0  # metres from the camera
    world.close()
    with pytest.raises(RuntimeError, match=r"call World\.reset first"):
        world.render()
