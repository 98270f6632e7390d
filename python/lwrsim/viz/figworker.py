"""A second process that draws a run's figures beside the main one.

Drawing the four figures of a run with matplotlib (importing it included) costs
more than simulating the run and writing its files. The `lwrsim run` command
starts this worker first thing, with the *spawn* method (a fresh interpreter:
never a fork of a process that may hold native threads, e.g. the BLAS pool or a
rayon pool after a study, which Python cannot see and a fork could deadlock). It
imports matplotlib and lwrsim.viz.plots while the main process simulates; when the
run's files are written (lwrsim.output.result), the figure data goes to the worker
(plain arrays and strings: figure_data, made without importing matplotlib), which draws and writes the
PNG files with the same code as in-process drawing (the same pixels) while the
main process writes the CSV and the npz, and the run directory is moved into
place once both are done. A worker that cannot start or dies falls back to
drawing in the main process; an error while drawing (a figure over the size
limit) is raised in the main process as if it had drawn.

`lwrsim sweep` starts one the same way (importing pandas too while the runs
run) and has it draw half of the study's figures while it draws the other half
(lwrsim.study.studyfile.write_study).

    with figworker.started():   # in the CLI, before the run
        result = run(...)        # write_files hands the figures to the worker
"""

from __future__ import annotations

import contextlib
import multiprocessing
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

_current: FigureWorker | None = None


class FigureWorker:
    """One drawing process, one job at a time."""

    def __init__(self, preload: tuple[str, ...] = ()) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, preload), name="lwrsim-figures", daemon=True)
        self._proc.start()
        child.close()
        self._pending = False

    def submit(self, out: Path, data: dict[str, Any], dpi: int) -> bool:
        """Hands the run figures of `data` (figure_data) to the worker,
        to be written into `out`; False if the worker is gone (draw them yourself)."""
        return self.submit_call("lwrsim.viz.figworker:draw_run_figures", (str(out), data, dpi))

    def submit_call(self, target: str, args: tuple) -> bool:
        """Has the worker call `target` ("module:function") with `args` (which must
        pickle); False if the worker is gone (do it yourself)."""
        try:
            self._conn.send((target, args))
        except (OSError, EOFError, ValueError):
            return False
        self._pending = True
        return True

    def wait(self) -> bool:
        """Waits for the submitted figures: True once written; False if the worker
        died (draw them yourself); the drawing's error re-raised here."""
        if not self._pending:
            return True
        self._pending = False
        try:
            status, payload = self._conn.recv()
        except (OSError, EOFError):
            return False
        if status == "error":
            raise payload
        return True

    def close(self, now: bool = False) -> None:
        """Stops the worker: after its current job, or at once (`now`: the command
        is failing or interrupted, its figures are not wanted)."""
        with contextlib.suppress(OSError, EOFError, ValueError):
            self._conn.send(None)
        self._proc.join(timeout=0 if now else 5)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=5)
        self._conn.close()


def current() -> FigureWorker | None:
    """The worker started by [`started`], if any and not yet used."""
    return _current


@contextlib.contextmanager
def started(preload: tuple[str, ...] = ()) -> Iterator[FigureWorker | None]:
    """Starts a worker for the block (None where a process cannot be started: the
    figures are then drawn in-process), which imports the modules `preload`
    besides the drawing code while it waits; stopped on leaving the block."""
    global _current
    try:
        worker: FigureWorker | None = FigureWorker(preload)
    except (OSError, RuntimeError):
        worker = None
    _current = worker
    ok = False
    try:
        yield worker
        ok = True
    finally:
        _current = None
        if worker is not None:
            worker.close(now=not ok)


# --- the figure data (here, not in lwrsim.viz.plots: making it imports no matplotlib) ---


def arm_instants(robot, q, instants: int = 5) -> np.ndarray:
    """The arm's points (frame origins, lwrsim.viz.frames) at `instants` evenly
    spaced samples of q: what path_figure draws of the arm."""
    from .frames import frame_origins

    ks = np.linspace(0, len(q) - 1, instants).astype(int)
    return frame_origins(robot, q[ks])


# The arrays the run figures draw (those of a Cartesian run besides).
FIGURE_ARRAYS = ("t", "q_d", "q", "qd_d", "qd", "qdd_d", "qdd", "tau_cmd", "tau_s", "clipped")
CARTESIAN_ARRAYS = ("x_d", "x", "x_err")


def figure_data(result) -> dict[str, Any]:
    """What the run figures are drawn from, as plain data (numpy arrays, strings,
    numbers: it pickles, so lwrsim.viz.figworker's process can draw it): the arrays,
    the joints' names, kinds and torque limits, the title's label, the run's
    warnings, and for a Cartesian run its start time and the arm's points."""
    a = result.arrays
    robot = result.robot
    data: dict[str, Any] = {
        "arrays": {k: a[k] for k in FIGURE_ARRAYS + CARTESIAN_ARRAYS if k in a},
        "revolute": np.asarray(robot.revolute),
        "names": list(robot.joint_names),
        "tau_max": np.asarray(robot.tau_max),
        "label": f"{result.scenario.name} ({result.scenario['plant']['type']} plant)",
        "warnings": list(result.summary.get("warnings") or []),
    }
    if "x_d" in a:
        data["cartesian_start"] = result.summary["reference"]["cartesian_start"]
        data["arms"] = arm_instants(robot, a["q"])
    return data


def draw_run_figures(out: str, data: dict[str, Any], dpi: int) -> None:
    """The run figures of `data` (figure_data) as PNG files in `out`."""
    from ..output.result import mark_warnings, write_figures
    from . import plots

    write_figures(Path(out), mark_warnings(plots.iter_figures(data), data["warnings"]), dpi)


def _serve(conn, preload: tuple[str, ...]) -> None:
    """The worker: imports the drawing code at once, then runs the jobs it gets."""
    import importlib
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the main process handles Ctrl-C and stops us
    from . import plots

    for name in preload:
        importlib.import_module(name)
    plots.warm_up()
    while True:
        try:
            job = conn.recv()
        except (OSError, EOFError):
            return
        if job is None:
            return
        target, args = job
        try:
            module, _, function = target.partition(":")
            getattr(importlib.import_module(module), function)(*args)
            conn.send(("ok", None))
        except Exception as e:  # noqa: BLE001 - every drawing error goes back to the main process
            try:
                conn.send(("error", e))
            except Exception:  # noqa: BLE001 - an exception that does not pickle
                conn.send(("error", RuntimeError(f"drawing the figures failed: {type(e).__name__}: {e}")))
