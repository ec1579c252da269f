"""Vision: from the scene camera's segmentation and RGB renders to unique object names and positions.

The segmentation render plays the part of an object detector (which pixels belong to which
object, and its shape class); the colour name comes from the RGB pixels; objects of the same colour
and shape are told apart by where they appear in the image ("on the left" / "on the right").
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import pipeline.world.gl  # noqa: F401  # isort: skip  (headless GL setup before mujoco)
import mujoco
import numpy as np

# Hue (degrees) of every colour name the world uses; the nearest hue wins.
HUES: dict[str, float] = {
    "red": 0.0,
    "orange": 28.0,
    "yellow": 55.0,
    "green": 125.0,
    "blue": 228.0,
    "purple": 280.0,
}
SHAPES = {int(mujoco.mjtGeom.mjGEOM_BOX): "block", int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder"}


@dataclass(frozen=True)
class Detection:
    """One object seen by the camera."""

    object_id: str
    colour: str
    shape: str
    pixels: int
    image_x: float  # centroid column (pixels from the left)
    position: tuple[float, float, float]  # world frame, from the depth render
    name: str = ""


def colour_name(rgb: np.ndarray) -> str:
    """Name of an RGB colour (0-255) by nearest hue; greys are named by lightness."""
    hue, lightness, saturation = colorsys.rgb_to_hls(*(np.asarray(rgb, float) / 255.0))
    if saturation < 0.2:
        return "white" if lightness > 0.8 else "black" if lightness < 0.2 else "grey"
    degrees = hue * 360.0
    return min(HUES, key=lambda name: min(abs(degrees - HUES[name]), 360.0 - abs(degrees - HUES[name])))


def _unproject(model: mujoco.MjModel, data: mujoco.MjData, camera: str, depth: np.ndarray, mask: np.ndarray):
    """World points of the masked pixels of a depth image rendered from `camera`."""
    cam = model.camera(camera)
    height, width = depth.shape
    focal = 0.5 * height / np.tan(np.deg2rad(cam.fovy[0]) / 2.0)
    rows, cols = np.nonzero(mask)
    z = depth[rows, cols]
    local = np.stack(
        [(cols + 0.5 - width / 2) / focal * z, -(rows + 0.5 - height / 2) / focal * z, -z], axis=1
    )
    rotation = data.cam_xmat[cam.id].reshape(3, 3)
    return data.cam_xpos[cam.id] + local @ rotation.T


def detect(
    model: mujoco.MjModel, data: mujoco.MjData, renderer: mujoco.Renderer, camera: str, object_ids: list[str]
) -> tuple[list[Detection], np.ndarray]:
    """Detect the objects in the camera view; returns detections (in `object_ids` order) and the RGB frame."""
    renderer.update_scene(data, camera=camera)
    rgb = renderer.render().copy()
    renderer.enable_segmentation_rendering()
    renderer.update_scene(data, camera=camera)
    segmentation = renderer.render().copy()
    renderer.disable_segmentation_rendering()
    renderer.enable_depth_rendering()
    renderer.update_scene(data, camera=camera)
    depth = renderer.render().copy()
    renderer.disable_depth_rendering()
    is_geom = segmentation[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
    detections = []
    for object_id in object_ids:
        geom = model.geom(f"{object_id}_geom")
        mask = is_geom & (segmentation[..., 0] == geom.id)
        if not mask.any():
            raise RuntimeError(f"vision: object {object_id} is not visible from camera {camera!r}")
        points = _unproject(model, data, camera, depth, mask)
        detections.append(
            Detection(
                object_id=object_id,
                colour=colour_name(np.median(rgb[mask], axis=0)),
                shape=SHAPES.get(int(geom.type[0]), "object"),
                pixels=int(mask.sum()),
                image_x=float(np.nonzero(mask)[1].mean()),
                position=(float(points[:, 0].mean()), float(points[:, 1].mean()), float(points[:, 2].max())),
            )
        )
    return name_detections(detections), rgb


def name_detections(detections: list[Detection]) -> list[Detection]:
    """Unique display names: '<colour> <shape>', and 'on the left/right' ('in the middle') for look-alikes."""
    named = []
    for det in detections:
        same = sorted(
            (d for d in detections if (d.colour, d.shape) == (det.colour, det.shape)), key=lambda d: d.image_x
        )
        base = f"{det.colour} {det.shape}"
        if len(same) == 1:
            name = base
        elif det is same[0]:
            name = f"{base} on the left"
        elif det is same[-1]:
            name = f"{base} on the right"
        else:
            name = f"{base} in the middle"
        named.append(Detection(**{**det.__dict__, "name": name}))
    return named
