"""One scenario on two plants with the same controller: overlays, differences,
and a summary of how far apart every signal is (docs/model.md §22, scenario 4)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import UsageError
from ..output.result import Result, _write_text, write_figures
from ..output.writer import check_target, output_directory
from ..scenario import Scenario
from .plan import apply_overrides, as_scenario, run

if TYPE_CHECKING:
    from matplotlib.figure import Figure

COMPARED = ("q", "qd", "qdd", "tau_cmd", "tau_s", "e")


@dataclass
class Comparison:
    scenario: Scenario
    results: dict[str, Result]  # by plant name
    summary: dict[str, Any]
    out_dir: Path | None = None

    def figures(self) -> dict[str, Figure]:
        return comparison_figures(self)

    def report(self, out: str | Path | None = None, force: bool = False) -> Path:
        """Writes the comparison's self-contained HTML report (default OUT_DIR/report.html);
        an existing file is replaced only with force=True."""
        from ..viz.report import ReportError, comparison_report

        if out is not None:
            return comparison_report(self, Path(out), force)
        if self.out_dir is None:
            raise ReportError("no output file: give out= (the comparison has no output directory)")
        return comparison_report(self, Path(self.out_dir) / "report.html", force)

    def save(self, out: str | Path, force: bool = False) -> Path:
        """comparison.json, the figures and one run directory per plant, in a
        directory that appears complete or not at all (lwrsim.output.writer)."""
        out = Path(out)
        with output_directory(out, "comparison", force) as tmp:
            for plant, result in self.results.items():
                result.write_files(tmp / plant)
                result.out_dir = out / plant
            _write_text(tmp / "comparison.json", json.dumps(self.summary, indent=2) + "\n")
            if self.scenario["output"]["figures"]:
                write_figures(tmp, self.figures(), self.scenario["output"]["dpi"])
        self.out_dir = out
        return out


def compare(
    scenario: str | Path | Scenario,
    plants: tuple[str, str] = ("analytic", "mujoco"),
    out: str | Path | None = None,
    force: bool = False,
    **settings: Any,
) -> Comparison:
    """Runs `scenario` on both plants (same reference, controller, timing) and
    measures their differences, signal by signal and joint by joint."""
    if len(plants) != 2 or plants[0] == plants[1]:
        raise UsageError(f"compare needs two different plants, got {plants!r}")
    base = apply_overrides(as_scenario(scenario), None, settings)
    if out is not None:
        check_target(out, force)  # refused before anything runs
    results = {p: run(base, plant=p) for p in plants}
    a, b = (results[p] for p in plants)
    if a.arrays["t"].shape != b.arrays["t"].shape:
        raise RuntimeError("the two runs logged different numbers of samples")
    names = a.robot.joint_names
    diff: dict[str, Any] = {}
    for sig in COMPARED:
        d = a.arrays[sig] - b.arrays[sig]
        diff[sig] = {
            name: {"max": float(np.max(np.abs(d[:, j]))), "rms": float(np.sqrt(np.mean(d[:, j] ** 2)))}
            for j, name in enumerate(names)
        }
        diff[sig]["all_joints_max"] = float(np.max(np.abs(d)))
    summary = {
        "scenario": base.name,
        "plants": list(plants),
        "difference": f"{plants[0]} minus {plants[1]}",
        "units": "rad, rad/s, rad/s^2, N*m",
        "signals": diff,
        "tracking": {
            p: {
                "max_position_error": r.summary["max_position_error"],
                "max_velocity_error": r.summary["max_velocity_error"],
                "wall_time": r.summary["wall_time"],
            }
            for p, r in results.items()
        },
    }
    comp = Comparison(scenario=results[plants[0]].scenario, results=results, summary=summary)
    if out is not None:
        comp.save(out, force)
    return comp


def comparison_figures(comp: Comparison) -> dict[str, Figure]:
    # matplotlib only when figures are drawn (0.3 s of every command's start otherwise).
    from matplotlib.figure import Figure

    from ..viz.plots import finish_figure

    plants = list(comp.results)
    a, b = (comp.results[p] for p in plants)
    robot = a.robot
    t = a.arrays["t"]
    n = robot.dof
    out = {}
    for sig, label, scale, unit in (("q", "position", 180 / np.pi, "deg"), ("tau_cmd", "motor torque", 1.0, "N·m")):
        fig = Figure(figsize=(11, 1.55 * n + 1.0))
        axes = fig.subplots(n, 2, sharex=True, squeeze=False)
        fig.suptitle(f"{comp.scenario.name}: {label} on the {plants[0]} and {plants[1]} plants", fontsize=12)
        for j in range(n):
            ax, ax_d = axes[j]
            ax.plot(t, a.arrays[sig][:, j] * scale, color="C0", lw=1.0, label=plants[0])
            ax.plot(t, b.arrays[sig][:, j] * scale, color="C1", lw=1.0, ls="--", label=plants[1])
            ax.set_ylabel(f"{robot.joint_names[j]}\n({unit})", fontsize=9)
            d = a.arrays[sig][:, j] - b.arrays[sig][:, j]
            if sig == "q":
                ax_d.plot(t, d * 1e6, color="C3", lw=0.9)
                ax_d.set_ylabel("difference (µrad)", fontsize=9)
            else:
                ax_d.plot(t, d, color="C3", lw=0.9)
                ax_d.set_ylabel("difference (N·m)", fontsize=9)
        axes[0][0].legend(fontsize=8)
        axes[0][1].set_title(f"{plants[0]} − {plants[1]}", fontsize=10)
        out[f"compare_{'positions' if sig == 'q' else 'torques'}"] = finish_figure(fig, axes)
    return out
