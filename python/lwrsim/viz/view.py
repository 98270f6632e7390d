"""`lwrsim view`: the replay in MuJoCo's interactive viewer. The run plays in a
loop (the measured arm, its reference as a translucent ghost, the tool paths)
and the viewer's own controls move the camera. Keys: space plays and pauses;
the right and left arrows scrub 1 % of the run forwards or back (a time slider
on the keyboard); + and - double and halve the speed."""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from ..errors import LwrsimError, UsageError


class ViewError(LwrsimError, RuntimeError):
    """No display for an interactive window."""


def has_display() -> bool:
    if sys.platform != "linux":
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def view(result, speed: float = 1.0) -> None:
    """Opens the viewer and plays the run until the window is closed."""
    if not has_display():
        raise ViewError(
            "no display for an interactive window (DISPLAY is not set): on a headless machine use "
            "`lwrsim animate RUN_DIR` for a video or `lwrsim report RUN_DIR` for an HTML page with a 3-D replay"
        )
    if not (np.isfinite(speed) and speed > 0):
        raise UsageError(f"--speed: expected a number > 0 (1 = real time), got {speed}")
    import mujoco
    import mujoco.viewer

    from ..plants.mjcf import load_model

    model = load_model(result.robot)
    data, ghost = mujoco.MjData(model), mujoco.MjData(model)
    t, q, q_d = result.arrays["t"], result.arrays["q"], result.arrays["q_d"]
    from .frames import frame_origins
    from .render import GHOST_INFLATE, GHOST_RGBA, TRACE_REF_RGBA, TRACE_RGBA, frame_camera

    origins, origins_d = frame_origins(result.robot, q), frame_origins(result.robot, q_d)
    tool, tool_d = origins[:, -1], origins_d[:, -1]
    err = np.degrees(np.abs(result.arrays["e"]).max(axis=1)) * 1e3
    opt, pert = mujoco.MjvOption(), mujoco.MjvPerturb()
    state = {"paused": False, "k": 0, "speed": float(speed)}
    stride = max(1, len(t) // 100)

    def key(keycode: int) -> None:  # GLFW key codes
        if keycode == 32:  # space
            state["paused"] = not state["paused"]
        elif keycode in (262, 263):  # right, left: scrub (pauses)
            state["paused"] = True
            state["k"] = int(np.clip(state["k"] + (stride if keycode == 262 else -stride), 0, len(t) - 1))
        elif keycode in (61, 334):  # '=' / '+', keypad +
            state["speed"] *= 2.0
        elif keycode in (45, 333):  # '-', keypad -
            state["speed"] /= 2.0

    # The right panel's joint and actuator sliders would fight the replay: hidden.
    with mujoco.viewer.launch_passive(model, data, key_callback=key, show_right_ui=False) as v:
        v.cam.azimuth, v.cam.elevation = 135.0, -18.0
        frame_camera(v.cam, model, result.robot, origins, origins_d, 16 / 9)
        t0, clock = t[0], time.perf_counter()
        now = t0
        while v.is_running():
            tick = time.perf_counter()
            if not state["paused"]:
                now += (tick - clock) * state["speed"]
                if now > t[-1]:
                    now = t0
                state["k"] = int(np.clip(np.searchsorted(t, now, side="right") - 1, 0, len(t) - 1))
            else:
                now = t[state["k"]]
            clock = tick
            k = state["k"]
            data.qpos[:], ghost.qpos[:] = q[k], q_d[k]
            data.time = t[k]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_kinematics(model, ghost)
            with v.lock():
                scn = v.user_scn
                scn.ngeom = 0
                mujoco.mjv_addGeoms(model, ghost, opt, pert, mujoco.mjtCatBit.mjCAT_DYNAMIC, scn)
                for i in range(scn.ngeom):
                    scn.geoms[i].rgba[:] = GHOST_RGBA
                    scn.geoms[i].size[:2] *= GHOST_INFLATE
                for path, rgba in ((tool_d, TRACE_REF_RGBA), (tool[: k + 1], TRACE_RGBA)):
                    step = max(1, len(path) // 300)
                    pts = path[::step]
                    for a, b in zip(pts[:-1], pts[1:]):
                        if scn.ngeom >= scn.maxgeom:
                            break
                        g = scn.geoms[scn.ngeom]
                        mujoco.mjv_initGeom(
                            g,
                            mujoco.mjtGeom.mjGEOM_LINE,
                            np.zeros(3),
                            np.zeros(3),
                            np.zeros(9),
                            np.asarray(rgba, dtype=np.float32),
                        )
                        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, 2.0, a, b)
                        scn.ngeom += 1
            if hasattr(v, "set_texts"):  # MuJoCo >= 3.3
                v.set_texts(
                    (
                        None,
                        None,
                        f"t = {t[k]:.3f} s   max |q_d - q| = {err[k]:.3f} mdeg   speed x{state['speed']:g}"
                        + ("   (paused)" if state["paused"] else ""),
                        "space: play/pause   left/right: step   +/-: speed",
                    )
                )
            v.sync()
            time.sleep(1 / 60)
