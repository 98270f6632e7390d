"""A run's result: the logged arrays, the summary, the figures, and the run
directory that holds them on disk."""

from __future__ import annotations

import json
import os
import platform
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..limits import check_figure_pixels, check_figure_size
from ..model.robot import Robot
from ..scenario import Scenario
from ..viz import figworker
from .writer import OutputError, output_directory, umask

# Arrays of the log, (N, n) each but "t" (N,); in the order they are written.
SIGNALS = (
    "q_d",
    "qd_d",
    "qdd_d",
    "q",
    "qd",
    "qdd",
    "tau_ctrl",
    "tau_cmd",
    "tau_applied",
    "tau_s",
    "e",
    "ed",
    "clipped",
)
SENSED_SIGNALS = ("q_sensed", "qd_sensed", "tau_s_sensed")
# Cartesian runs add the tool pose, desired and measured: (N, 6) x y z θ1 θ2 θ3.
POSE_SIGNALS = {
    "x_d": ("x", "y", "z", "theta1", "theta2", "theta3"),
    "x": ("x", "y", "z", "theta1", "theta2", "theta3"),
    # position error, then the rotation vector of R_d Rᵀ
    "x_err": ("x", "y", "z", "rx", "ry", "rz"),
}


def _atomic_write(path: Path, write) -> None:
    """Writes through a temporary file in the same folder, then renames it: a
    reader never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    try:
        os.chmod(tmp, 0o666 & ~umask())  # mkstemp makes 0600: give the file the usual mode
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _write_text(path: Path, text: str) -> None:
    def w(tmp):
        with open(tmp, "w") as f:
            f.write(text)

    _atomic_write(path, w)


def versions() -> dict[str, str]:
    from .. import __version__

    out = {"lwrsim": __version__, "python": sys.version.split()[0], "platform": platform.platform()}
    for mod in ("numpy", "scipy", "matplotlib", "mujoco"):
        m = sys.modules.get(mod)
        if m is not None:
            out[mod] = getattr(m, "__version__", "unknown")
        elif mod != "mujoco":
            # Read from the installed package's metadata: importing matplotlib
            # for its version cost a --no-figures run 0.4 s.
            from importlib.metadata import PackageNotFoundError, version

            try:
                out[mod] = version(mod)
            except PackageNotFoundError:
                out[mod] = "unknown"
    return out


def write_csv(path, table: np.ndarray, header: str) -> None:
    """The bytes of np.savetxt(path, table, fmt="%.10g", delimiter=",",
    header=header, comments=""), formatted by the core's binding (several times
    faster than a % per number; tests/test_csv_writer.py checks the bytes)."""
    _core.write_csv(str(path), np.ascontiguousarray(table, dtype=np.float64), header.encode("utf-8"))


def _column_extremes(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each column's min and max, from a copy laid out by column (fast reductions)."""
    x_t = np.ascontiguousarray(x.T)
    return x_t.min(axis=1), x_t.max(axis=1)


def _clip_counts(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """Each joint's clipped samples: the loop's own count when the log has it, else
    counted from the flags (arrays read back from a file)."""
    if "clip_count" in arrays:
        return np.asarray(arrays["clip_count"])
    return np.count_nonzero(np.ascontiguousarray(arrays["clipped"].T), axis=1)


def summarize(arrays: dict[str, np.ndarray], robot: Robot, wall_time: float, extra: dict | None = None) -> dict:
    """Per-joint max and RMS errors, torque peaks, clipping, timing."""
    t = arrays["t"]
    e, ed = arrays["e"], arrays["ed"]
    tau = arrays["tau_cmd"]
    sim_time = float(t[-1] - t[0] + (t[1] - t[0] if len(t) > 1 else 0.0))
    # The figures are the core's (a batch row's are the same numbers, bit for bit).
    figs = _core.log_figures(
        {
            "e": np.ascontiguousarray(e, dtype=float),
            "ed": np.ascontiguousarray(ed, dtype=float),
            "tau_cmd": np.ascontiguousarray(tau, dtype=float),
            "clip_count": _clip_counts(arrays).tolist(),
        }
    )
    max_e_all, max_ed_all = np.asarray(figs["max_position_error"]), np.asarray(figs["max_velocity_error"])
    clip_counts = [int(c) for c in figs["clipped_samples"]]
    per_joint = {}
    for j, name in enumerate(robot.joint_names):
        per_joint[name] = {
            "max_position_error": float(figs["max_position_error"][j]),
            "rms_position_error": float(figs["rms_position_error"][j]),
            "max_velocity_error": float(figs["max_velocity_error"][j]),
            "rms_velocity_error": float(figs["rms_velocity_error"][j]),
            "max_torque": float(figs["max_torque"][j]),
            "torque_limit": float(robot.tau_max[j]),
            "clipped_samples": clip_counts[j],
        }
    summary_warnings = run_warnings(arrays, robot)
    summary = {
        "units": "rad, rad/s, N*m (m, m/s, N for prismatic joints), s",
        "samples": int(len(t)),
        "simulated_time": sim_time,
        "wall_time": float(wall_time),
        "real_time_factor": float(sim_time / wall_time) if wall_time > 0 else float("inf"),
        "max_position_error": float(max_e_all.max()),
        "max_velocity_error": float(max_ed_all.max()),
        "clipped_samples": sum(clip_counts),
        "joints": per_joint,
        "warnings": summary_warnings,
    }
    if extra:
        summary.update(extra)
    return summary


# A run whose commands sit on the torque limit for more than this fraction of its
# samples is not tracking: it is bang-banging (too high gains for the plant).
CLIP_WARN_FRACTION = 0.02


def run_warnings(arrays: dict[str, np.ndarray], robot: Robot) -> list[str]:
    """What the summary, the console and the figures say loudly: joints whose
    command sits on the torque limit for more than CLIP_WARN_FRACTION of the
    samples, and joints whose reference or measured position reaches a joint
    limit (a Cartesian path can drive q_d onto one)."""
    out = []
    t = arrays["t"]
    ts = float(t[1] - t[0]) if len(t) > 1 else 0.0
    # Every joint at once (elementwise, as joint by joint), then the messages in joint order.
    q_d, q = arrays["q_d"], arrays["q"]
    lo, hi = np.asarray(robot.q_min, dtype=float), np.asarray(robot.q_max, dtype=float)
    tol = 1e-9 * np.maximum(np.maximum(1.0, np.abs(lo)), np.abs(hi))
    # The columns' extremes first (x - hi and lo - x peak where x does): the samples
    # on a limit are looked at only for a joint that reaches one.
    n = len(lo)
    empty = not len(t)
    none = (np.full(n, np.inf), np.full(n, -np.inf))
    qd_lo, qd_hi = none if empty else _column_extremes(q_d)
    q_lo, q_hi = none if empty else _column_extremes(q)
    past = np.maximum(lo - q_lo, q_hi - hi)
    reaches = (qd_lo <= lo + tol) | (qd_hi >= hi - tol)
    frac = np.zeros(n) if empty else _clip_counts(arrays) / len(t)
    for j, name in enumerate(robot.joint_names):
        if frac[j] > CLIP_WARN_FRACTION:
            out.append(
                f"joint {name}: the command is on the torque limit ({robot.tau_max[j]:g} N*m) in "
                f"{float(frac[j]):.1%} of the samples: the gains, the motion or the load ask more than the drive gives"
            )
        if reaches[j]:
            on = (q_d[:, j] <= lo[j] + tol[j]) | (q_d[:, j] >= hi[j] - tol[j])
            out.append(
                f"joint {name}: the reference is on its position limit for {np.count_nonzero(on) * ts:.3f} s "
                f"(from t = {t[np.argmax(on)]:.3f} s)"
            )
        if past[j] > 0:
            out.append(
                f"joint {name}: the measured position goes {past[j]:.3g} past its limit "
                f"(rad, or m for a prismatic joint)"
            )
    return out


def rerunnable_scenario(sc: Scenario, out: Path) -> dict:
    """The resolved scenario as an output directory keeps it: the robot files it
    names are copied beside it (robot.toml, model_error_robot.toml), and so is a
    Python controller's .py file, each named relative to it, so `lwrsim run
    DIR/scenario.toml` reruns this run, bit for bit, from any folder. (A
    controller module named by a dotted name is not copied: the rerun imports it
    from wherever it is installed.)"""
    doc = json.loads(json.dumps(sc.resolved))  # a deep copy of plain data
    for section, key, stem in (("robot", "name", "robot"), ("model_error", "robot", "model_error_robot")):
        name = doc.get(section, {}).get(key)
        if not name:
            continue
        robot = sc.loaded_robot(section)
        assert robot is not None  # the section names a robot
        src = Path(robot.source)
        if src.is_file():
            copy = f"{stem}{src.suffix or '.toml'}"  # robot.urdf for a robot read from a URDF
            _atomic_write(out / copy, lambda tmp, src=src: shutil.copyfile(src, tmp))
            doc[section][key] = copy
    controller = doc.get("controller", {})
    spec = controller.get("object") if controller.get("type") == "python" else None
    if spec:
        module, attr = spec.split(":")  # checked by the scenario check
        if module.endswith(".py"):
            src = Path(module) if Path(module).is_absolute() else Path(sc.base_dir) / module
            copy = Path(module).name  # a .py name: never one of the run's own files
            _atomic_write(out / copy, lambda tmp, src=src: shutil.copyfile(src, tmp))
            controller["object"] = f"{copy}:{attr}"
    return doc


class _Signal:
    """One logged signal of a `Result` as a typed attribute (`result.q`): the
    array in `result.arrays`, so an editor and a type checker see every name."""

    def __init__(self, doc: str) -> None:
        self.__doc__ = doc

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, result: Result | None, owner: type | None = None) -> np.ndarray:
        if result is None:
            return self  # type: ignore[return-value]  # the descriptor itself, for help()
        try:
            return result.arrays[self.name]
        except KeyError:
            raise AttributeError(f"this run has no signal {self.name!r}: it has {', '.join(result.arrays)}") from None


@dataclass
class Result:
    """What a run produced. Arrays are in `arrays` and as typed attributes
    (result.q, result.tau_cmd, ...: (N,) for t, (N, n) per joint, (N, 6) for a
    pose), SI units; `summary` is what summary.json holds."""

    scenario: Scenario
    robot: Robot
    arrays: dict[str, np.ndarray]
    summary: dict[str, Any]
    mjcf: str | None = None
    out_dir: Path | None = None
    not_saved: str | None = None  # why this Result cannot be a run directory (its rerun would differ)

    t = _Signal("sample times (N,), s")
    q_d = _Signal("desired joint positions (N, n), rad (m for a prismatic joint)")
    qd_d = _Signal("desired joint velocities (N, n)")
    qdd_d = _Signal("desired joint accelerations (N, n)")
    q = _Signal("measured joint positions (N, n)")
    qd = _Signal("measured joint velocities (N, n)")
    qdd = _Signal("measured joint accelerations (N, n)")
    tau_ctrl = _Signal("the controller's torque (N, n), N*m, before the limit")
    tau_cmd = _Signal("the commanded torque (N, n), after the limit")
    tau_applied = _Signal("the torque the plant applied (N, n), after the delay")
    tau_s = _Signal("the link-side joint torque a torque sensor measures (N, n)")
    e = _Signal("position error q_d - q (N, n)")
    ed = _Signal("velocity error qd_d - qd (N, n)")
    clipped = _Signal("where the command was on its torque limit (N, n), bool")
    q_sensed = _Signal("the positions the controller saw through the sensors (N, n)")
    qd_sensed = _Signal("the velocities the controller saw through the sensors (N, n)")
    tau_s_sensed = _Signal("the torque-sensor signal the controller saw (N, n)")
    x_d = _Signal("desired tool pose (N, 6): x y z (m), Bryant θ1 θ2 θ3 (rad); Cartesian runs")
    x = _Signal("measured tool pose (N, 6); Cartesian runs")
    x_err = _Signal("tool pose error (N, 6): position (m), then the rotation vector of R_d Rᵀ (rad); Cartesian runs")

    def plot(self) -> dict:
        """The standard figures (matplotlib Figures by name: positions, velocities,
        accelerations, torques)."""
        from ..viz.plots import run_figures

        return dict(self._with_warnings(run_figures(self).items()))

    def _with_warnings(self, figures):
        """(stem, figure) pairs, the run's warnings written on each figure once
        (said loudly on every figure, not only in the summary)."""
        return mark_warnings(figures, self.summary.get("warnings") or [])

    def animate(self, out: str | Path | None = None, **options) -> Path:
        """Renders the run offscreen to a video (.mp4 H.264 or .gif; default
        RUN_DIR/animation.mp4). options: fps, speed, size, force (see lwrsim.viz.animate)."""
        from ..viz.animate import animate

        return animate(self, out, **options)

    def report(self, out: str | Path | None = None, force: bool = False) -> Path:
        """Writes the self-contained HTML report (default RUN_DIR/report.html);
        an existing file is replaced only with force=True."""
        from ..viz.report import report

        return report(self, out, force)

    def rerunnable_scenario(self, out: Path) -> dict:
        """The resolved scenario as the run directory keeps it (`rerunnable_scenario`)."""
        return rerunnable_scenario(self.scenario, out)

    def save(self, out: str | Path, force: bool = False) -> Path:
        """Writes the run directory: scenario.toml (resolved), robot.toml, versions.json,
        summary.json, timeseries.csv and .npz, figures (PNG), model.xml (MuJoCo).
        The directory appears complete or not at all (lwrsim.output.writer); a previous
        run there is replaced only with force=True."""
        out = Path(out)
        if self.not_saved:
            raise ValueError(f"cannot save this run to {out}: {self.not_saved}")
        with output_directory(out, "run", force) as tmp:
            self.write_files(tmp)
        self.out_dir = out
        return out

    def write_files(self, out: Path) -> None:
        """The run directory's files, written into the existing folder `out`."""
        import tomli_w

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        for key, value in self.arrays.items():
            if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
                raise OutputError(f"refusing to write a run with non-finite values in {key!r}")
        _write_text(out / "scenario.toml", tomli_w.dumps(_toml_safe(self.rerunnable_scenario(out))))
        _write_text(out / "versions.json", json.dumps(versions(), indent=2) + "\n")
        _write_text(out / "summary.json", json.dumps(self.summary, indent=2) + "\n")
        # The grid figures are drawn by the core on a thread (the GIL released)
        # while the tables are written; the tool path of a Cartesian run goes to
        # the drawing process if the command started one (lwrsim.viz.figworker).
        dpi = self.scenario["output"]["dpi"]
        grid_drawing = by_matplotlib = None
        worker = None
        if self.scenario["output"]["figures"]:
            data = figworker.figure_data(self)
            grid_drawing = _GridDrawing(out, data, dpi)
            by_matplotlib = tuple(s for g in figworker.figure_groups(data) for s in g)
            worker = figworker.current() if by_matplotlib else None
            if worker is not None and not worker.submit(out, data, dpi):
                worker = None
            grid_drawing.start()
        try:
            names = self.robot.joint_names
            # output.decimate = k keeps every k-th sample in the files (the summary is of all).
            step = self.scenario["output"].get("decimate", 1)
            rows = len(self.arrays["t"])
            series = {k: (v[::step] if v.ndim and len(v) == rows else v) for k, v in self.arrays.items()}
            header = ["t"] + [f"{s}_{nm}" for s in SIGNALS for nm in names]
            columns = [series["t"]] + [series[s].astype(float) for s in SIGNALS]
            for s in SENSED_SIGNALS:  # runs with sensor models: what the controller saw
                if s in series:
                    header += [f"{s}_{nm}" for nm in names]
                    columns.append(series[s])
            for s, coords in POSE_SIGNALS.items():
                if s in series:
                    header += [f"{s}_{c}" for c in coords]
                    columns.append(series[s])
            if self.scenario["output"].get("csv", True):
                table = np.column_stack(columns) + 0.0  # + 0.0 turns -0 into 0
                _atomic_write(out / "timeseries.csv", lambda tmp: write_csv(tmp, table, ",".join(header)))

            def npz(tmp):
                with open(tmp, "wb") as f:
                    # Uncompressed: zlib took longer than the whole simulation (0.4 s for 10 s at 1 kHz).
                    np.savez(f, joint_names=np.array(names), **series)

            _atomic_write(out / "timeseries.npz", npz)
            if self.scenario["output"].get("mat", False):  # every sample, as save_mat writes
                _atomic_write(out / "timeseries.mat", self._write_mat)
            if self.mjcf:
                _write_text(out / "model.xml", self.mjcf)
        except BaseException:
            if grid_drawing is not None:
                grid_drawing.finish(failed=True)
            raise
        if grid_drawing is not None:
            grid_drawing.finish()
        if by_matplotlib and (worker is None or not worker.wait()):
            write_figures(out, mark_warnings(plots_iter(data, by_matplotlib), data["warnings"]), dpi)

    def save_mat(self, path: str | Path, force: bool = False) -> Path:
        """Writes every sample as a MATLAB .mat file (scipy.io.savemat) with the
        names of timeseries.npz: joint_names (a cell array) and one variable per
        signal (t, q, qd, ..., samples along the rows). An existing file is
        replaced only with force (never a file of an lwrsim output: a run directory
        gets its timeseries.mat with output.mat = true). Returns the path."""
        from .writer import output_files

        for key, value in self.arrays.items():
            if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
                raise OutputError(f"refusing to write a run with non-finite values in {key!r}")
        path = Path(path)
        with output_files([path], force) as (tmp,):
            self._write_mat(tmp)
        return path

    def _write_mat(self, path: Path) -> None:
        from scipy.io import savemat

        variables = {"joint_names": np.array(self.robot.joint_names, dtype=object), **self.arrays}
        with open(path, "wb") as f:
            savemat(f, variables, do_compression=True, oned_as="column")

    def to_mat(self, path: str | Path) -> Path:
        """The old name of `save_mat` (which it calls, replacing an existing file as it did)."""
        import warnings

        warnings.warn(
            "Result.to_mat is deprecated and goes in the next release: use Result.save_mat(path, force=...)",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.save_mat(path, force=True)


def mark_warnings(figures, warnings: list[str]):
    """(stem, figure) pairs, `warnings` written on each figure once (said loudly on
    every figure, not only in the summary)."""
    marked = set()
    for stem, fig in figures:
        if warnings and id(fig) not in marked:
            marked.add(id(fig))
            fig.text(
                0.5,
                0.002,
                "WARNING: " + "; ".join(warnings)[:300],
                ha="center",
                va="bottom",
                fontsize=8,
                color="red",
                wrap=True,
            )
        yield stem, fig


def plots_iter(data: dict, stems: tuple[str, ...]):
    from ..viz.plots import iter_figures  # matplotlib: imported only where it draws

    return iter_figures(data, stems)


class _GridDrawing:
    """A run's grid figures (lwrsim.viz.grids) drawn by the core on a thread into
    temporary files in `out`, renamed into place by `finish` (which re-raises
    the drawing's error; the temporary files never stay)."""

    def __init__(self, out: Path, data: dict, dpi: int) -> None:
        import threading

        from ..viz import grids

        self.jobs = grids.run_grids(data)
        for stem, g in self.jobs:
            check_figure_pixels(stem, g["size_in"], dpi)
        self.paths = [out / f"{stem}.png" for stem, _ in self.jobs]
        self.tmps = []
        for path in self.paths:
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=out)
            os.close(fd)
            self.tmps.append(Path(tmp))
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._draw, args=(grids, dpi), name="lwrsim-grids", daemon=True)

    def _draw(self, grids, dpi: int) -> None:
        try:
            grids.write_pngs([(tmp, g) for tmp, (_, g) in zip(self.tmps, self.jobs)], dpi)
        except BaseException as e:  # noqa: BLE001 - re-raised by finish, in the caller's thread
            self.error = e

    def start(self) -> None:
        self.thread.start()

    def finish(self, failed: bool = False) -> None:
        """Waits for the drawing and puts the files in place; `failed`: the caller
        is failing, so only waits and cleans up (its own error is the one to see)."""
        self.thread.join()
        try:
            if failed:
                return
            if self.error is not None:
                raise self.error
            mode = 0o666 & ~umask()
            for tmp, path in zip(self.tmps, self.paths):
                os.chmod(tmp, mode)
                os.replace(tmp, path)
        finally:
            for tmp in self.tmps:
                if tmp.exists():
                    tmp.unlink()


def write_figures(out: Path, figures, dpi: int) -> None:
    """PNG files of matplotlib figures (a dict, or (stem, figure) pairs each saved
    before the next is drawn), each checked against the size limit first."""
    for stem, fig in figures.items() if isinstance(figures, dict) else figures:
        check_figure_size(stem, fig, dpi)
        # zlib level 1: a third of the encoding time for a few % more bytes.
        _atomic_write(
            out / f"{stem}.png",
            lambda tmp, fig=fig: fig.savefig(tmp, dpi=dpi, format="png", pil_kwargs={"compress_level": 1}),
        )


def write_reference(out: Path, arrays: dict, robot: Robot, figures: dict, dpi: int, force: bool = False) -> None:
    """A reference on its own: reference.csv, reference.npz and its figures, in a
    directory that appears complete or not at all (lwrsim.output.writer)."""
    with output_directory(out, "reference", force) as tmp:
        _write_reference_files(tmp, arrays, robot, figures, dpi)


def _write_reference_files(out: Path, arrays: dict, robot: Robot, figures: dict, dpi: int) -> None:
    for key, value in arrays.items():
        if not np.all(np.isfinite(value)):
            raise OutputError(f"refusing to write a reference with non-finite values in {key!r}")
    names = robot.joint_names
    header = ["t"] + [f"{s}_{nm}" for s in ("q_d", "qd_d", "qdd_d") for nm in names]
    columns = [arrays["t"], arrays["q_d"], arrays["qd_d"], arrays["qdd_d"]]
    if "x_d" in arrays:
        header += [f"x_d_{c}" for c in POSE_SIGNALS["x_d"]]
        columns.append(arrays["x_d"])
    table = np.column_stack(columns) + 0.0  # + 0.0 turns -0 into 0
    _atomic_write(out / "reference.csv", lambda tmp: write_csv(tmp, table, ",".join(header)))

    def npz(tmp):
        with open(tmp, "wb") as f:
            np.savez_compressed(f, joint_names=np.array(names), **arrays)

    _atomic_write(out / "reference.npz", npz)
    write_figures(out, figures, dpi)


def _toml_safe(d):
    """TOML has no null and no inf: drop None, write infinities as strings."""
    if isinstance(d, dict):
        return {k: _toml_safe(v) for k, v in d.items() if v is not None}
    if isinstance(d, list):
        return [_toml_safe(v) for v in d]
    if isinstance(d, float) and not np.isfinite(d):
        return str(d)
    return d
