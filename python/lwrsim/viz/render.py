"""Offscreen frames of a run with MuJoCo's renderer: the measured arm solid, the
reference arm as a translucent ghost (the same model posed by a second MjData,
its geoms added to the scene), the tool path as a trace, a camera that frames
the whole motion, and the time and tracking error written on the frame."""

from __future__ import annotations

import os
import sys

import numpy as np

from ..errors import LwrsimError
from .frames import frame_origins
from .gl import choose_gl

GHOST_RGBA = (0.3, 0.6, 1.0, 0.2)
GHOST_INFLATE = 1.15
TRACE_REF_RGBA = (0.35, 0.65, 1.0, 0.9)
TRACE_RGBA = (0.9, 0.15, 0.1, 1.0)
MAX_TRACE_SEGMENTS = 150  # per path: each line is one draw call


class RenderError(LwrsimError, RuntimeError):
    """No OpenGL for offscreen rendering, or a frame that cannot be drawn."""


def _gl_help(error: Exception) -> str:
    backend = os.environ.get("MUJOCO_GL", "glfw (default)")
    return (
        f"no OpenGL for offscreen rendering (MUJOCO_GL={backend}): {error}. On a headless Linux machine install "
        "EGL or OSMesa (Debian: apt-get install libegl1 libgl1-mesa-dri, or libosmesa6) and set MUJOCO_GL=egl "
        "or MUJOCO_GL=osmesa before Python starts (MuJoCo picks its backend when it is first imported); "
        "`lwrsim report RUN_DIR` needs no OpenGL"
    )


def _framing(points: np.ndarray, fovy_deg: float, aspect: float, azimuth: float, elevation: float):
    """lookat and distance of a free camera that sees every point: the bounding
    sphere of the points fits the narrower field of view."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 0.1)
    half = np.radians(fovy_deg) / 2
    half = min(half, np.arctan(np.tan(half) * aspect))
    return centre, radius / np.sin(half) * 1.02


def frame_camera(camera, model, robot, origins: np.ndarray, origins_d: np.ndarray, aspect: float) -> None:
    """Points the free camera (its azimuth and elevation kept) so that every
    joint origin of both arms over the run, and the pedestal's foot, are in view."""
    from .model import floor_height

    pts = np.concatenate([origins.reshape(-1, 3), origins_d.reshape(-1, 3)])
    foot = np.array([*pts[0, :2], floor_height(robot)])
    pts = np.concatenate([pts, foot[None]])
    lookat, dist = _framing(pts, float(model.vis.global_.fovy), aspect, camera.azimuth, camera.elevation)
    arm_geoms = model.geom_bodyid > 0
    r = float(model.geom_size[arm_geoms, 0].max()) if arm_geoms.any() else 0.0
    camera.lookat[:] = lookat
    camera.distance = dist + 2 * r  # the links' thickness beyond their axes


class Replay:
    """A run posed frame by frame in one MuJoCo model with two MjData: the
    measured joints `q` and the reference `q_d`."""

    def __init__(
        self,
        result,
        width: int = 960,
        height: int = 540,
        azimuth: float = 135.0,
        elevation: float = -18.0,
        antialias: int = 0,
    ):
        """antialias: multisamples per pixel (0, 2, 4...). Off by default for
        video: 4 samples cost a software renderer (Mesa llvmpipe) 2.5x the
        frame time; a still looks better with 4."""
        choose_gl()
        import mujoco

        from ..plants.mjcf import load_model

        self.mujoco = mujoco
        self.result = result
        self.robot = result.robot
        self.model = load_model(self.robot)
        g = self.model.vis.global_
        g.offwidth, g.offheight = max(int(g.offwidth), width), max(int(g.offheight), height)
        self.width, self.height = width, height
        self.data = mujoco.MjData(self.model)
        self.ghost = mujoco.MjData(self.model)
        a = result.arrays
        self.t, self.q, self.q_d = a["t"], a["q"], a["q_d"]
        # Tool paths (and every joint origin for the camera) from the MDH chain.
        self.origins = frame_origins(self.robot, self.q)
        self.origins_d = frame_origins(self.robot, self.q_d)
        self.err = np.abs(a["e"]).max(axis=1)
        self.x_err = np.linalg.norm(a["x_err"][:, :3], axis=1) if "x_err" in a else None
        self.option = mujoco.MjvOption()
        self.ghost_option = mujoco.MjvOption()
        self.pert = mujoco.MjvPerturb()
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.azimuth, self.camera.elevation = azimuth, elevation
        frame_camera(self.camera, self.model, self.robot, self.origins, self.origins_d, width / height)
        self.model.vis.quality.offsamples = int(antialias)
        self.renderer = _renderer(mujoco, self.model, width, height)  # RenderError without OpenGL
        # Shadows and floor reflections cost 4x the frame time on a software
        # renderer (Mesa llvmpipe) and add little to a replay.
        self._font = _font(max(12, height // 28))
        flags = self.renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0

    def close(self) -> None:
        r = getattr(self, "renderer", None)
        if r is not None:
            r.close()
            self.renderer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def pose(self, k: int) -> None:
        m = self.mujoco
        self.data.qpos[:] = self.q[k]
        self.ghost.qpos[:] = self.q_d[k]
        for d in (self.data, self.ghost):
            m.mj_kinematics(self.model, d)
            m.mj_camlight(self.model, d)

    def _add_trace(self, scene, path: np.ndarray, rgba, width: float) -> None:
        m = self.mujoco
        if len(path) < 2:
            return
        step = max(1, int(np.ceil((len(path) - 1) / MAX_TRACE_SEGMENTS)))
        pts = path[::step]
        if not np.array_equal(pts[-1], path[-1]):
            pts = np.vstack([pts, path[-1]])
        rgba = np.asarray(rgba, dtype=np.float32)
        for a, b in zip(pts[:-1], pts[1:]):
            if scene.ngeom >= scene.maxgeom:
                return
            if np.linalg.norm(b - a) < 1e-9:
                continue
            g = scene.geoms[scene.ngeom]
            # Lines, not capsules: a capsule's triangles cost a software renderer 1 ms each.
            m.mjv_initGeom(g, m.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.zeros(9), rgba)
            m.mjv_connector(g, m.mjtGeom.mjGEOM_LINE, width, a, b)
            scene.ngeom += 1

    def frame(
        self, k: int, arm: bool = True, ghost: bool = True, trace: bool = True, overlay: bool = True
    ) -> np.ndarray:
        """The image (height, width, 3) uint8 of sample k."""
        m = self.mujoco
        self.pose(k)
        self.option.geomgroup[1] = 1 if arm else 0
        self.option.sitegroup[:] = 0
        scene = self.renderer.scene
        self.renderer.update_scene(self.data, camera=self.camera, scene_option=self.option)
        if ghost:
            n0 = scene.ngeom
            m.mjv_addGeoms(self.model, self.ghost, self.ghost_option, self.pert, m.mjtCatBit.mjCAT_DYNAMIC, scene)
            for i in range(n0, scene.ngeom):
                g = scene.geoms[i]
                g.rgba[:] = GHOST_RGBA
                # A shell a little wider than the arm: where the two coincide the
                # solid arm shows through its translucent ghost.
                g.size[:2] *= GHOST_INFLATE
        if trace:
            px = max(1.5, self.height / 270)  # line width in pixels
            self._add_trace(scene, self.origins_d[:, -1], TRACE_REF_RGBA, px)
            self._add_trace(scene, self.origins[: k + 1, -1], TRACE_RGBA, 2.2 * px)
        img = self.renderer.render()
        if overlay:
            img = self._overlay(img, k)
        return img

    def _overlay(self, img: np.ndarray, k: int) -> np.ndarray:
        from PIL import Image, ImageDraw

        font = self._font
        size = getattr(font, "size", 11)
        # A darkened band under the text (cheaper than outlined text).
        band = img[: int(size * 1.3 * 4 + 16), : min(img.shape[1], int(size * 30))]
        band //= 2
        im = Image.fromarray(img)
        draw = ImageDraw.Draw(im)
        s = self.result.summary
        lines = [
            f"t = {self.t[k]:6.3f} s   {s.get('scenario', '')} on the {s.get('plant', '')} plant",
            f"max |q_d - q| = {np.degrees(self.err[k]) * 1e3:8.3f} mdeg",
        ]
        if self.x_err is not None:
            lines.append(f"|p_d - p| = {self.x_err[k] * 1e3:8.3f} mm at the tool")
        lines.append("solid: measured   blue ghost: reference   red: tool path")
        y = 8
        for line in lines:
            draw.text((10, y), line, fill=(255, 255, 255), font=font)
            y += int(size * 1.3)
        return np.asarray(im)


_FAILED: list[str] = []  # a failed OpenGL start, kept: a second try can abort the process


def _renderer(mujoco, model, width: int, height: int):
    if _FAILED:
        raise RenderError(_FAILED[0])
    backend = getattr(getattr(mujoco, "GLContext", None), "__module__", "")
    if (
        backend.endswith("glfw")
        and sys.platform == "linux"
        and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    ):
        # MuJoCo was imported with its windowed backend (before lwrsim, without
        # MUJOCO_GL) and there is no display: GLFW cannot open a context.
        _FAILED.append(_gl_help(RuntimeError("MuJoCo's OpenGL backend is GLFW (windowed) and there is no display")))
        raise RenderError(_FAILED[0])
    try:
        return mujoco.Renderer(model, height=height, width=width, max_geom=4000)
    except Exception as e:
        _FAILED.append(_gl_help(e))
        raise RenderError(_FAILED[0]) from None


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: a fixed bitmap font
        return ImageFont.load_default()
