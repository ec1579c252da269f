"""The scene camera as a sensor: segmentation and depth renders → each object's pixels and world points."""

from __future__ import annotations

import pipeline.world.gl  # noqa: F401  # isort: skip  (headless GL setup before mujoco)
import mujoco
import numpy as np

from pipeline.world.offscreen import OffscreenRenderer


def _unproject(
    model: mujoco.MjModel, data: mujoco.MjData, camera: str, depth: np.ndarray, mask: np.ndarray
) -> np.ndarray:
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


def object_pixels(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    renderer: OffscreenRenderer,
    camera: str,
    object_ids: list[str],
) -> list[tuple[np.ndarray, np.ndarray]]:
    """(pixel mask, world points) of each object (in `object_ids` order) as seen from `camera`."""
    segmentation = renderer.segmentation(data, camera)
    depth = renderer.depth(data, camera)
    is_geom = segmentation[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
    seen = []
    for object_id in object_ids:
        mask = is_geom & (segmentation[..., 0] == model.geom(f"{object_id}_geom").id)
        if not mask.any():
            raise RuntimeError(f"camera {camera!r}: object {object_id} is not visible")
        seen.append((mask, _unproject(model, data, camera, depth, mask)))
    return seen
