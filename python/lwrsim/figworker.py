"""A second process that draws a run's figures beside the main one.

Drawing the four figures of a run with matplotlib (importing it included) costs
more than simulating the run and writing its files. The `lwrsim run` command
starts this worker first thing, with the *spawn* method (a fresh interpreter:
never a fork of a process that may hold native threads, e.g. the BLAS pool or a
rayon pool after a study, which Python cannot see and a fork could deadlock). It
imports matplotlib and lwrsim.plots while the main process simulates; when the
run's files are written (lwrsim.results), the figure data goes to the worker
(plain arrays and strings: lwrsim.plots.figure_data), which draws and writes the
PNG files with the same code as in-process drawing (the same pixels) while the
main process writes the CSV and the npz, and the run directory is moved into
place once both are done. A worker that cannot start or dies falls back to
drawing in the main process; an error while drawing (a figure over the size
limit) is raised in the main process as if it had drawn.

    with figworker.started():   # in the CLI, before the run
        result = run(...)        # write_files hands the figures to the worker
"""

from __future__ import annotations

import contextlib
import multiprocessing
from collections.abc import Iterator
from pathlib import Path
from typing import Any

_current: FigureWorker | None = None


class FigureWorker:
    """One drawing process, one job at a time."""

    def __init__(self) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child,), name="lwrsim-figures", daemon=True)
        self._proc.start()
        child.close()
        self._pending = False

    def submit(self, out: Path, data: dict[str, Any], dpi: int) -> bool:
        """Hands the figures of `data` (lwrsim.plots.figure_data) to the worker, to
        be written into `out`; False if the worker is gone (draw them yourself)."""
        try:
            self._conn.send((str(out), data, dpi))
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

    def close(self) -> None:
        with contextlib.suppress(OSError, EOFError, ValueError):
            self._conn.send(None)
        self._proc.join(timeout=5)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=5)
        self._conn.close()


def current() -> FigureWorker | None:
    """The worker started by [`started`], if any and not yet used."""
    return _current


@contextlib.contextmanager
def started() -> Iterator[FigureWorker | None]:
    """Starts a worker for the block (None where a process cannot be started: the
    figures are then drawn in-process); stopped on leaving it."""
    global _current
    try:
        worker: FigureWorker | None = FigureWorker()
    except (OSError, RuntimeError):
        worker = None
    _current = worker
    try:
        yield worker
    finally:
        _current = None
        if worker is not None:
            worker.close()


def _serve(conn) -> None:
    """The worker: imports the drawing code at once, then draws the jobs it gets."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the main process handles Ctrl-C and stops us
    from . import plots
    from .results import mark_warnings, write_figures

    plots.warm_up()
    while True:
        try:
            job = conn.recv()
        except (OSError, EOFError):
            return
        if job is None:
            return
        out, data, dpi = job
        try:
            write_figures(Path(out), mark_warnings(plots.iter_figures(data), data["warnings"]), dpi)
            conn.send(("ok", None))
        except Exception as e:  # noqa: BLE001 - every drawing error goes back to the main process
            try:
                conn.send(("error", e))
            except Exception:  # noqa: BLE001 - an exception that does not pickle
                conn.send(("error", RuntimeError(f"drawing the figures failed: {type(e).__name__}: {e}")))
