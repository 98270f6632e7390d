"""The figures of a run as matplotlib Figures: reference against measurement
with the error, per joint, on a shared time axis, in one unit family (deg with
its errors in mdeg; m and mm for prismatic joints; N·m), every axis labelled
with its unit. What the grid figures show is lwrsim.viz.grids' (the same
description the core draws a run directory's PNG files from); this module draws
it with matplotlib, for a notebook, and draws the 3-D tool path."""

from __future__ import annotations

import re
from typing import Any

import numpy as np

# Figures are built with the object API (no pyplot state, no GUI backend needed):
# they save to PNG anywhere and display as they are in a notebook.
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatterSciNotation

from . import grids


class PlainLogFormatter(LogFormatterSciNotation):
    """The tick labels of a log axis as matplotlib's default writes them (10⁻³,
    2×10⁻³), in plain text with Unicode superscripts instead of mathtext: the
    same labels to the eye, without laying out mathtext for every label (most of
    a log-scale figure's drawing time)."""

    _MATH = re.compile(r"^\$\\mathdefault\{(.*)\}\$$")
    _SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")

    def __call__(self, x, pos=None):
        label = super().__call__(x, pos)
        m = self._MATH.match(label)
        if m is None:
            return label
        body = m.group(1).replace("\\times", "×")
        mantissa, hat, exponent = body.partition("^")
        if hat:
            mantissa += exponent.strip("{}").translate(self._SUPERSCRIPT)
        return mantissa.replace("-", "\N{MINUS SIGN}")


def _joint_grid(n: int, title: str, columns: int = 2):
    fig = Figure(figsize=(11, 1.55 * n + 1.0))
    axes = fig.subplots(n, columns, sharex=True, squeeze=False)
    fig.suptitle(title, fontsize=12)
    return fig, axes


def finish_figure(fig, axes, t_label: str = "time (s)"):
    from matplotlib.ticker import MaxNLocator

    for ax in axes[-1]:
        ax.set_xlabel(t_label)
    for ax in axes.ravel():
        ax.grid(True, lw=0.3, alpha=0.6)
        ax.tick_params(labelsize=8)
        ax.yaxis.set_major_locator(MaxNLocator(nbins=4))
    # Fixed margins in inches: tight_layout measures every tick label (most of
    # the figures' time).
    w, h = fig.get_size_inches()
    rows, cols = axes.shape
    axes_w = (w - 1.05 - 0.9 * (cols - 1)) / cols
    axes_h = (h - 1.25 - 0.22 * (rows - 1)) / rows
    fig.subplots_adjust(
        left=0.9 / w, right=1 - 0.15 / w, bottom=0.55 / h, top=1 - 0.7 / h, wspace=0.9 / axes_w, hspace=0.22 / axes_h
    )
    return fig


def _stroke(s: dict[str, Any]) -> dict[str, Any]:
    return dict(color=s["color"], lw=s["lw"], ls=s["dash"], alpha=s["alpha"], label=s["label"])


def grid_figure(g: dict[str, Any]):
    """A matplotlib Figure of a grid (lwrsim.viz.grids)."""
    rows, cols = g["rows"], g["cols"]
    fig, axes = _joint_grid(rows, g["title"], columns=cols)
    for ax, p in zip(axes.ravel(), g["panels"]):
        for s in p["lines"]:
            ax.plot(s["x"], s["y"], **_stroke(s))
        for r in p["hlines"]:
            ax.axhline(r["at"], **_stroke(r))
        for r in p["vlines"]:
            ax.axvline(r["at"], **_stroke(r))
        for d in p["dots"]:
            ax.plot(d["x"], d["y"], ".", color=d["color"], ms=d["ms"], label=d.get("label"))
        ax.set_ylabel(p["ylabel"], fontsize=9)
        if p["legend"]:
            ax.legend(loc="best", fontsize=8, ncol=p["legend_ncol"])
    for ax, title in zip(axes[0], g["column_titles"]):
        if title:
            ax.set_title(title, fontsize=10)
    return finish_figure(fig, axes, g["xlabel"])


def path_figure(x_d, x, title: str, robot=None, q=None, instants: int = 5, arms=None):
    """The tool point's path in 3-D on equal axes: the reference wide and light
    under the measurement, and the arm (its frame origins joined) at a few
    instants when the robot and q are given (or their points, `arms`, from
    arm_instants)."""
    fig = Figure(figsize=(7, 6.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(x_d[:, 0], x_d[:, 1], x_d[:, 2], color="0.55", lw=3.5, alpha=0.6, label="reference", zorder=1)
    ax.plot(x[:, 0], x[:, 1], x[:, 2], color="C0", lw=1.0, label="measured", zorder=2)
    pts = [x_d[:, :3], np.zeros((1, 3))]
    if arms is None and robot is not None and q is not None:
        from .figworker import arm_instants

        arms = arm_instants(robot, q, instants)
    if arms is not None:
        instants = len(arms)
        for i, p in enumerate(arms):
            shade = 0.75 - 0.55 * i / max(instants - 1, 1)
            ax.plot(
                p[:, 0],
                p[:, 1],
                p[:, 2],
                "-o",
                color=(0.93, 0.45 + 0.3 * shade, shade * 0.6),
                lw=2.5,
                ms=3,
                label="arm at a few instants (light to dark)" if i == 0 else None,
                zorder=3,
            )
        pts.append(arms.reshape(-1, 3))
    ax.plot([0], [0], [0], "k^", ms=7, label="frame 0 (shoulder)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title, fontsize=11)
    allp = np.vstack(pts)
    lo, hi = allp.min(0), allp.max(0)
    c, r = (lo + hi) / 2, max((hi - lo).max() / 2, 0.05)
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1))  # equal axes: the path's true shape
    ax.legend(fontsize=8)
    return fig


def iter_figures(data: dict[str, Any], stems: tuple[str, ...] | None = None):
    """(stem, figure) of the run figures of `data` (lwrsim.viz.figworker.figure_data)
    one at a time, for saving each before the next is drawn: all of them, or the
    figures `stems`."""
    if stems is None:
        from .figworker import run_figure_stems

        stems = run_figure_stems(data)
    made = dict(grids.run_grids(data)) if set(stems) & set(grids.GRID_STEMS) else {}
    for stem in stems:
        if stem in made:
            yield stem, grid_figure(made[stem])
        elif stem == "path":
            a = data["arrays"]
            yield "path", path_figure(a["x_d"], a["x"], f"{data['label']}: tool path", arms=data["arms"])
        else:
            raise ValueError(f"no run figure named {stem!r}")


def iter_run_figures(result):
    """(stem, figure) of run_figures one at a time (iter_figures of the result)."""
    from .figworker import figure_data

    return iter_figures(figure_data(result))


def warm_up() -> None:
    """Loads what the first drawing would (Agg, the fonts, the PNG writer) by
    drawing a small figure with text: lwrsim.viz.figworker does it while the main
    process simulates. Changes no setting."""
    import io

    fig = Figure(figsize=(1, 1))
    ax = fig.subplots()
    ax.plot([0, 1], [0, 1])
    ax.set_title("x")
    fig.savefig(io.BytesIO(), dpi=20, format="png")


def run_figures(result) -> dict[str, Figure]:
    """The standard figures of a run, by file stem."""
    return dict(iter_run_figures(result))


def reference_figures(arrays: dict, robot, scenario) -> dict[str, Figure]:
    """The reference alone: q_d, q̇_d, q̈_d per joint (and X_d for a Cartesian one)."""
    t = arrays["t"]
    n = robot.dof
    fig, axes = _joint_grid(n, f"{scenario.name}: joint reference q_d, q̇_d, q̈_d", columns=3)
    for j in range(n):
        scale, unit = grids.angle_units(bool(robot.revolute[j]))
        for c, (key, suffix) in enumerate((("q_d", ""), ("qd_d", "/s"), ("qdd_d", "/s²"))):
            axes[j][c].plot(t, arrays[key][:, j] * scale, color="C0", lw=1.0)
            axes[j][c].set_ylabel(f"{robot.joint_names[j]} ({unit}{suffix})", fontsize=9)
    for c, title in enumerate(("position", "velocity", "acceleration")):
        axes[0][c].set_title(title, fontsize=10)
    figures = {"reference_joints": finish_figure(fig, axes)}
    if "x_d" in arrays:
        fig, axes = _joint_grid(6, f"{scenario.name}: desired tool pose X_d", columns=1)
        for k, label in enumerate(["x (m)", "y (m)", "z (m)", "θ1 (deg)", "θ2 (deg)", "θ3 (deg)"]):
            scale = 1.0 if k < 3 else 180 / np.pi
            axes[k][0].plot(t, arrays["x_d"][:, k] * scale, color="C0", lw=1.0)
            axes[k][0].set_ylabel(label, fontsize=9)
        figures["reference_pose"] = finish_figure(fig, axes)
    return figures
