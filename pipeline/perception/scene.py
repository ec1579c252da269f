"""What the agent is shown of a new scene: the world's sampled scenario, named through vision."""

from __future__ import annotations

from pipeline.perception.vision import detect
from pipeline.types import CameraFrame, Scene, SceneObject
from pipeline.world.world import World


def observe_scene(world: World, seed: int) -> tuple[Scene, CameraFrame]:
    """Reset `world` to the scenario of `seed` and describe it: the Scene and the frame it was seen in."""
    scenario = world.reset(seed)
    view = world.camera_view()
    truths = {spec.object_id: spec for spec in scenario.objects}
    objects = tuple(
        SceneObject(
            object_id=det.object_id,
            name=det.name,
            colour=det.colour,
            shape=truths[det.object_id].shape,
            position=det.position,
            truth=truths[det.object_id].truth,
        )
        for det in detect(view)
    )
    scene = Scene(
        seed=int(seed),
        instruction=scenario.instruction,
        target_material=scenario.target_material,
        target_id=scenario.target_id,
        objects=objects,
        mjcf=world.mjcf,
        robot=world.robot_description(),
        frame=view.frame,
    )
    return scene, view.frame
