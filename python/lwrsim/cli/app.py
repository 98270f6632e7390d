"""The `lwrsim` command."""

from __future__ import annotations

import argparse
import sys
from datetime import datetime
from pathlib import Path

import numpy as np

from .._core import IGM_DEFAULTS, NAMES, __version__, bryant_to_rotation
from ..errors import USER_ERRORS, UsageError
from ..model.robot import PARAMS_PER_JOINT, Robot, builtin_robots
from ..scenario import PLANTS, Scenario, ScenarioError, builtin_scenarios
from . import viz as viz_commands


def _robot_report(robot: Robot) -> str:
    deg = np.degrees
    lines = [f"{robot.name}: {robot.description}", f"file: {robot.source}", ""]
    lines.append("Modified DH table (Khalil-Kleinfinger)")
    lines.append(f"{'joint':>8} {'sigma':>5} {'alpha(deg)':>10} {'d(m)':>8} {'theta0(deg)':>11} {'r(m)':>8}")
    for name, (sigma, alpha, d, th, r) in zip(robot.joint_names, robot.mdh):
        lines.append(f"{name:>8} {int(sigma):>5} {deg(alpha):>10.2f} {d:>8.4f} {deg(th):>11.2f} {r:>8.4f}")
    g = robot.gravity_vector
    lines.append(f"gravity (world): [{g[0]:g}, {g[1]:g}, {g[2]:g}] m/s^2")
    for label, t in (("base", robot.base), ("tool", robot.tool)):
        lines.append(f"{label} transform: translation [{', '.join(f'{x:g}' for x in t[:3, 3])}] m, "
                     f"rotation {'identity' if np.allclose(t[:3, :3], np.eye(3)) else np.round(t[:3, :3], 6).tolist()}")
    lines.append("")
    lines.append("Standard parameters (SI; inertia about O_j in frame j)")
    names = ["Ia", "Fvm", "Fcm", "offm", "XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M", "Fvl", "Fcl", "offl"]
    lines.append(f"{'param':>6} " + " ".join(f"{n:>10}" for n in robot.joint_names))
    chi = robot.parameters().reshape(robot.dof, PARAMS_PER_JOINT)
    for k, name in enumerate(names):
        lines.append(f"{name:>6} " + " ".join(f"{chi[j, k]:>10.5g}" for j in range(robot.dof)))
    lines.append("")
    lines.append("Limits")
    lines.append(f"{'joint':>8} {'q_min':>10} {'q_max':>10} {'qd_max':>10} {'qdd_max':>10} {'tau_max':>9}")
    for j, name in enumerate(robot.joint_names):
        rev = robot.revolute[j]
        f = np.degrees if rev else (lambda x: x)
        u = "deg" if rev else "m"
        lines.append(
            f"{name:>8} {f(robot.q_min[j]):>7.1f}{u:>3} {f(robot.q_max[j]):>7.1f}{u:>3} "
            f"{f(robot.qd_max[j]):>6.1f}{u + '/s':>4} "
            + (f"{f(robot.qdd_max[j]):>6.1f}{u + '/s2':>4} " if np.isfinite(robot.qdd_max[j]) else f"{'unknown':>10} ")
            + f"{robot.tau_max[j]:>5.1f} N*m"
        )
    lines.append("")
    lines.append("Physical consistency (inertia about the centre of mass)")
    lines.append(f"{'joint':>8} {'mass(kg)':>9} {'com (m, frame j)':>28} {'principal moments (kg*m^2)':>36} {'triangle':>9}  ok")
    for name, c in zip(robot.joint_names, robot.consistency()):
        com = " ".join(f"{x:>8.4f}" for x in c.com)
        ev = " ".join(f"{x:>11.3e}" for x in c.eigenvalues)
        lines.append(f"{name:>8} {c.mass:>9.4f} {com:>28} {ev:>36} {c.triangle_margin:>9.2%}  {'yes' if c.consistent else 'NO'}")
    total = sum(c.mass for c in robot.consistency())
    lines.append(f"total mass {total:.3f} kg")
    return "\n".join(lines)


def _robot_with_chain(args) -> Robot:
    """The robot argument; a URDF read between --base and --tip when given."""
    if args.base or args.tip:
        if not str(args.robot).lower().endswith(".urdf"):
            raise UsageError("--base and --tip apply to a URDF robot only")
        return Robot.from_urdf(args.robot, base=args.base, tip=args.tip)
    return Robot.load(args.robot)


def _cmd_robot(args) -> int:
    robot = _robot_with_chain(args)
    print(_robot_report(robot))
    return 0


def _cmd_export(args) -> int:
    robot = _robot_with_chain(args)
    if not (args.urdf or args.mjcf):
        raise UsageError("export: give --urdf FILE and/or --mjcf FILE")
    from ..output.writer import output_files
    from ..plants.mjcf import write_mjcf
    from ..urdf import write_urdf

    targets = [(kind, Path(f)) for kind, f in (("URDF", args.urdf), ("MJCF", args.mjcf)) if f]
    # Both files or neither: each written to a temporary sibling, renamed together at the end.
    with output_files([path for _, path in targets], args.force) as tmps:
        for (kind, _), tmp in zip(targets, tmps):
            (write_urdf if kind == "URDF" else write_mjcf)(robot, tmp, force=True)
    for kind, path in targets:
        print(f"{kind} written to {path}")
    return 0


def _cmd_fk(args) -> int:
    robot = Robot.load(args.robot)
    q = np.array(args.q, dtype=float)
    if q.size != robot.dof:
        raise UsageError(f"fk: {robot.name} has {robot.dof} joints, got {q.size} values")
    if args.deg:
        q = np.radians(q)
    x = _clean(robot.pose(q))
    t = _clean(robot.dgm(q))
    print(f"q (rad): {np.array2string(_clean(q), precision=6)}")
    print(f"position (m): x {x[0]:.6f}  y {x[1]:.6f}  z {x[2]:.6f}")
    print(f"Bryant angles (rad): {x[3]:.6f} {x[4]:.6f} {x[5]:.6f}   (deg): "
          f"{np.degrees(x[3]):.4f} {np.degrees(x[4]):.4f} {np.degrees(x[5]):.4f}")
    print("transform (world -> tool):")
    print(np.array2string(t, precision=6, suppress_small=True))
    return 0


def _clean(a, digits: int = 6):
    """Rounded to what is printed, without negative zeros (-1e-17 prints as 0.000000)."""
    return np.round(np.asarray(a, dtype=float), digits) + 0.0


def _parse_settings(items: list[str]) -> dict:
    """--set key=value pairs; values are read as TOML values (numbers, lists, true),
    anything else as a string."""
    from ..tomlread import tomllib

    out = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ScenarioError(f"--set {item!r}: expected section.field=value, e.g. controller.omega=20")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        out[key.strip()] = value
    return out


def _scenario_args(args, suffix: str) -> tuple[Scenario, Path, dict]:
    """The scenario, the output folder (default runs/NAME{suffix}-TIMESTAMP) and the
    --set / --no-figures overrides of a scenario command."""
    settings = _parse_settings(args.set or [])
    if args.no_figures:
        settings["output.figures"] = False
    scenario = Scenario.load(args.scenario)
    out = Path(args.out) if args.out else _default_out(scenario.name + suffix)
    return scenario, out, settings


def _default_out(name: str) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{name}-{stamp}"


def _print_run(result, out: Path | None) -> None:
    s = result.summary
    deg = np.degrees
    print(f"scenario {s['scenario']}: {result.scenario['controller']['type']} on the {s['plant']} plant, "
          f"{s['simulated_time']:.3f} s simulated in {s['wall_time'] * 1e3:.1f} ms "
          f"({s['real_time_factor']:.0f}x real time)")
    ref = s["reference"]
    if "limiting_joints" in ref:  # a joint reference: which joint sets each segment
        segments = ", ".join(f"{d:.3f} s ({j or '-'}, {k})" for d, j, k in
                             zip(ref["segment_durations"], ref["limiting_joints"], ref["limiting_kinds"]))
    else:  # a Cartesian reference: the joint approach, then the Cartesian segments
        segments = (f"joint approach {ref['cartesian_start']:.3f} s, then Cartesian "
                    + ", ".join(f"{d:.3f} s" for d in ref["segment_durations"]))
    print(f"reference: {ref['type']}, {ref['duration']:.3f} s, segments {segments}")
    print(f"{'joint':>8} {'max|e| (rad)':>13} {'rms e (rad)':>12} {'max|ed| (rad/s)':>16} {'max|tau| (N*m)':>15} {'clipped':>8}")
    for name, j in s["joints"].items():
        print(f"{name:>8} {j['max_position_error']:>13.3e} {j['rms_position_error']:>12.3e} "
              f"{j['max_velocity_error']:>16.3e} {j['max_torque']:>15.2f} {j['clipped_samples']:>8d}")
    print(f"max position error {s['max_position_error']:.3e} rad ({deg(s['max_position_error']):.2e} deg), "
          f"max velocity error {s['max_velocity_error']:.3e} rad/s, clipped samples {s['clipped_samples']}")
    for phase, ph in s.get("phases", {}).items():
        worst = max(ph["max_position_error"], key=ph["max_position_error"].get)
        line = (f"{phase} ({ph['start']:.3f} to {ph['end']:.3f} s): max|e| {ph['max_position_error'][worst]:.3e} rad "
                f"({worst}), max|ed| {ph['max_velocity_error']:.3e} rad/s")
        cart = s.get("cartesian", {})
        if phase == "cartesian" and "max_position_error" in cart:
            line += (f"; at the tool {cart['max_position_error'] * 1e6:.1f} um (t = {cart['t_max_position_error']:.3f} s), "
                     f"{cart['max_orientation_error'] * 1e3:.3f} mrad (t = {cart['t_max_orientation_error']:.3f} s)")
        print(line)
    for w in s.get("warnings", []):
        print(f"WARNING: {w}")
    if out is not None:
        figures = ", figures" if result.scenario["output"]["figures"] else ""
        series = "timeseries.csv/.npz" if result.scenario["output"]["csv"] else "timeseries.npz"
        print(f"written to {out}/ (summary.json, {series}, scenario.toml{figures})")


# Runs this long get a line on stderr before the loop (what is about to be done and written).
LONG_RUN_SAMPLES = 1_000_000


class _Progress:
    """The loop's progress on stderr: a tqdm bar on a terminal only; a run of many
    samples also says, before it starts, how long it is and how big its CSV will be."""

    def __init__(self, label: str, csv_columns: int):
        self.label, self.csv_columns, self.bar = label, csv_columns, None

    def __call__(self, k: int, samples: int) -> None:
        if k == 0:
            if samples >= LONG_RUN_SAMPLES:
                # About 8 bytes a value in the CSV (measured: 1.49 GB for 2e6 samples of 92 columns).
                size = (f", timeseries.csv about {samples * self.csv_columns * 8 / 1e9:.1f} GB before decimation "
                        "(--no-csv skips it, --decimate K keeps every K-th sample)"
                        if self.csv_columns else "")
                print(f"lwrsim: {self.label}: {samples} samples{size}", file=sys.stderr, flush=True)
            if sys.stderr.isatty():
                from tqdm import tqdm

                self.bar = tqdm(total=samples, unit="samples", unit_scale=True, desc=self.label, leave=False)
        elif self.bar is not None:
            self.bar.update(k - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _cmd_run(args) -> int:
    import contextlib

    from ..viz import figworker

    # The figures are drawn by a second process started now, while this one
    # loads, simulates and writes the tables (lwrsim.viz.figworker).
    with contextlib.nullcontext() if args.no_figures else figworker.started():
        return _run_and_write(args)


def _run_and_write(args) -> int:
    from ..runner.plan import run

    scenario, out, settings = _scenario_args(args, "")
    if args.no_csv:
        settings["output.csv"] = False
    if args.decimate is not None:
        settings["output.decimate"] = args.decimate
    csv_columns = 0 if args.no_csv else 1 + 13 * scenario.robot().dof
    progress = _Progress(f"running {scenario.name}", csv_columns)
    try:
        result = run(scenario, plant=args.plant, out=out, force=args.force, progress=progress, **settings)
    finally:
        progress.close()
    if args.format == "mat":
        result.to_mat(out / "timeseries.mat")
    _print_run(result, out)
    viz_commands.after_run(args, result, out)
    return 0


def _cmd_compare(args) -> int:
    from ..runner.comparison import compare

    scenario, out, settings = _scenario_args(args, "-compare")
    comp = compare(scenario, plants=tuple(args.plants), out=out, force=args.force, **settings)
    if args.format == "mat":
        for r in comp.results.values():
            assert r.out_dir is not None  # each result was saved under out
            r.to_mat(r.out_dir / "timeseries.mat")
    s = comp.summary
    print(f"scenario {s['scenario']} on the {s['plants'][0]} and {s['plants'][1]} plants ({s['difference']})")
    print(f"{'joint':>8} {'max|dq| (rad)':>14} {'rms dq (rad)':>13} {'max|dqd| (rad/s)':>17} {'max|dtau| (N*m)':>16}")
    sig = s["signals"]
    for name in comp.results[s["plants"][0]].robot.joint_names:
        print(f"{name:>8} {sig['q'][name]['max']:>14.3e} {sig['q'][name]['rms']:>13.3e} "
              f"{sig['qd'][name]['max']:>17.3e} {sig['tau_cmd'][name]['max']:>16.3e}")
    for p, tr in s["tracking"].items():
        print(f"{p}: max tracking error {tr['max_position_error']:.3e} rad, wall time {tr['wall_time'] * 1e3:.1f} ms")
    figures = "overlay and difference figures, " if comp.scenario["output"]["figures"] else ""
    print(f"written to {out}/ (comparison.json, {figures}one run directory per plant)")
    viz_commands.after_compare(args, comp, out)
    return 0


def _cmd_reference(args) -> int:
    from ..runner.plan import reference

    scenario, out, settings = _scenario_args(args, "-reference")
    arrays = reference(scenario, out=out, force=args.force, **settings)
    t, q = arrays["t"], arrays["q_d"]
    step = np.abs(np.diff(q, axis=0)).max() if len(t) > 1 else 0.0
    print(f"reference of {scenario.name}: {scenario['reference']['type']}, {t[-1]:.3f} s, {len(t)} samples "
          f"at {scenario['timing']['ts']:g} s")
    print(f"largest change of q_d in one sample: {step:.3e} rad; max |qd_d| {np.abs(arrays['qd_d']).max():.3f} rad/s, "
          f"max |qdd_d| {np.abs(arrays['qdd_d']).max():.3f} rad/s^2")
    figures = ", figures" if not args.no_figures and settings.get("output.figures", True) else ""
    print(f"written to {out}/ (reference.csv, reference.npz{figures})")
    return 0


def _cmd_list(args) -> int:
    print("scenarios:")
    for name in builtin_scenarios():
        sc = Scenario.load(name)
        print(f"  {name:<12} {sc.resolved['description']}")
    print("robots:")
    for name in builtin_robots():
        print(f"  {name:<16} {Robot.load(name).description}")
    from ..study.studyfile import Study, builtin_studies

    print("studies (lwrsim sweep NAME):")
    for name in builtin_studies():
        print(f"  {name:<12} {Study.load(name).doc.get('description', '')}")
    return 0


def _cmd_ik(args) -> int:
    robot = Robot.load(args.robot)
    x = np.array(args.pose, dtype=float)
    if args.deg:
        x[3:] = np.radians(x[3:])
    if args.seed is None:
        # The natural posture, bent out of the stretched singular q = 0: the elbow
        # (4th joint) +0.5 rad and the wrist (6th) -0.5 rad, the rest 0, within limits.
        seed = np.zeros(robot.dof)
        seed[3:4], seed[5:6] = 0.5, -0.5
        seed = np.clip(seed, robot.q_min, robot.q_max)
    else:
        seed = np.array(args.seed, dtype=float)
        if seed.size != robot.dof:
            raise UsageError(f"ik: {robot.name} has {robot.dof} joints, --seed got {seed.size} values")
        if args.deg:
            seed = np.radians(seed)
    q, rep = robot.igm(x, seed, objective=args.objective)
    t = robot.dgm(q)
    r_d = bryant_to_rotation(x[3:])
    ep = np.linalg.norm(t[:3, 3] - x[:3])
    m = r_d @ t[:3, :3].T
    eo = 0.5 * np.linalg.norm([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])  # sin of the angle
    print(f"pose (m, rad): {np.array2string(_clean(x), precision=6)}")
    print(f"q (rad): {np.array2string(_clean(q), precision=6)}")
    print(f"q (deg): {np.array2string(_clean(np.degrees(q), 4), precision=4)}")
    print(f"report: converged in {rep.iterations} iterations ({rep.restarts} restarts), residual "
          f"{rep.residual_p:.2e} m, {rep.residual_o:.2e} rad, sigma_min(J) {rep.sigma_min:.4f}")
    print(f"check (DGM of q): position error {ep:.2e} m, rotation error {eo:.2e} rad")
    return 0


def _cmd_identify(args) -> int:
    from ..identification.procedure import Measurements

    if args.out:
        from ..output.writer import check_target

        check_target(args.out, args.force)  # refused before the fit, not after it
    robot = Robot.load(args.robot)
    data = Measurements.load(args.data).select(start=args.start, step=args.step)
    print(f"data: {data.source}, {len(data)} samples; robot: {robot.name}")
    if args.method == "consistent" or args.validate or args.bounds:
        from ..identification.report import identify_command

        return identify_command(robot, data, args)
    from ..identification.procedure import identify_measurements

    ident = identify_measurements(robot, data, side=args.side, what=args.what, method=args.method)
    print(ident.table())
    if args.out:
        written = ident.write(args.out, robot=robot, data=data, force=args.force)
        print(f"written: {', '.join(str(p) for p in written)}")
    return 0


def _cmd_excite(args) -> int:
    from ..identification.excitation import check_excitation_output, design, write_excitation
    from ..output.writer import check_target

    out = check_target(Path(args.out) if args.out else _default_out("excitation"), args.force)
    check_excitation_output(args.periods, args.ts, args.period)  # before the design, not after it
    robot = Robot.load(args.robot)
    traj, info = design(robot, period=args.period, harmonics=args.harmonics, speed=args.speed,
                        acceleration=args.acceleration, margin=args.margin, side=args.side, seed=args.seed)
    written = write_excitation(traj, robot, info, out, periods=args.periods, ts=args.ts, plant=args.plant,
                               force=args.force)
    print(f"excitation for {robot.name}: {args.harmonics} harmonics, period {args.period:g} s, {args.periods} periods")
    print(f"condition number of the {args.side}-side base regressor ({info['base_parameters']} parameters): "
          f"{info['condition_initial']:.4g} at the random start, {info['condition']:.4g} optimised ({info['optimizer']})")
    print(f"{'joint':>8} {'max|qd| (rad/s)':>16} {'limit':>8} {'max|qdd| (rad/s2)':>18} {'limit':>8}")
    for j, name in enumerate(robot.joint_names):
        print(f"{name:>8} {info['max_abs_qd'][j]:>16.3f} {info['qd_max'][j]:>8.3f} {info['max_abs_qdd'][j]:>18.3f} "
              f"{info['qdd_max'][j]:>8.3f}")
    print(f"written: {', '.join(str(p) for p in written)} (run the scenario with `lwrsim run {written[0]}`)")
    return 0
def _cmd_sweep(args) -> int:
    from ..study.studyfile import sweep_command

    return sweep_command(args)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lwrsim", description="Simulator of a controlled KUKA LWR 4 and other serial arms.")
    p.add_argument("--version", action="version", version=f"lwrsim {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("robot", help="print a robot's MDH table, parameters, limits and consistency check")
    r.add_argument("robot", nargs="?", default=None,
                   help=f"built-in name ({', '.join(builtin_robots())}), a robot TOML file or a URDF; default kuka_lwr4")
    ex = sub.add_parser("export", help="write a robot as a URDF and/or MuJoCo MJCF file")
    ex.add_argument("robot", help="built-in name, robot TOML file or URDF")
    ex.add_argument("--urdf", metavar="FILE", help="URDF file to write (reads back exactly into lwrsim)")
    ex.add_argument("--mjcf", metavar="FILE", help="MuJoCo MJCF file to write")
    ex.add_argument("--force", action="store_true", help="replace existing files (never a file of a run directory)")
    ex.set_defaults(func=_cmd_export)
    for sp in (r, ex):
        sp.add_argument("--base", default=None, help="URDF only: the base link (default: the root link)")
        sp.add_argument("--tip", default=None, help="URDF only: the tip link (default: the end of the chain)")
    r.set_defaults(func=_cmd_robot)

    fk = sub.add_parser("fk", help="print the tool pose for joint values q1..qn")
    fk.add_argument("q", nargs="+", type=float, help="joint values (rad, or degrees with --deg)")
    fk.add_argument("--deg", action="store_true", help="joint values in degrees")
    fk.add_argument("--robot", default=None, help="robot name or file (default kuka_lwr4)")
    fk.set_defaults(func=_cmd_fk)

    ls = sub.add_parser("list", help="list the built-in scenarios and robots")
    ls.set_defaults(func=_cmd_list)

    run = sub.add_parser("run", help="run a scenario and write its run directory")
    run.add_argument("scenario", help=f"built-in name ({', '.join(builtin_scenarios())}) or a scenario TOML file")
    run.add_argument("--plant", choices=PLANTS, default=None, help="override the scenario's plant")
    run.add_argument("--out", default=None, help="run directory (default runs/NAME-TIMESTAMP)")
    run.add_argument("--set", action="append", metavar="KEY=VALUE",
                     help="override a scenario field, e.g. --set controller.omega=20 (repeatable)")
    run.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    run.add_argument("--format", choices=["npz", "mat"], default="npz",
                     help="mat: also write timeseries.mat (MATLAB, the names of timeseries.npz)")
    viz_commands.add_report_option(run)
    run.add_argument("--no-csv", action="store_true", help="skip timeseries.csv (the .npz holds the same)")
    run.add_argument("--decimate", type=int, default=None, metavar="K",
                     help="keep every K-th sample in timeseries.csv/.npz (the summary uses all)")
    run.add_argument("--force", action="store_true", help="replace a previous output in --out")
    run.set_defaults(func=_cmd_run)

    cmp_ = sub.add_parser("compare", help="run a scenario on two plants and compare every signal")
    cmp_.add_argument("scenario", help="built-in name or a scenario TOML file")
    cmp_.add_argument("--plants", nargs=2, default=["analytic", "mujoco"], choices=PLANTS,
                      metavar="PLANT", help="the two plants (default: analytic mujoco)")
    cmp_.add_argument("--out", default=None, help="output directory (default runs/NAME-compare-TIMESTAMP)")
    cmp_.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario field (repeatable)")
    cmp_.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    cmp_.add_argument("--format", choices=["npz", "mat"], default="npz",
                      help="mat: also write timeseries.mat in each plant's run directory")
    cmp_.add_argument("--force", action="store_true", help="replace a previous output in --out")
    cmp_.set_defaults(func=_cmd_compare)

    ref = sub.add_parser("reference", help="generate a scenario's reference alone (q_d, its rates, X_d) with figures")
    ref.add_argument("scenario", help="built-in name or a scenario TOML file")
    ref.add_argument("--out", default=None, help="output directory (default runs/NAME-reference-TIMESTAMP)")
    ref.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario field (repeatable)")
    ref.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    ref.add_argument("--force", action="store_true", help="replace a previous output in --out")
    ref.set_defaults(func=_cmd_reference)

    ik = sub.add_parser("ik", help="print joint values reaching a tool pose x y z theta1 theta2 theta3 (Bryant angles)")
    ik.add_argument("pose", nargs=6, type=float, metavar="X", help="x y z (m) and Bryant angles (rad, or degrees with --deg)")
    ik.add_argument("--deg", action="store_true", help="angles (and --seed) in degrees")
    ik.add_argument("--seed", nargs="+", type=float, default=None, help="joint values to start from (the answer is the nearest)")
    ik.add_argument("--objective", choices=NAMES["objective"], default=IGM_DEFAULTS["objective"],
                    help="null-space objective: stay near the seed (default) or away from the joint limits")
    ik.add_argument("--robot", default=None, help="robot name or file (default kuka_lwr4)")
    ik.set_defaults(func=_cmd_ik)

    idf = sub.add_parser("identify", help="identify a physically consistent robot (or base parameters, or friction and offsets) from measured torques")
    idf.add_argument("data", help="an .npz file with times, positions, velocities, accelerations, torques "
                                  "(e.g. tests/data/lwr4plus_hw_measurements_1.npz of the source tree)")
    idf.add_argument("--robot", default=None, help="a-priori robot, name or file (default kuka_lwr4)")
    idf.add_argument("--what", choices=["all", "friction"], default="all",
                     help="all base parameters (default), or friction and offsets with the rigid body kept a priori")
    idf.add_argument("--side", choices=NAMES["side"], default="link",
                     help="what the torques are: joint torque sensors (link, default) or motor torques")
    idf.add_argument("--method", choices=["consistent", "ols", "wls"], default="consistent",
                     help="physically consistent weighted least squares regularised toward the a-priori robot "
                          "(default; writes DIR/robot.toml), or unconstrained ordinary / weighted least squares")
    idf.add_argument("--regularization", type=float, default=None,
                     help="weight of the divergence toward the a-priori model, with white WLS weights (default: none; "
                          "the a-priori robot as a prior of stated uncertainty, correlation-aware weights)")
    idf.add_argument("--friction-prior", type=float, default=0.0,
                     help="extra weight pulling the viscous coefficients toward the a-priori ones (default 0)")
    idf.add_argument("--bounds", default=None, metavar="FILE.toml",
                     help="consistent method: per-joint bounds, e.g. [A3] mass = [2.0, 2.5], com_min = [x, y, z], com_max = [...]")
    idf.add_argument("--compare-friction", action="store_true",
                     help="also compare friction laws on the slow-to-fast validation (consistent method)")
    idf.add_argument("--validate", action="store_true",
                     help="ols/wls: fit on every sample and report both validations, as the consistent method does")
    idf.add_argument("--start", type=int, default=500, help="first sample used (default 500)")
    idf.add_argument("--step", type=int, default=2, help="use every STEP-th sample (default 2)")
    idf.add_argument("--out", default=None,
                     help="directory for robot.toml (consistent), identification.json and the figures")
    idf.add_argument("--force", action="store_true", help="replace a previous output in --out")
    idf.set_defaults(func=_cmd_identify)
    viz_commands.add_commands(sub)  # animate, view, report

    exc = sub.add_parser("excite", help="design a periodic (Fourier) excitation for identification: a scenario and q(t)")
    exc.add_argument("--robot", default=None, help="robot name or file (default kuka_lwr4)")
    exc.add_argument("--period", type=float, default=10.0, help="period of the series (s, default 10)")
    exc.add_argument("--harmonics", type=int, default=5, help="harmonics per joint (default 5)")
    exc.add_argument("--periods", type=int, default=2, help="periods in the scenario and q(t) file (default 2)")
    exc.add_argument("--speed", type=float, default=0.6, help="velocity bound as a fraction of each joint's limit (default 0.6)")
    exc.add_argument("--acceleration", type=float, default=None,
                     help="acceleration bound (rad/s^2; default the robot's limits, or 2 where it has none)")
    exc.add_argument("--margin", type=float, default=0.1,
                     help="position margin at each end, fraction of the joint range (default 0.1)")
    exc.add_argument("--side", choices=NAMES["side"], default="link", help="the torques the robot measures (default link)")
    exc.add_argument("--seed", type=int, default=0, help="random start of the optimisation (default 0)")
    exc.add_argument("--ts", type=float, default=1e-3, help="sample period of trajectory.csv and the scenario (s)")
    exc.add_argument("--plant", choices=PLANTS, default="mujoco", help="plant of the scenario (default mujoco)")
    exc.add_argument("--out", default=None, help="output directory (default runs/excitation-TIMESTAMP)")
    exc.add_argument("--force", action="store_true", help="replace a previous output in --out")
    exc.set_defaults(func=_cmd_excite)

    sw = sub.add_parser("sweep", help="run a study (a scenario and its variations) on every core or a Ray cluster")
    sw.add_argument("study", help="a study TOML file, or a built-in study name (docs/studies.md)")
    sw.add_argument("--out", default=None, help="study directory (default runs/NAME-TIMESTAMP)")
    sw.add_argument("--workers", type=int, default=None, help="worker threads (default: every core)")
    sw.add_argument("--force", action="store_true", help="replace a previous output in --out")
    sw.add_argument("--ray", default=None, metavar="ADDRESS",
                    help="run on Ray: 'auto' (a running cluster), 'local' (start one here) or the head's address")
    sw.set_defaults(func=_cmd_sweep)
    return p


BUG_REPORT = ("lwrsim: internal error: the traceback above is a bug in lwrsim, not a mistake in your input; "
              "please report it with the command that gave it")


def _describe(e: BaseException) -> str:
    if isinstance(e, OSError) and e.strerror:
        where = f"{e.filename}: " if e.filename is not None else ""
        text = f"{where}{e.strerror}"
    else:
        text = str(e) or type(e).__name__
    # A message never echoes megabytes of input.
    return text if len(text) <= 2000 else text[:2000] + f"... ({len(text)} characters)"


def _on_sigterm(signum, frame):  # pragma: no cover - exercised by a subprocess test
    raise SystemExit(128 + signum)  # unwinds: a half-written output is removed


def _warning_line(message, category, filename, lineno, line=None) -> str:
    """Warnings of the command (a URDF read with an assumption, ...) as one line each."""
    return f"lwrsim: warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    """The command line; every error a user can cause (lwrsim.errors.USER_ERRORS)
    ends here as one line on stderr and exit status 2, Ctrl-C as one line and
    130; any other exception is a bug: its traceback, a line saying so, status 1."""
    import signal
    import warnings

    warnings.formatwarning = _warning_line

    try:
        signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread (main() called from a test thread)
        pass
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except KeyboardInterrupt:
        print("lwrsim: interrupted", file=sys.stderr)
        return 130
    except USER_ERRORS as e:
        # The one error boundary (lwrsim.errors): the package's errors, the core's and
        # the system's, one line per mistake (a scenario file reports all at once).
        for line in _describe(e).splitlines() or [""]:
            print(f"lwrsim: error: {line}", file=sys.stderr)
        return 2
    except Exception:
        # Anything else is a bug: said so, with its traceback, never as a user's error.
        import traceback

        traceback.print_exc()
        print(BUG_REPORT, file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
