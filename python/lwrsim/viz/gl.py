"""Which OpenGL MuJoCo renders with. MuJoCo picks its backend once, when it is
first imported, from MUJOCO_GL; lwrsim sets a headless one where there is no
display (EGL, through the GPU's driver or Mesa, else OSMesa) and leaves any
choice the user made alone."""

from __future__ import annotations

import ctypes.util
import os
import sys


def choose_gl() -> None:
    if "mujoco" in sys.modules or os.environ.get("MUJOCO_GL") or sys.platform != "linux":
        return
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return
    gl = "egl" if ctypes.util.find_library("EGL") else "osmesa"
    os.environ["MUJOCO_GL"] = gl
    os.environ.setdefault("PYOPENGL_PLATFORM", gl)
