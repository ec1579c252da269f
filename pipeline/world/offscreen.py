"""Off-screen rendering that keeps one OpenGL context for all the scenes a process renders.

`mujoco.Renderer` makes a GL context per model, and software GL (Mesa's llvmpipe) takes about
85 ms to set up the render context of a fresh one; a `World` builds a new model at every reset, so
it keeps one `OffscreenRenderer` and gives each scene only a render context and a scene buffer of
its own (about 3 ms). Colour, depth and segmentation images are those of `mujoco.Renderer` (the
tests compare the two pixel for pixel).
"""

from __future__ import annotations

import pipeline.world.gl  # noqa: F401  # isort: skip  (headless GL setup before mujoco)
import mujoco
import numpy as np

# geoms a frame can draw: far above a scene's ~20 (mujoco's default of 10000 takes 25 ms to allocate)
MAX_GEOM = 500


class OffscreenRenderer:
    """Renders the scenes of one model at a time (`bind`) from a named camera, off-screen."""

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        self._gl = mujoco.GLContext(width, height)
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._option = mujoco.MjvOption()
        self._model: mujoco.MjModel | None = None
        self._context: mujoco.MjrContext | None = None
        self._scene: mujoco.MjvScene | None = None

    def bind(self, model: mujoco.MjModel) -> None:
        """Render `model` from now on (its textures and geometry go to the GL context)."""
        self._gl.make_current()
        self._free_context()
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=MAX_GEOM)
        self._model = model

    def rgb(self, data: mujoco.MjData, camera: str) -> np.ndarray:
        """The (height, width, 3) uint8 colour image seen from `camera`."""
        self._draw(data, camera, ids=False)
        image = np.empty((self.height, self.width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(image, None, self._rect, self._context)
        return np.flipud(image).copy()

    def depth(self, data: mujoco.MjData, camera: str) -> np.ndarray:
        """The (height, width) float32 distance in metres along the view axis of `camera`."""
        self._draw(data, camera, ids=True)
        buffer = np.empty((self.height, self.width), dtype=np.float32)
        mujoco.mjr_readPixels(None, buffer, self._rect, self._context)
        extent = self._model.stat.extent
        near = np.float32(self._model.vis.map.znear * extent)
        far = np.float32(self._model.vis.map.zfar * extent)
        # undo the reversed-Z perspective projection in float32 coefficients, as glFrustum has them
        c_coef = np.float32(-0.5) * (-(far + near) / (far - near)) - np.float32(0.5)
        d_coef = np.float32(-0.5) * (-(np.float32(2) * far * near) / (far - near))
        metric = (d_coef / (buffer.astype(np.float64) + c_coef)).astype(np.float32)
        return np.flipud(metric).copy()

    def segmentation(self, data: mujoco.MjData, camera: str) -> np.ndarray:
        """The (height, width, 2) int32 (object id, object type) of every pixel; (-1, -1) where
        nothing is drawn."""
        self._draw(data, camera, ids=True)
        colours = np.empty((self.height, self.width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(colours, None, self._rect, self._context)
        wide = colours.astype(np.uint32)
        segment = wide[..., 0] + wide[..., 1] * (1 << 8) + wide[..., 2] * (1 << 16)
        scene = self._scene
        lookup = np.full((scene.ngeom + 1, 2), -1, dtype=np.int32)  # segment 0 is the background
        for geom in scene.geoms[: scene.ngeom]:
            if geom.segid != -1:
                lookup[geom.segid + 1] = (geom.objid, geom.objtype)
        return np.flipud(lookup[segment]).copy()

    def close(self) -> None:
        """Free the render context and the GL context; the renderer cannot be used afterwards."""
        if self._gl is None:
            return
        self._gl.make_current()
        self._free_context()
        self._gl.free()
        self._gl = None

    def _draw(self, data: mujoco.MjData, camera: str, *, ids: bool) -> None:
        if self._context is None:
            raise RuntimeError("OffscreenRenderer: nothing to render, call bind(model) first")
        self._gl.make_current()
        view = mujoco.MjvCamera()
        view.type = mujoco.mjtCamera.mjCAMERA_FIXED
        view.fixedcamid = self._model.camera(camera).id
        mujoco.mjv_updateScene(
            self._model, data, self._option, None, view, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        # segment colours draw each geom in a flat colour that encodes its id (depth is read
        # from such a render too: more precise far from the camera)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = ids
        self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = ids
        mujoco.mjr_render(self._rect, self._scene, self._context)

    def _free_context(self) -> None:
        if self._context is not None:
            self._context.free()
            self._context = None
            self._scene = None
