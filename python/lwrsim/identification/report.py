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
    for name, label in (("slow_fast", "slow->1.5x |qd|"), ("slow_fast_acceleration", "slow->1.5x |qdd|"),
                        ("blocks", "last quarter")):
        v = report["validation"][name]
        for model in ("apriori", "identified"):
            lines.append(f"{label + ', ' + ('a priori' if model == 'apriori' else 'identified'):<30}"
                         + "".join(f"{x:>7.3f}" for x in v[model]) + f"{v['total_' + model]:>9.3f}")
    return "\n".join(lines)


def robot_header(robot, data, final, report: dict) -> str:
    """The comment block on top of an identified robot file: provenance, the
    method, the validation table and the residual per joint."""
    from .. import __version__

    lines = [f"Identified by `lwrsim identify` (lwrsim {__version__}) from {data.source}",
             f"({len(data)} samples), a priori: {robot.name}.",
             f"Method: {final._method_label()}."]
    if "prior" in report:
        pr = report["prior"]
        lines.append(f"Prior: the a-priori robot, pseudo-inertias +-{pr['inertia_relative_std']:g} (relative), "
                     + ", ".join(f"{k} +-{v:g}" for k, v in pr["std"].items()) + ".")
    lines += ["", "Held-out validation (link-side torque RMS, N*m):"]
    lines += validation_table(report, robot.joint_names).splitlines()
    lines.append(f"{'residual on every sample':<30}" + "".join(f"{x:>7.3f}" for x in final.residual_std))
    lines.append("")
    rng = final.range
    lines.append("Identified range (rad/s, rad/s^2): |qd| <= "
                 + " ".join(f"{max(-a, b):.2f}" for a, b in zip(rng["qd_min"], rng["qd_max"]))
                 + "; |qdd| <= " + " ".join(f"{max(-a, b):.2f}" for a, b in zip(rng["qdd_min"], rng["qdd_max"])))
    lines.append("Outside it the model rests on the prior. Estimates, sigma and covariance: identification.json.")
    return "\n".join(lines)


def identify_command(robot, data, args) -> int:
    from .validation import load_bounds

    bounds = load_bounds(args.bounds, robot) if args.bounds else None
    final, report = identify_validated(robot, data, method=args.method, what=args.what, side=args.side, bounds=bounds,
                                       regularization=args.regularization, compare_friction=args.compare_friction,
                                       friction_prior=args.friction_prior)
    reg = report["regularization"]
    if "prior" in report:
        pr = report["prior"]
        print(f"prior: the a-priori robot, pseudo-inertias ±{pr['inertia_relative_std']:g} (relative), "
              + ", ".join(f"{k} ±{v:g}" for k, v in pr["std"].items())
              + "; weights: each joint's residual sigma x sqrt(correlation time)")
    print(validation_table(report, robot.joint_names))
    for row in report["friction_law"].get("comparison", []):
        vs = "" if row["v_s"] is None else f" (v_s {row['v_s']:g} rad/s)"
        h = row["slow_fast"]["halves"]
        print(f"friction law {row['law']}{vs}: slow->fast {row['slow_fast']['total_identified']:.3f} "
              f"(halves {h[0]:.3f}, {h[1]:.3f}), last quarter {row['blocks']['total_identified']:.3f}"
              + ("  clearly better" if row["clearly_better"] else ""))
    if "note" in report["friction_law"]:
        print("note: " + report["friction_law"]["note"])
    print("identified on every sample:")
    print(final.table())
    if args.out:
        from ..output.writer import output_directory

        out = Path(args.out)
        names = []
        doc = final.to_dict()
        doc.update(report)
        doc["data"] = data.source
        # Every file into a temporary sibling, renamed into place at the end: a run
        # directory or any other folder is never written into, Ctrl-C leaves nothing.
        with output_directory(out, "identification", args.force) as tmp:
            if final.robot is not None:
                lam = reg["chosen"]
                write_robot(
                    final.robot, tmp / "robot.toml", name=f"{robot.name}_identified",
                    description=f"{robot.name} identified on {Path(data.source).name} ({final.method}"
                                + (f", regularisation {lam:g}" if lam is not None else ", a-priori robot as prior")
                                + ")",
                    header=robot_header(robot, data, final, report))
                names.append("robot.toml")
                doc["robot_file"] = str(out / "robot.toml")
            (tmp / "identification.json").write_text(json.dumps(_finite(doc), indent=2, allow_nan=False) + "\n")
            names.append("identification.json")
            validation_figure(report, robot.joint_names).savefig(tmp / "validation.png", dpi=110)
            names.append("validation.png")
            from .procedure import figure

            figure(final, robot, data).savefig(tmp / "identification.png", dpi=110)
            names.append("identification.png")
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
