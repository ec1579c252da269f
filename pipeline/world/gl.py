"""Headless OpenGL for MuJoCo's offscreen renderer; import before `mujoco`.

- `MUJOCO_GL` defaults to `GL_BACKEND` (EGL; set it to `osmesa` to use OSMesa instead); mujoco
  reads it once, at import.
- Triton (installed with torch) links its own copy of LLVM. Loading it *after* Mesa's llvmpipe
  has started rendering crashes the process (segmentation fault), which happens as soon as torch
  imports its compiler stack (e.g. when an optimiser is built). Loading triton first avoids the
  clash, so this module does it when triton is installed.
"""

from __future__ import annotations

import importlib.util
import os

GL_BACKEND = "egl"
# what a worker process that renders needs before MuJoCo or OpenGL load: head-less rendering, and one
# thread for Mesa's software rasteriser (results must not depend on the number of workers)
RENDERING_ENVIRONMENT = {"MUJOCO_GL": GL_BACKEND, "LP_NUM_THREADS": "1"}

os.environ.setdefault("MUJOCO_GL", GL_BACKEND)

if importlib.util.find_spec("triton") is not None:
    import triton  # noqa: F401
