"""Processes that draw figures with matplotlib beside the main one.

Importing matplotlib and drawing with it costs more than simulating a run and
writing its files. So a run's grid figures are drawn by the core, in the main
process (lwrsim.viz.grids); what still needs matplotlib goes to a worker started
first thing by the command, with the *spawn* method (a fresh interpreter: never
a fork of a process that may hold native threads, e.g. the BLAS pool or a rayon
pool after a study, which Python cannot see and a fork could deadlock). It
imports matplotlib and lwrsim.viz.plots while the main process works:
- `lwrsim run` of a Cartesian scenario: the 3-D tool path (figure_groups). When
  the run's files are written (lwrsim.output.result), the figure data goes to
  the worker (plain arrays and strings: figure_data, made without importing
  matplotlib), which writes the PNG with the same code as in-process drawing
  (the same pixels) while the main process writes the CSV, the npz and the
  grids; the run directory is moved into place once all are done.
- `lwrsim sweep`: a pool of them (importing pandas too while the runs run); the
  study's figures are dealt out among its processes, and the main process never
  imports matplotlib (lwrsim.study.studyfile.write_study).
- `lwrsim identify`: its figures, while the fit runs.
A worker that cannot start or dies falls back to drawing in the main process; an
error while drawing (a figure over the size limit) is raised in the main process
as if it had drawn.

    with figworker.started():    # in the CLI, before the run
        result = run(...)        # write_files hands the path figure over
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..limits import usable_cores

_current: FigureWorker | FigurePool | None = None


class FigureWorker:
    """One drawing process, one job at a time."""

    processes = 1

    def __init__(self, preload: tuple[str, ...] = (), nice: int = 0) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, preload, nice), name="lwrsim-figures", daemon=True)
        self._proc.start()
        child.close()
        self._pending = False
        self._stopping = False

    def submit(self, out: Path, data: dict[str, Any], dpi: int) -> bool:
        """Hands the run figures of `data` (figure_data) that matplotlib draws
        (figure_groups) to the worker, to be written into `out`; False if the
        worker is gone (draw them yourself)."""
        stems = tuple(s for g in figure_groups(data) for s in g)
        return not stems or self.submit_call("lwrsim.viz.figworker:draw_run_figures", (str(out), data, dpi, stems))

    def submit_call(self, target: str, args: tuple) -> bool:
        """Has the worker call `target` ("module:function") with `args` (which must
        pickle); False if the worker is gone (do it yourself)."""
        try:
            self._conn.send((target, args))
        except (OSError, EOFError, ValueError):
            return False
        self._pending = True
        return True

    def submit_calls(self, target: str, jobs: list[tuple]) -> int:
        """Has the worker call `target` with the first of `jobs`: how many it took
        (0 or 1; the rest are the caller's to do)."""
        return int(bool(jobs) and self.submit_call(target, jobs[0]))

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

    def stop(self) -> None:
        """Tells the worker to stop after its current job (close waits for it)."""
        if not self._stopping:
            self._stopping = True
            with contextlib.suppress(OSError, EOFError, ValueError):
                self._conn.send(None)

    def close(self, now: bool = False) -> None:
        """Stops the worker: after its current job, or at once (`now`: the command
        is failing or interrupted, its figures are not wanted)."""
        self.stop()
        self._proc.join(timeout=0 if now else 5)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=5)
        self._conn.close()


class FigurePool:
    """Several drawing processes: calls dealt out one to a process
    (submit_calls), a single call to the first (submit_call), or a run's
    matplotlib figures (figure_groups), one group to a process."""

    def __init__(self, count: int, preload: tuple[str, ...] = (), nice: int = 0) -> None:
        self.workers: list[FigureWorker] = []
        try:
            for _ in range(count):
                self.workers.append(FigureWorker(preload, nice))
        except BaseException:
            self.close(now=True)
            raise
        self._busy: list[FigureWorker] = []

    def submit(self, out: Path, data: dict[str, Any], dpi: int) -> bool:
        """Hands the groups of run figures to the processes; False if one is gone
        (the caller then draws them all itself)."""
        self._busy = []
        ok = True
        for i, group in enumerate(figure_groups(data)):
            worker = self.workers[i % len(self.workers)]
            if not worker.submit_call("lwrsim.viz.figworker:draw_run_figures", (str(out), data, dpi, group)):
                ok = False
                break
            self._busy.append(worker)
        if not ok:
            self.wait()
        return ok

    def submit_call(self, target: str, args: tuple) -> bool:
        self._busy = [self.workers[0]] if self.workers[0].submit_call(target, args) else []
        return bool(self._busy)

    @property
    def processes(self) -> int:
        return len(self.workers)

    def submit_calls(self, target: str, jobs: list[tuple]) -> int:
        """Has each process call `target` with one of `jobs`, in order, side by
        side: how many were taken (the rest are the caller's to do)."""
        self._busy = []
        for worker, args in zip(self.workers, jobs):
            if not worker.submit_call(target, args):
                break
            self._busy.append(worker)
        return len(self._busy)

    def wait(self) -> bool:
        """Waits for every process's job: True once all are done, False if one died;
        the first drawing error re-raised once all have answered."""
        done, error = True, None
        for worker in self._busy:
            try:
                done = worker.wait() and done
            except Exception as e:  # noqa: BLE001 - raised below, after the others have answered
                error = error or e
        self._busy = []
        if error is not None:
            raise error
        return done

    def close(self, now: bool = False) -> None:
        for worker in self.workers:  # all told first: they stop side by side
            worker.stop()
        for worker in self.workers:
            worker.close(now)


def current() -> FigureWorker | FigurePool | None:
    """The worker (or pool) started by [`started`], if any and not yet used."""
    return _current


@contextlib.contextmanager
def started(
    preload: tuple[str, ...] = (), workers: int = 1, nice: int = 0
) -> Iterator[FigureWorker | FigurePool | None]:
    """Starts a worker for the block (None where a process cannot be started: the
    figures are then drawn in-process), which imports the modules `preload`
    besides the drawing code while it waits; stopped on leaving the block.
    `workers` > 1: a FigurePool, whose processes draw the calls dealt out to
    them side by side (a study's figures; at most one process per core this
    process may use, each paying matplotlib's start-up). `nice`: the
    processes' niceness increment (os.nice), for a command whose own work is the
    long part: their start-up then takes only the time its work leaves free."""
    global _current
    count = max(1, min(workers, usable_cores()))
    try:
        worker: FigureWorker | FigurePool | None = (
            FigureWorker(preload, nice) if count == 1 else FigurePool(count, preload, nice)
        )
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


def run_figure_stems(data: dict[str, Any]) -> tuple[str, ...]:
    """The run figures of `data` (figure_data): the grids (lwrsim.viz.grids), then
    for a Cartesian run the tool path."""
    stems = ("positions", "velocities", "accelerations", "torques")
    return stems + (("cartesian", "path") if "x_d" in data["arrays"] else ())


def figure_groups(data: dict[str, Any]) -> list[tuple[str, ...]]:
    """The run figures of `data` (figure_data) that a drawing process draws with
    matplotlib: the tool path of a Cartesian run (a 3-D plot), none for a joint run.
    The grids are the core's, drawn in the main process (lwrsim.viz.grids)."""
    return [("path",)] if "x_d" in data["arrays"] else []


def draw_run_figures(out: str, data: dict[str, Any], dpi: int, stems: tuple[str, ...] | None = None) -> None:
    """The run figures of `data` (figure_data) drawn by matplotlib, as PNG files in
    `out`: all of them, or those `stems`."""
    from ..output.result import mark_warnings, write_figures
    from . import plots

    write_figures(Path(out), mark_warnings(plots.iter_figures(data, stems), data["warnings"]), dpi)


def _serve(conn, preload: tuple[str, ...], nice: int = 0) -> None:
    """The worker: imports the drawing code at once, then runs the jobs it gets."""
    import importlib
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the main process handles Ctrl-C and stops us
    if nice:
        with contextlib.suppress(OSError):
            os.nice(nice)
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
            # Every file is written and closed: nothing to flush, so the
            # interpreter's teardown (matplotlib's, pandas's modules) is skipped.
            conn.close()
            os._exit(0)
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
