"""Headless rendering: the world renders camera frames without a display."""

from __future__ import annotations

import os
import subprocess
import sys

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
