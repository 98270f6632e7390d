"""The identification commands: `identify` (a robot from measured torques) and `excite` (an excitation trajectory to measure them on)."""

from __future__ import annotations

from pathlib import Path

from .._core import NAMES
from ..model.robot import Robot
from ..scenario import PLANTS
from .common import _default_out


def _cmd_identify(args) -> int:
    from ..identification.procedure import Measurements

    if args.out:
        from ..output.writer import check_target

        check_target(args.out, args.force)  # refused before the fit, not after it
    robot = Robot.load(args.robot)
    data = Measurements.load(args.data).select(start=args.start, step=args.step)
    print(f"data: {data.source}, {len(data)} samples; robot: {robot.name}")
    if args.method == "consistent" or args.validate or args.bounds:
        from ..identification.report import identify_and_report

        return identify_and_report(
            robot,
            data,
            args.out,
            args.force,
            method=args.method,
            what=args.what,
            side=args.side,
            bounds=args.bounds,
            regularization=args.regularization,
            compare_friction=args.compare_friction,
            friction_prior=args.friction_prior,
        )
    from ..identification.procedure import identify_measurements

    ident = identify_measurements(robot, data, side=args.side, what=args.what, method=args.method)
    print(ident.table())
    if args.out:
        written = ident.save(args.out, robot=robot, data=data, force=args.force)
        print(f"written: {', '.join(str(p) for p in written)}")
    return 0


def _cmd_excite(args) -> int:
    from ..identification.excitation import check_excitation_output, design, write_excitation
    from ..output.writer import check_target

    out = check_target(Path(args.out) if args.out else _default_out("excitation"), args.force)
    check_excitation_output(args.periods, args.ts, args.period)  # before the design, not after it
    robot = Robot.load(args.robot)
    traj, info = design(
        robot,
        period=args.period,
        harmonics=args.harmonics,
        speed=args.speed,
        acceleration=args.acceleration,
        margin=args.margin,
        side=args.side,
        seed=args.seed,
    )
    written = write_excitation(
        traj, robot, info, out, periods=args.periods, ts=args.ts, plant=args.plant, force=args.force
    )
    print(f"excitation for {robot.name}: {args.harmonics} harmonics, period {args.period:g} s, {args.periods} periods")
    print(
        f"condition number of the {args.side}-side base regressor ({info['base_parameters']} parameters): "
        f"{info['condition_initial']:.4g} at the random start, {info['condition']:.4g} optimised ({info['optimizer']})"
    )
    print(f"{'joint':>8} {'max|qd| (rad/s)':>16} {'limit':>8} {'max|qdd| (rad/s2)':>18} {'limit':>8}")
    for j, name in enumerate(robot.joint_names):
        print(
            f"{name:>8} {info['max_abs_qd'][j]:>16.3f} {info['qd_max'][j]:>8.3f} {info['max_abs_qdd'][j]:>18.3f} "
            f"{info['qdd_max'][j]:>8.3f}"
        )
    print(f"written: {', '.join(str(p) for p in written)} (run the scenario with `lwrsim run {written[0]}`)")
    return 0


def add_commands(sub) -> None:
    idf = sub.add_parser(
        "identify",
        help="identify a physically consistent robot (or base parameters, or friction and offsets) from measured torques",
    )
    idf.add_argument(
        "data",
        help="an .npz file with times, positions, velocities, accelerations, torques "
        "(e.g. tests/data/lwr4plus_hw_measurements_1.npz of the source tree)",
    )
    idf.add_argument("--robot", default=None, help="a-priori robot, name or file (default kuka_lwr4)")
    idf.add_argument(
        "--what",
        choices=["all", "friction"],
        default="all",
        help="all base parameters (default), or friction and offsets with the rigid body kept a priori",
    )
    idf.add_argument(
        "--side",
        choices=NAMES["side"],
        default="link",
        help="what the torques are: joint torque sensors (link, default) or motor torques",
    )
    idf.add_argument(
        "--method",
        choices=["consistent", "ols", "wls"],
        default="consistent",
        help="physically consistent weighted least squares regularised toward the a-priori robot "
        "(default; writes DIR/robot.toml), or unconstrained ordinary / weighted least squares",
    )
    idf.add_argument(
        "--regularization",
        type=float,
        default=None,
        help="weight of the divergence toward the a-priori model, with white WLS weights (default: none; "
        "the a-priori robot as a prior of stated uncertainty, correlation-aware weights)",
    )
    idf.add_argument(
        "--friction-prior",
        type=float,
        default=0.0,
        help="extra weight pulling the viscous coefficients toward the a-priori ones (default 0)",
    )
    idf.add_argument(
        "--bounds",
        default=None,
        metavar="FILE.toml",
        help="consistent method: per-joint bounds, e.g. [A3] mass = [2.0, 2.5], com_min = [x, y, z], com_max = [...]",
    )
    idf.add_argument(
        "--compare-friction",
        action="store_true",
        help="also compare friction laws on the slow-to-fast validation (consistent method)",
    )
    idf.add_argument(
        "--validate",
        action="store_true",
        help="ols/wls: fit on every sample and report both validations, as the consistent method does",
    )
    idf.add_argument("--start", type=int, default=500, help="first sample used (default 500)")
    idf.add_argument("--step", type=int, default=2, help="use every STEP-th sample (default 2)")
    idf.add_argument(
        "--out", default=None, help="directory for robot.toml (consistent), identification.json and the figures"
    )
    idf.add_argument("--force", action="store_true", help="replace a previous output in --out")
    idf.set_defaults(func=_cmd_identify)

    exc = sub.add_parser(
        "excite", help="design a periodic (Fourier) excitation for identification: a scenario and q(t)"
    )
    exc.add_argument("--robot", default=None, help="robot name or file (default kuka_lwr4)")
    exc.add_argument("--period", type=float, default=10.0, help="period of the series (s, default 10)")
    exc.add_argument("--harmonics", type=int, default=5, help="harmonics per joint (default 5)")
    exc.add_argument("--periods", type=int, default=2, help="periods in the scenario and q(t) file (default 2)")
    exc.add_argument(
        "--speed", type=float, default=0.6, help="velocity bound as a fraction of each joint's limit (default 0.6)"
    )
    exc.add_argument(
        "--acceleration",
        type=float,
        default=None,
        help="acceleration bound (rad/s^2; default the robot's limits, or 2 where it has none)",
    )
    exc.add_argument(
        "--margin",
        type=float,
        default=0.1,
        help="position margin at each end, fraction of the joint range (default 0.1)",
    )
    exc.add_argument(
        "--side", choices=NAMES["side"], default="link", help="the torques the robot measures (default link)"
    )
    exc.add_argument("--seed", type=int, default=0, help="random start of the optimisation (default 0)")
    exc.add_argument("--ts", type=float, default=1e-3, help="sample period of trajectory.csv and the scenario (s)")
    exc.add_argument(
        "--plant", choices=PLANTS, default="analytic", help="plant of the scenario (default analytic, as a scenario's)"
    )
    exc.add_argument("--out", default=None, help="output directory (default runs/excitation-TIMESTAMP)")
    exc.add_argument("--force", action="store_true", help="replace a previous output in --out")
    exc.set_defaults(func=_cmd_excite)
