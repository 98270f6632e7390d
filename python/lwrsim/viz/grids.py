"""What a run's grid figures show, as plain data: a panel per joint (or tool
pose coordinate) and a column per quantity, over one time axis; in each panel
its lines (already reduced to their min/max envelope per pixel column), dots,
horizontal and vertical rules, y label and legend, with colours, widths (in
points) and units decided here once.

Two renderers draw the same description:
- the core's (lwrsim-plot: plotters lays it out, resvg rasterises it), which
  writes a run directory's PNG files in tens of milliseconds, side by side and
  with the GIL released, with no matplotlib to import (`write_pngs`);
- matplotlib (lwrsim.viz.plots.grid_figure), for the Figures `Result.plot()`
  gives a notebook.
`tracking_grid`, `torque_grid` and `cartesian_grid` make the descriptions.

Nothing here imports matplotlib."""

from __future__ import annotations

import importlib.util
import os
import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from .decimate import envelope_indices

# matplotlib's default colours, as hex (both renderers read them).
BLUE, GREEN, RED, PURE_RED = "#1f77b4", "#2ca02c", "#d62728", "#ff0000"

REF_STYLE: dict[str, Any] = dict(color="#595959", lw=1.2, dash="--", label="reference")
MEAS_STYLE: dict[str, Any] = dict(color=BLUE, lw=1.0, dash="-", label="measured")
ERR_STYLE: dict[str, Any] = dict(color=RED, lw=0.9, dash="-")

# The columns a line is reduced to (an axis is about 500 pixels wide at the
# default size and dpi): every peak kept, a fraction of the points to draw.
COLUMNS = 700

# The figures drawn as grids, and the one drawn by matplotlib (a 3-D plot).
GRID_STEMS = ("positions", "velocities", "accelerations", "torques", "cartesian")


def line(t, y, style: dict[str, Any], columns: int = COLUMNS, **over) -> dict[str, Any]:
    """A line of y(t) from its min/max envelope over `columns` slices."""
    idx = envelope_indices(len(t), columns, y)
    s = {"alpha": 1.0, "label": None, **style, **over}
    return {"x": np.ascontiguousarray(t[idx], dtype=float), "y": np.ascontiguousarray(y[idx], dtype=float), **s}


def rule(at: float, color: str, lw: float, dash: str, label: str | None = None) -> dict[str, Any]:
    return {"at": float(at), "color": color, "lw": lw, "dash": dash, "alpha": 1.0, "label": label}


def panel(ylabel: str, lines=(), dots=(), hlines=(), vlines=(), legend: bool = False, legend_ncol: int = 1):
    return {
        "ylabel": ylabel,
        "lines": list(lines),
        "dots": list(dots),
        "hlines": list(hlines),
        "vlines": list(vlines),
        "legend": legend,
        "legend_ncol": legend_ncol,
    }


def grid(title: str, rows: int, cols: int, panels: list, t, column_titles=(), xlabel: str = "time (s)"):
    """rows × cols panels (row by row) over t's range; 11 in wide, 1.55 in a row."""
    t0, t1 = (float(t[0]), float(t[-1])) if len(t) else (0.0, 1.0)
    if not t1 > t0:
        t1 = t0 + 1.0
    return {
        "size_in": (11.0, 1.55 * rows + 1.0),
        "rows": rows,
        "cols": cols,
        "title": title,
        "column_titles": list(column_titles) + [""] * (cols - len(column_titles)),
        "xlabel": xlabel,
        "x_range": (t0, t1),
        "panels": panels,
        "footer": [],
    }


def angle_units(revolute: bool) -> tuple[float, str]:
    return (180.0 / np.pi, "deg") if revolute else (1.0, "m")


def _error_units(revolute: bool) -> tuple[float, str]:
    """Errors in the thousandth of their signal's unit: mdeg, or mm."""
    return (180e3 / np.pi, "mdeg") if revolute else (1e3, "mm")


def tracking_grid(t, ref, meas, revolute, joint_names, quantity, derivative, error_scale=1e3, title=None):
    """Left column: reference and measurement; right column: their difference.
    derivative: 0 position, 1 velocity, 2 acceleration (sets the units)."""
    n = ref.shape[1]
    suffix = ["", "/s", "/s²"][derivative]
    panels = []
    for j in range(n):
        scale, unit = angle_units(bool(revolute[j]))
        # Errors in the signal's unit family: mdeg (mm), or the signal's own
        # unit when error_scale says so (accelerations).
        escale, eunit = _error_units(bool(revolute[j])) if error_scale == 1e3 else (scale, unit)
        panels.append(
            panel(
                f"{joint_names[j]}\n({unit}{suffix})",
                [line(t, ref[:, j] * scale, REF_STYLE), line(t, meas[:, j] * scale, MEAS_STYLE)],
                legend=j == 0,
            )
        )
        panels.append(panel(f"error ({eunit}{suffix})", [line(t, (ref[:, j] - meas[:, j]) * escale, ERR_STYLE)]))
    title = title or f"{quantity}: reference and measured, with the error"
    return grid(title, n, 2, panels, t, column_titles=(quantity, "reference − measured"))


def torque_grid(t, tau_cmd, tau_s, tau_max, clipped, joint_names, title=None):
    n = tau_cmd.shape[1]
    panels = []
    for j in range(n):
        lines = [
            line(t, tau_cmd[:, j], dict(color=BLUE, lw=1.0, dash="-"), label="motor command τ_cmd"),
            line(t, tau_s[:, j], dict(color=GREEN, lw=0.9, dash="-"), alpha=0.8, label="sensor τ_s"),
        ]
        hlines = []
        if np.isfinite(tau_max[j]):  # always: the margin to the limit is the point
            for s in (-1, 1):
                hlines.append(rule(s * tau_max[j], "#737373", 0.9, ":", "limit ±τ_max" if s > 0 else None))
        dots = []
        if clipped[:, j].any():
            k = clipped[:, j]
            x, y = t[k].astype(float), tau_cmd[k, j].astype(float)
            dots.append({"x": x, "y": y, "color": PURE_RED, "ms": 2.0, "label": "clipped"})
        panels.append(panel(f"{joint_names[j]}\n(N·m)", lines, dots, hlines, legend=j == 0, legend_ncol=3))
    return grid(title or "torques: motor command and joint torque sensor", n, 1, panels, t)


def cartesian_grid(t, x_d, x, x_err, t0: float, title: str):
    """X_d and X per coordinate with the pose error, world frame. Position in m
    (error in mm). Orientation as the rotation vector of R R₀ᵀ in deg, R₀ the
    desired orientation where the Cartesian motion starts: continuous, unlike
    Bryant angles, which jump by 180° where θ2 passes ±90° (as on the way from
    the upright q = 0) and wrap at ±180°. Error: the rotation vector of R_d Rᵀ
    (mdeg)."""
    from .frames import relative_rotvec

    labels = ["x", "y", "z", "rot. vector x", "rot. vector y", "rot. vector z"]
    x_d, x = relative_rotvec(t, t0, x_d, x)
    panels = []
    start = [rule(t0, "#999999", 0.8, ":")]
    for k in range(6):
        scale, unit, escale, eunit = (1.0, "m", 1e3, "mm") if k < 3 else (180 / np.pi, "deg", 180e3 / np.pi, "mdeg")
        lines = [line(t, x_d[:, k] * scale, REF_STYLE), line(t, x[:, k] * scale, MEAS_STYLE)]
        panels.append(panel(f"{labels[k]} ({unit})", lines, vlines=start, legend=k == 0))
        panels.append(panel(f"{labels[k]} ({eunit})", [line(t, x_err[:, k] * escale, ERR_STYLE)], vlines=start))
    titles = (
        "tool pose; orientation: rotation vector of R R₀ᵀ (R₀: R_d at the dotted line)",
        "pose error: position, rotation vector of R_d Rᵀ",
    )
    return grid(title, 6, 2, panels, t, column_titles=titles)


def run_grids(data: dict[str, Any]) -> list[tuple[str, dict]]:
    """(stem, grid) of the run's grid figures, from lwrsim.viz.figworker.figure_data;
    the run's warnings in each one's footer."""
    a = data["arrays"]
    rev, names, label = data["revolute"], data["names"], data["label"]
    t = a["t"]
    acc_scale = 180 / np.pi if rev.all() else 1.0
    out = [
        ("positions", tracking_grid(t, a["q_d"], a["q"], rev, names, "position", 0, title=f"{label}: joint positions and tracking error")),
        ("velocities", tracking_grid(t, a["qd_d"], a["qd"], rev, names, "velocity", 1, title=f"{label}: joint velocities and their error")),
        ("accelerations", tracking_grid(t, a["qdd_d"], a["qdd"], rev, names, "acceleration", 2, error_scale=acc_scale, title=f"{label}: joint accelerations")),
        ("torques", torque_grid(t, a["tau_cmd"], a["tau_s"], data["tau_max"], a["clipped"], names, title=f"{label}: torques")),
    ]  # fmt: skip
    if "x_d" in a:
        title = f"{label}: tool pose and Cartesian error"
        out.append(("cartesian", cartesian_grid(t, a["x_d"], a["x"], a["x_err"], data["cartesian_start"], title)))
    for _, g in out:
        g["footer"] = warning_lines(data.get("warnings") or [])
    return out


def warning_lines(warnings: list[str], width: int = 150) -> list[str]:
    """The run's warnings as the figures write them (the first 300 characters),
    in lines of at most `width` characters."""
    if not warnings:
        return []
    return textwrap.wrap("WARNING: " + "; ".join(warnings)[:300], width)


def font_file() -> str:
    """The TrueType font the core draws its figures' text with: DejaVu Sans, the
    one matplotlib's figures use, from matplotlib's own files (found without
    importing it)."""
    spec = importlib.util.find_spec("matplotlib")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError(
            "the figures need matplotlib's fonts: install lwrsim with its dependencies (pip install lwrsim)"
        )
    path = Path(next(iter(spec.submodule_search_locations))) / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"
    if not path.is_file():
        raise RuntimeError(f"the figures' font {path} is missing: reinstall matplotlib")
    return str(path)


def _rgb(color: str) -> tuple[int, int, int]:
    return (int(color[1:3], 16), int(color[3:5], 16), int(color[5:7], 16))


def for_core(g: dict, dpi: int) -> dict:
    """The grid in the core renderer's units: pixels, (r, g, b) colours."""
    pt = dpi / 72.0

    def stroke(s):
        return {**s, "color": _rgb(s["color"]), "width": s["lw"] * pt}

    panels = []
    for p in g["panels"]:
        panels.append(
            {
                "ylabel": p["ylabel"],
                "legend": p["legend"],
                "lines": [stroke(s) for s in p["lines"]],
                "hlines": [stroke(s) for s in p["hlines"]],
                "vlines": [stroke(s) for s in p["vlines"]],
                "dots": [{**d, "color": _rgb(d["color"]), "radius": d["ms"] / 2 * pt} for d in p["dots"]],
            }
        )
    w, h = g["size_in"]
    return {
        **{k: g[k] for k in ("rows", "cols", "title", "column_titles", "xlabel", "x_range", "footer")},
        "width": int(round(w * dpi)),
        "height": int(round(h * dpi)),
        "point": pt,
        "panels": panels,
    }


def write_pngs(jobs: list[tuple[Path, dict]], dpi: int) -> list[list[tuple[int, int, int, int]]]:
    """Draws each (path, grid) of `jobs` into a PNG file at its path, by the core,
    side by side: each figure's panel boxes in pixels (x0, y0, x1, y1)."""
    from .. import _core

    boxes = _core.draw_grids([(os.fspath(p), for_core(g, dpi)) for p, g in jobs], font_file())
    return [[(b[0], b[1], b[2], b[3]) for b in fig] for fig in boxes]
