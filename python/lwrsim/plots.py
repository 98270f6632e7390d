"""The figures of a run: reference against measurement with the error, per joint,
on a shared time axis, in readable units (deg, deg/s, N·m)."""

from __future__ import annotations

import numpy as np

# Figures are built with the object API (no pyplot state, no GUI backend needed):
# they save to PNG anywhere and display as they are in a notebook.
from matplotlib.figure import Figure

REF_STYLE = dict(color="0.35", lw=1.2, ls="--", label="reference")
MEAS_STYLE = dict(color="C0", lw=1.0, label="measured")
ERR_STYLE = dict(color="C3", lw=0.9)


def _angle_units(revolute: bool) -> tuple[float, str]:
    return (180.0 / np.pi, "deg") if revolute else (1.0, "m")


def _joint_grid(n: int, title: str, columns: int = 2):
    fig = Figure(figsize=(11, 1.55 * n + 1.0))
    axes = fig.subplots(n, columns, sharex=True, squeeze=False)
    fig.suptitle(title, fontsize=12)
    return fig, axes


def finish_figure(fig, axes, t_label: str = "time (s)"):
    for ax in axes[-1]:
        ax.set_xlabel(t_label)
    for ax in axes.ravel():
        ax.grid(True, lw=0.3, alpha=0.6)
        ax.tick_params(labelsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return fig


def tracking_figure(t, ref, meas, revolute, joint_names, quantity: str, derivative: int,
                    error_scale: float = 1e3, title: str | None = None):
    """Left column: reference and measurement; right column: their difference.

    derivative: 0 position, 1 velocity, 2 acceleration (sets the units).
    """
    n = ref.shape[1]
    fig, axes = _joint_grid(n, title or f"{quantity}: reference and measured, with the error")
    suffix = ["", "/s", "/s²"][derivative]
    for j in range(n):
        scale, unit = _angle_units(bool(revolute[j]))
        ax, ax_e = axes[j]
        ax.plot(t, ref[:, j] * scale, **REF_STYLE)
        ax.plot(t, meas[:, j] * scale, **MEAS_STYLE)
        ax.set_ylabel(f"{joint_names[j]}\n({unit}{suffix})", fontsize=9)
        err = (ref[:, j] - meas[:, j]) * error_scale
        ax_e.plot(t, err, **ERR_STYLE)
        small = "mrad" if revolute[j] else "mm"
        ax_e.set_ylabel(f"error ({small}{suffix})" if error_scale == 1e3 else f"error ({unit}{suffix})", fontsize=9)
    axes[0][0].legend(loc="best", fontsize=8)
    axes[0][0].set_title(quantity, fontsize=10)
    axes[0][1].set_title("reference − measured", fontsize=10)
    return finish_figure(fig, axes)


def torque_figure(t, tau_cmd, tau_s, tau_max, clipped, joint_names, title: str | None = None):
    n = tau_cmd.shape[1]
    fig, axes = _joint_grid(n, title or "torques: motor command and joint torque sensor", columns=1)
    for j in range(n):
        ax = axes[j][0]
        ax.plot(t, tau_cmd[:, j], color="C0", lw=1.0, label="motor command τ_cmd")
        ax.plot(t, tau_s[:, j], color="C2", lw=0.9, alpha=0.8, label="sensor τ_s")
        if np.isfinite(tau_max[j]) and np.max(np.abs(tau_cmd[:, j])) > 0.5 * tau_max[j]:
            for s in (-1, 1):
                ax.axhline(s * tau_max[j], color="0.5", lw=0.8, ls=":")
        if clipped[:, j].any():
            ax.plot(t[clipped[:, j]], tau_cmd[clipped[:, j], j], "r.", ms=2, label="clipped")
        ax.set_ylabel(f"{joint_names[j]}\n(N·m)", fontsize=9)
    axes[0][0].legend(loc="best", fontsize=8, ncol=3)
    return finish_figure(fig, axes)


def cartesian_figure(t, x_d, x, x_err, t0: float, title: str):
    """X_d and X per coordinate (m, Bryant angles in deg) with the pose error:
    position (mm) and the rotation vector of R_d Rᵀ (mrad), world frame."""
    fig, axes = _joint_grid(6, title)
    labels = ["x", "y", "z", "θ1", "θ2", "θ3"]
    err_labels = ["x", "y", "z", "rot x", "rot y", "rot z"]
    for k in range(6):
        ax, ax_e = axes[k]
        scale, unit, eunit = (1.0, "m", "mm") if k < 3 else (180 / np.pi, "deg", "mrad")
        ax.plot(t, x_d[:, k] * scale, **REF_STYLE)
        ax.plot(t, x[:, k] * scale, **MEAS_STYLE)
        ax.set_ylabel(f"{labels[k]} ({unit})", fontsize=9)
        ax_e.plot(t, x_err[:, k] * 1e3, **ERR_STYLE)
        ax_e.set_ylabel(f"{err_labels[k]} ({eunit})", fontsize=9)
        for a in (ax, ax_e):
            a.axvline(t0, color="0.6", lw=0.8, ls=":")
    axes[0][0].legend(loc="best", fontsize=8)
    axes[0][0].set_title("tool pose (dotted line: start of the Cartesian motion)", fontsize=10)
    axes[0][1].set_title("pose error: position, rotation vector of R_d Rᵀ", fontsize=10)
    return finish_figure(fig, axes)


def path_figure(x_d, x, title: str):
    """The tool point's path in 3-D, desired and measured."""
    fig = Figure(figsize=(7, 6.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(x_d[:, 0], x_d[:, 1], x_d[:, 2], **REF_STYLE)
    ax.plot(x[:, 0], x[:, 1], x[:, 2], color="C0", lw=1.0, label="measured")
    ax.plot([0], [0], [0], "k^", ms=7, label="frame 0 (shoulder)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title, fontsize=11)
    lo, hi = np.minimum(x_d.min(0), 0)[:3], np.maximum(x_d.max(0), 0)[:3]
    c, r = (lo + hi) / 2, max((hi - lo).max() / 2, 0.05)
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.legend(fontsize=8)
    return fig


def run_figures(result) -> dict[str, Figure]:
    """The standard figures of a run, by file stem."""
    a = result.arrays
    robot = result.robot
    rev, names = robot.revolute, robot.joint_names
    t = a["t"]
    label = f"{result.scenario.name} ({result.scenario['plant']['type']} plant)"
    figures = {
        "positions": tracking_figure(t, a["q_d"], a["q"], rev, names, "position", 0,
                                     title=f"{label}: joint positions and tracking error"),
        "velocities": tracking_figure(t, a["qd_d"], a["qd"], rev, names, "velocity", 1,
                                      title=f"{label}: joint velocities and their error"),
        "accelerations": tracking_figure(t, a["qdd_d"], a["qdd"], rev, names, "acceleration", 2,
                                         error_scale=180 / np.pi if rev.all() else 1.0,
                                         title=f"{label}: joint accelerations"),
        "torques": torque_figure(t, a["tau_cmd"], a["tau_s"], robot.tau_max, a["clipped"], names,
                                 title=f"{label}: torques"),
    }
    if "x_d" in a:
        t0 = result.summary["reference"]["cartesian_start"]
        figures["cartesian"] = cartesian_figure(t, a["x_d"], a["x"], a["x_err"], t0, f"{label}: tool pose and Cartesian error")
        figures["path"] = path_figure(a["x_d"], a["x"], f"{label}: tool path")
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
