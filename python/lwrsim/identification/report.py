"""What `lwrsim identify` prints and writes: the identified robot
(robot.toml), identification.json (estimates, σ, %σ, both validations, the
choices made) and the figures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .robotfile import write_robot
from .validation import identify_validated, validation_figure


def validation_table(report: dict, joint_names: list[str]) -> str:
    head = f"{'held-out RMS (N*m)':<30}" + "".join(f"{n:>7}" for n in joint_names) + f"{'sum sq':>9}"
    lines = [head]
    for name, label in (
        ("slow_fast", "slow->1.5x |qd|"),
        ("slow_fast_acceleration", "slow->1.5x |qdd|"),
        ("blocks", "last quarter"),
    ):
        v = report["validation"][name]
        for model in ("apriori", "identified"):
            lines.append(
                f"{label + ', ' + ('a priori' if model == 'apriori' else 'identified'):<30}"
                + "".join(f"{x:>7.3f}" for x in v[model])
                + f"{v['total_' + model]:>9.3f}"
            )
    return "\n".join(lines)


def robot_header(robot, data, final, report: dict) -> str:
    """The comment block on top of an identified robot file: provenance, the
    method, the validation table and the residual per joint."""
    from .. import __version__

    lines = [
        f"Identified by `lwrsim identify` (lwrsim {__version__}) from {data.source}",
        f"({len(data)} samples), a priori: {robot.name}.",
        f"Method: {final._method_label()}.",
    ]
    if "prior" in report:
        pr = report["prior"]
        lines.append(
            f"Prior: the a-priori robot, pseudo-inertias +-{pr['inertia_relative_std']:g} (relative), "
            + ", ".join(f"{k} +-{v:g}" for k, v in pr["std"].items())
            + "."
        )
    lines += ["", "Held-out validation (link-side torque RMS, N*m):"]
    lines += validation_table(report, robot.joint_names).splitlines()
    lines.append(f"{'residual on every sample':<30}" + "".join(f"{x:>7.3f}" for x in final.residual_std))
    lines.append("")
    rng = final.range
    lines.append(
        "Identified range (rad/s, rad/s^2): |qd| <= "
        + " ".join(f"{max(-a, b):.2f}" for a, b in zip(rng["qd_min"], rng["qd_max"]))
        + "; |qdd| <= "
        + " ".join(f"{max(-a, b):.2f}" for a, b in zip(rng["qdd_min"], rng["qdd_max"]))
    )
    lines.append("Outside it the model rests on the prior. Estimates, sigma and covariance: identification.json.")
    return "\n".join(lines)


FIGURE_DPI = 110


def draw_figure_file(path: str, kind: str, payload, dpi: int = FIGURE_DPI) -> None:
    """One figure of the command as a PNG file: "identification" (payload:
    `identify.figure_data`'s dict) or "validation" (payload: (report, joint
    names)). Run in lwrsim.viz.figworker's process, or here where it cannot start."""
    if kind == "identification":
        from .procedure import draw_figure

        fig = draw_figure(payload)
    else:
        fig = validation_figure(*payload)
    fig.savefig(path, dpi=dpi)


def identify_and_report(
    robot,
    data,
    out: str | Path | None = None,
    force: bool = False,
    *,
    method: str = "consistent",
    what: str = "all",
    side: str = "link",
    bounds: str | Path | None = None,
    regularization: float | None = None,
    compare_friction: bool = False,
    friction_prior: float = 0.0,
) -> int:
    """What `lwrsim identify` does: the fits and the report printed; with `out`,
    the files written into a temporary directory moved into place at the end
    (whole or not at all), the figures drawn by a second process
    (lwrsim.viz.figworker, importing matplotlib and drawing while this one fits)."""
    fit = {
        "method": method,
        "what": what,
        "side": side,
        "bounds": bounds,
        "regularization": regularization,
        "compare_friction": compare_friction,
        "friction_prior": friction_prior,
    }
    if not out:
        return _identify(robot, data, fit, None, None, None)
    from ..output.writer import output_directory
    from ..viz import figworker

    # Every file into a temporary sibling, renamed into place at the end: a run
    # directory or any other folder is never written into, Ctrl-C leaves nothing.
    # The worker's block is the inner one: stopped before the directory is removed.
    with output_directory(Path(out), "identification", force) as tmp, figworker.started() as worker:
        return _identify(robot, data, fit, tmp, worker, Path(out))


class _Figures:
    """The command's figures: each handed to the worker in turn (one job at a
    time), or drawn here where there is none or it died."""

    def __init__(self, tmp: Path, worker) -> None:
        self.tmp, self.worker = tmp, worker
        self.pending: list[tuple[str, str, object]] = []  # the worker's current job
        self.local: list[tuple[str, str, object]] = []  # to draw here

    def _worker_ok(self) -> bool:
        if self.worker is not None and not self.worker.wait():  # it died: its job is drawn here
            self.local += self.pending
            self.worker = None
        self.pending = []
        return self.worker is not None

    def submit(self, name: str, kind: str, payload) -> None:
        job = (name, kind, payload)
        if self._worker_ok() and self.worker.submit_call(
            "lwrsim.identification.report:draw_figure_file", (str(self.tmp / name), kind, payload, FIGURE_DPI)
        ):
            self.pending = [job]
            return
        self.worker = None
        self.local.append(job)

    def finish(self) -> None:
        self._worker_ok()
        for name, kind, payload in self.local:
            draw_figure_file(str(self.tmp / name), kind, payload)


def _identify(robot, data, fit: dict, tmp: Path | None, worker, out: Path | None) -> int:
    from .procedure import figure_data
    from .validation import load_bounds

    figures = _Figures(tmp, worker) if tmp is not None else None

    def on_final(final) -> None:
        if figures is not None:
            figures.submit("identification.png", "identification", figure_data(final, robot, data))

    bounds = load_bounds(fit["bounds"], robot) if fit["bounds"] else None
    final, report = identify_validated(
        robot,
        data,
        method=fit["method"],
        what=fit["what"],
        side=fit["side"],
        bounds=bounds,
        regularization=fit["regularization"],
        compare_friction=fit["compare_friction"],
        friction_prior=fit["friction_prior"],
        on_final=on_final,
    )
    reg = report["regularization"]
    if "prior" in report:
        pr = report["prior"]
        print(
            f"prior: the a-priori robot, pseudo-inertias ±{pr['inertia_relative_std']:g} (relative), "
            + ", ".join(f"{k} ±{v:g}" for k, v in pr["std"].items())
            + "; weights: each joint's residual sigma x sqrt(correlation time)"
        )
    print(validation_table(report, robot.joint_names))
    for row in report["friction_law"].get("comparison", []):
        vs = "" if row["v_s"] is None else f" (v_s {row['v_s']:g} rad/s)"
        h = row["slow_fast"]["halves"]
        print(
            f"friction law {row['law']}{vs}: slow->fast {row['slow_fast']['total_identified']:.3f} "
            f"(halves {h[0]:.3f}, {h[1]:.3f}), last quarter {row['blocks']['total_identified']:.3f}"
            + ("  clearly better" if row["clearly_better"] else "")
        )
    if "note" in report["friction_law"]:
        print("note: " + report["friction_law"]["note"])
    print("identified on every sample:")
    print(final.table())
    if tmp is None or figures is None or out is None:
        return 0
    names = []
    doc = final.to_dict()
    doc.update(report)
    doc["data"] = data.source
    if final.robot is not None:
        lam = reg["chosen"]
        write_robot(
            final.robot,
            tmp / "robot.toml",
            name=f"{robot.name}_identified",
            description=f"{robot.name} identified on {Path(data.source).name} ({final.method}"
            + (f", regularisation {lam:g}" if lam is not None else ", a-priori robot as prior")
            + ")",
            header=robot_header(robot, data, final, report),
        )
        names.append("robot.toml")
        doc["robot_file"] = str(out / "robot.toml")
    (tmp / "identification.json").write_text(json.dumps(_finite(doc), indent=2, allow_nan=False) + "\n")
    names.append("identification.json")
    figures.submit("validation.png", "validation", (report, list(robot.joint_names)))
    figures.finish()
    names += ["validation.png", "identification.png"]
    print(f"written: {', '.join(str(out / n) for n in names)}")
    return 0


def _finite(x):
    """NaN and inf become null: the report is strict JSON."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x
