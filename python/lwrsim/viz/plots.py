"""The figures of a run: reference against measurement with the error, per joint,
on a shared time axis, in one unit family (deg with its errors in mdeg; m and
mm for prismatic joints; N·m), every axis labelled with its unit. Lines are
drawn from their min/max envelope per pixel column (what the pixels show)."""

from __future__ import annotations

import re
from typing import Any

import numpy as np

# Figures are built with the object API (no pyplot state, no GUI backend needed):
# they save to PNG anywhere and display as they are in a notebook.
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatterSciNotation

REF_STYLE: dict[str, Any] = dict(color="0.35", lw=1.2, ls="--", label="reference")
MEAS_STYLE: dict[str, Any] = dict(color="C0", lw=1.0, label="measured")
ERR_STYLE: dict[str, Any] = dict(color="C3", lw=0.9)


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


def _angle_units(revolute: bool) -> tuple[float, str]:
    return (180.0 / np.pi, "deg") if revolute else (1.0, "m")


def _error_units(revolute: bool) -> tuple[float, str]:
    """Errors in the thousandth of their signal's unit: mdeg, or mm."""
    return (180e3 / np.pi, "mdeg") if revolute else (1e3, "mm")


def _plot(ax, t, y, columns: int = 700, **style):
    """ax.plot of y(t) from its min/max envelope over `columns` slices (an axis
    is about 500 pixels wide at the default size and dpi): every peak kept,
    a fraction of the points to draw."""
    from .decimate import envelope_indices

    idx = envelope_indices(len(t), columns, y)
    return ax.plot(t[idx], y[idx], **style)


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


def tracking_figure(
    t,
    ref,
    meas,
    revolute,
    joint_names,
    quantity: str,
    derivative: int,
    error_scale: float = 1e3,
    title: str | None = None,
    reuse=None,
):
    """Left column: reference and measurement; right column: their difference.

    derivative: 0 position, 1 velocity, 2 acceleration (sets the units).
    reuse: a tracking figure of the same robot to draw this one in instead (its
    axes and tick labels are kept: most of what a figure costs to make and draw).
    """
    n = ref.shape[1]
    if reuse is None:
        fig, axes = _joint_grid(n, title or f"{quantity}: reference and measured, with the error")
    else:
        fig, axes = reuse, np.array(reuse.axes).reshape(n, 2)
        fig.suptitle(title or f"{quantity}: reference and measured, with the error", fontsize=12)
        for ax in axes.ravel():
            for line in list(ax.lines):
                line.remove()
    suffix = ["", "/s", "/s²"][derivative]
    for j in range(n):
        scale, unit = _angle_units(bool(revolute[j]))
        # Errors in the signal's unit family: mdeg (mm), or the signal's own
        # unit when error_scale says so (accelerations).
        escale, eunit = _error_units(bool(revolute[j])) if error_scale == 1e3 else (scale, unit)
        ax, ax_e = axes[j]
        _plot(ax, t, ref[:, j] * scale, **REF_STYLE)
        _plot(ax, t, meas[:, j] * scale, **MEAS_STYLE)
        ax.set_ylabel(f"{joint_names[j]}\n({unit}{suffix})", fontsize=9)
        _plot(ax_e, t, (ref[:, j] - meas[:, j]) * escale, **ERR_STYLE)
        ax_e.set_ylabel(f"error ({eunit}{suffix})", fontsize=9)
    if reuse is not None:
        for ax in axes.ravel():
            ax.relim()
            ax.autoscale_view()
    axes[0][0].legend(loc="best", fontsize=8)
    axes[0][0].set_title(quantity, fontsize=10)
    axes[0][1].set_title("reference − measured", fontsize=10)
    return finish_figure(fig, axes)


def torque_figure(t, tau_cmd, tau_s, tau_max, clipped, joint_names, title: str | None = None):
    n = tau_cmd.shape[1]
    fig, axes = _joint_grid(n, title or "torques: motor command and joint torque sensor", columns=1)
    for j in range(n):
        ax = axes[j][0]
        _plot(ax, t, tau_cmd[:, j], color="C0", lw=1.0, label="motor command τ_cmd")
        _plot(ax, t, tau_s[:, j], color="C2", lw=0.9, alpha=0.8, label="sensor τ_s")
        if np.isfinite(tau_max[j]):  # always: the margin to the limit is the point
            for s in (-1, 1):
                ax.axhline(s * tau_max[j], color="0.45", lw=0.9, ls=":", label="limit ±τ_max" if s > 0 else None)
        if clipped[:, j].any():
            ax.plot(t[clipped[:, j]], tau_cmd[clipped[:, j], j], "r.", ms=2, label="clipped")
        ax.set_ylabel(f"{joint_names[j]}\n(N·m)", fontsize=9)
    axes[0][0].legend(loc="best", fontsize=8, ncol=3)
    return finish_figure(fig, axes)


def cartesian_figure(t, x_d, x, x_err, t0: float, title: str):
    """X_d and X per coordinate with the pose error, world frame. Position in m
    (error in mm). Orientation as the rotation vector of R R₀ᵀ in deg, R₀ the
    desired orientation where the Cartesian motion starts: continuous, unlike
    Bryant angles, which jump by 180° where θ2 passes ±90° (as on the way from
    the upright q = 0) and wrap at ±180°. Error: the rotation vector of R_d Rᵀ
    (mdeg)."""
    from .frames import relative_rotvec

    fig, axes = _joint_grid(6, title)
    labels = ["x", "y", "z", "rot. vector x", "rot. vector y", "rot. vector z"]
    err_labels = ["x", "y", "z", "rot. vector x", "rot. vector y", "rot. vector z"]
    x_d, x = relative_rotvec(t, t0, x_d, x)
    for k in range(6):
        ax, ax_e = axes[k]
        scale, unit, escale, eunit = (1.0, "m", 1e3, "mm") if k < 3 else (180 / np.pi, "deg", 180e3 / np.pi, "mdeg")
        _plot(ax, t, x_d[:, k] * scale, **REF_STYLE)
        _plot(ax, t, x[:, k] * scale, **MEAS_STYLE)
        ax.set_ylabel(f"{labels[k]} ({unit})", fontsize=9)
        _plot(ax_e, t, x_err[:, k] * escale, **ERR_STYLE)
        ax_e.set_ylabel(f"{err_labels[k]} ({eunit})", fontsize=9)
        for a in (ax, ax_e):
            a.axvline(t0, color="0.6", lw=0.8, ls=":")
    axes[0][0].legend(loc="best", fontsize=8)
    axes[0][0].set_title("tool pose; orientation: rotation vector of R R₀ᵀ (R₀: R_d at the dotted line)", fontsize=10)
    axes[0][1].set_title("pose error: position, rotation vector of R_d Rᵀ", fontsize=10)
    return finish_figure(fig, axes)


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
    figures `stems` (a group of lwrsim.viz.figworker.figure_groups). The tracking
    figures among them are one Figure drawn again with the next signal (made and
    laid out once); a figure drawn again gives the bytes it gives drawn afresh
    (tests/test_figworker.py), so the groups drawn apart give the same files."""
    if stems is None:
        from .figworker import run_figure_stems

        stems = run_figure_stems(data)
    a = data["arrays"]
    rev, names, label = data["revolute"], data["names"], data["label"]
    t = a["t"]
    tracking_fig = None
    tracking = {
        "positions": ("q_d", "q", "position", 0, "joint positions and tracking error"),
        "velocities": ("qd_d", "qd", "velocity", 1, "joint velocities and their error"),
        "accelerations": ("qdd_d", "qdd", "acceleration", 2, "joint accelerations"),
    }
    for stem in stems:
        if stem in tracking:
            ref, meas, quantity, derivative, title = tracking[stem]
            scale = (180 / np.pi if rev.all() else 1.0) if derivative == 2 else 1e3
            tracking_fig = tracking_figure(
                t,
                a[ref],
                a[meas],
                rev,
                names,
                quantity,
                derivative,
                error_scale=scale,
                title=f"{label}: {title}",
                reuse=tracking_fig,
            )
            yield stem, tracking_fig
        elif stem == "torques":
            yield (
                "torques",
                torque_figure(
                    t, a["tau_cmd"], a["tau_s"], data["tau_max"], a["clipped"], names, title=f"{label}: torques"
                ),
            )
        elif stem == "cartesian":
            t0 = data["cartesian_start"]
            yield (
                "cartesian",
                cartesian_figure(t, a["x_d"], a["x"], a["x_err"], t0, f"{label}: tool pose and Cartesian error"),
            )
        elif stem == "path":
            yield "path", path_figure(a["x_d"], a["x"], f"{label}: tool path", arms=data["arms"])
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
    a = result.arrays
    robot = result.robot
    rev, names = robot.revolute, robot.joint_names
    t = a["t"]
    label = f"{result.scenario.name} ({result.scenario['plant']['type']} plant)"
    figures = {
        "positions": tracking_figure(
            t, a["q_d"], a["q"], rev, names, "position", 0, title=f"{label}: joint positions and tracking error"
        ),
        "velocities": tracking_figure(
            t, a["qd_d"], a["qd"], rev, names, "velocity", 1, title=f"{label}: joint velocities and their error"
        ),
        "accelerations": tracking_figure(
            t,
            a["qdd_d"],
            a["qdd"],
            rev,
            names,
            "acceleration",
            2,
            error_scale=180 / np.pi if rev.all() else 1.0,
            title=f"{label}: joint accelerations",
        ),
        "torques": torque_figure(
            t, a["tau_cmd"], a["tau_s"], robot.tau_max, a["clipped"], names, title=f"{label}: torques"
        ),
    }
    if "x_d" in a:
        t0 = result.summary["reference"]["cartesian_start"]
        figures["cartesian"] = cartesian_figure(
            t, a["x_d"], a["x"], a["x_err"], t0, f"{label}: tool pose and Cartesian error"
        )
        figures["path"] = path_figure(a["x_d"], a["x"], f"{label}: tool path", robot=robot, q=a["q"])
    return figures


def reference_figures(arrays: dict, robot, scenario) -> dict[str, Figure]:
    """The reference alone: q_d, q̇_d, q̈_d per joint (and X_d for a Cartesian one)."""
    t = arrays["t"]
    n = robot.dof
    fig, axes = _joint_grid(n, f"{scenario.name}: joint reference q_d, q̇_d, q̈_d", columns=3)
    for j in range(n):
        scale, unit = _angle_units(bool(robot.revolute[j]))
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
