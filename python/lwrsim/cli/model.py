"""The robot commands: `robot` (a robot's table, parameters, limits, consistency), `export` (URDF, MJCF), `dgm` and `igm` (the tool pose of joint values and back), `list` (the built-in scenarios, robots and studies)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from .._core import IGM_DEFAULTS, NAMES, bryant_to_rotation
from ..errors import UsageError
from ..model.geometry import default_seed
from ..model.report import robot_report
from ..model.robot import Robot, builtin_robots
from ..scenario import Scenario, builtin_scenarios
from .common import _clean


def _robot_with_chain(args) -> Robot:
    """The robot argument; a URDF read between --base and --tip when given."""
    if args.base or args.tip:
        if not str(args.robot).lower().endswith(".urdf"):
            raise UsageError("--base and --tip apply to a URDF robot only")
        return Robot.from_urdf(args.robot, base=args.base, tip=args.tip)
    return Robot.load(args.robot)


def _cmd_robot(args) -> int:
    robot = _robot_with_chain(args)
    print(robot_report(robot))
    return 0


def _cmd_export(args) -> int:
    robot = _robot_with_chain(args)
    if not (args.urdf or args.mjcf):
        raise UsageError("export: give --urdf FILE and/or --mjcf FILE")
    from ..model.urdf import write_urdf
    from ..output.writer import output_files
    from ..plants.mjcf import write_mjcf

    targets = [(kind, Path(f)) for kind, f in (("URDF", args.urdf), ("MJCF", args.mjcf)) if f]
    # Both files or neither: each written to a temporary sibling, renamed together at the end.
    with output_files([path for _, path in targets], args.force) as tmps:
        for (kind, _), tmp in zip(targets, tmps):
            (write_urdf if kind == "URDF" else write_mjcf)(robot, tmp, force=True)
    for kind, path in targets:
        print(f"{kind} written to {path}")
    return 0


def _cmd_dgm(args) -> int:
    robot = Robot.load(args.robot)
    q = np.array(args.q, dtype=float)
    if q.size != robot.dof:
        raise UsageError(f"dgm: {robot.name} has {robot.dof} joints, got {q.size} values")
    if args.deg:
        q = np.radians(q)
    x = _clean(robot.pose(q))
    t = _clean(robot.dgm(q))
    print(f"q (rad): {np.array2string(_clean(q), precision=6)}")
    print(f"position (m): x {x[0]:.6f}  y {x[1]:.6f}  z {x[2]:.6f}")
    print(
        f"Bryant angles (rad): {x[3]:.6f} {x[4]:.6f} {x[5]:.6f}   (deg): "
        f"{np.degrees(x[3]):.4f} {np.degrees(x[4]):.4f} {np.degrees(x[5]):.4f}"
    )
    print("transform (world -> tool):")
    print(np.array2string(t, precision=6, suppress_small=True))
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


def _cmd_igm(args) -> int:
    robot = Robot.load(args.robot)
    x = np.array(args.pose, dtype=float)
    if args.deg:
        x[3:] = np.radians(x[3:])
    if args.seed is None:
        seed = default_seed(robot)  # the IGM's own default start
    else:
        seed = np.array(args.seed, dtype=float)
        if seed.size != robot.dof:
            raise UsageError(f"igm: {robot.name} has {robot.dof} joints, --seed got {seed.size} values")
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
    print(
        f"report: converged in {rep.iterations} iterations ({rep.restarts} restarts), residual "
        f"{rep.residual_p:.2e} m, {rep.residual_o:.2e} rad, sigma_min(J) {rep.sigma_min:.4f}"
    )
    print(f"check (DGM of q): position error {ep:.2e} m, rotation error {eo:.2e} rad")
    return 0


def _renamed(old: str, new: str, command):
    """An old command name, kept for one release: it warns, then runs the new one."""

    def run_renamed(args) -> int:
        print(
            f"lwrsim: warning: `lwrsim {old}` is now `lwrsim {new}`; the old name goes in the next release",
            file=sys.stderr,
        )
        return command(args)

    return run_renamed


def add_commands(sub) -> None:
    r = sub.add_parser("robot", help="print a robot's MDH table, parameters, limits and consistency check")
    r.add_argument(
        "robot",
        nargs="?",
        default=None,
        help=f"built-in name ({', '.join(builtin_robots())}), a robot TOML file or a URDF; default kuka_lwr4",
    )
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

    for name, old in (("dgm", False), ("fk", True)):
        dgm = sub.add_parser(
            name, help="old name of `lwrsim dgm`" if old else "print the tool pose for joint values q1..qn"
        )
        dgm.add_argument("q", nargs="+", type=float, help="joint values (rad, or degrees with --deg)")
        dgm.add_argument("--deg", action="store_true", help="joint values in degrees")
        dgm.add_argument("--robot", default=None, help="robot name or file (default kuka_lwr4)")
        dgm.set_defaults(func=_renamed("fk", "dgm", _cmd_dgm) if old else _cmd_dgm)

    ls = sub.add_parser("list", help="list the built-in scenarios and robots")
    ls.set_defaults(func=_cmd_list)

    for name, old in (("igm", False), ("ik", True)):
        igm = sub.add_parser(
            name,
            help="old name of `lwrsim igm`"
            if old
            else "print joint values reaching a tool pose x y z theta1 theta2 theta3 (Bryant angles)",
        )
        igm.add_argument(
            "pose", nargs=6, type=float, metavar="X", help="x y z (m) and Bryant angles (rad, or degrees with --deg)"
        )
        igm.add_argument("--deg", action="store_true", help="angles (and --seed) in degrees")
        igm.add_argument(
            "--seed", nargs="+", type=float, default=None, help="joint values to start from (the answer is the nearest)"
        )
        igm.add_argument(
            "--objective",
            choices=NAMES["objective"],
            default=IGM_DEFAULTS["objective"],
            help="null-space objective: stay near the seed (default) or away from the joint limits",
        )
        igm.add_argument("--robot", default=None, help="robot name or file (default kuka_lwr4)")
        igm.set_defaults(func=_renamed("ik", "igm", _cmd_igm) if old else _cmd_igm)
