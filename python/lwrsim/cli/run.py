"""The scenario commands: `run`, `compare` and `reference`."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import numpy as np

from ..scenario import PLANTS, builtin_scenarios
from . import viz as viz_commands
from .common import _scenario_args


def _print_run(result, out: Path | None) -> None:
    s = result.summary
    deg = np.degrees
    print(
        f"scenario {s['scenario']}: {result.scenario['controller']['type']} on the {s['plant']} plant, "
        f"{s['simulated_time']:.3f} s simulated in {s['wall_time'] * 1e3:.1f} ms "
        f"({s['real_time_factor']:.0f}x real time)"
    )
    ref = s["reference"]
    if "limiting_joints" in ref:  # a joint reference: which joint sets each segment
        segments = ", ".join(
            f"{d:.3f} s ({j or '-'}, {k})"
            for d, j, k in zip(ref["segment_durations"], ref["limiting_joints"], ref["limiting_kinds"])
        )
    else:  # a Cartesian reference: the joint approach, then the Cartesian segments
        segments = f"joint approach {ref['cartesian_start']:.3f} s, then Cartesian " + ", ".join(
            f"{d:.3f} s" for d in ref["segment_durations"]
        )
    print(f"reference: {ref['type']}, {ref['duration']:.3f} s, segments {segments}")
    print(
        f"{'joint':>8} {'max|e| (rad)':>13} {'rms e (rad)':>12} {'max|ed| (rad/s)':>16} {'max|tau| (N*m)':>15} {'clipped':>8}"
    )
    for name, j in s["joints"].items():
        print(
            f"{name:>8} {j['max_position_error']:>13.3e} {j['rms_position_error']:>12.3e} "
            f"{j['max_velocity_error']:>16.3e} {j['max_torque']:>15.2f} {j['clipped_samples']:>8d}"
        )
    print(
        f"max position error {s['max_position_error']:.3e} rad ({deg(s['max_position_error']):.2e} deg), "
        f"max velocity error {s['max_velocity_error']:.3e} rad/s, clipped samples {s['clipped_samples']}"
    )
    for phase, ph in s.get("phases", {}).items():
        worst = max(ph["max_position_error"], key=ph["max_position_error"].get)
        line = (
            f"{phase} ({ph['start']:.3f} to {ph['end']:.3f} s): max|e| {ph['max_position_error'][worst]:.3e} rad "
            f"({worst}), max|ed| {ph['max_velocity_error']:.3e} rad/s"
        )
        cart = s.get("cartesian", {})
        if phase == "cartesian" and "max_position_error" in cart:
            line += (
                f"; at the tool {cart['max_position_error'] * 1e6:.1f} um (t = {cart['t_max_position_error']:.3f} s), "
                f"{cart['max_orientation_error'] * 1e3:.3f} mrad (t = {cart['t_max_orientation_error']:.3f} s)"
            )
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
                size = (
                    f", timeseries.csv about {samples * self.csv_columns * 8 / 1e9:.1f} GB before decimation "
                    "(--no-csv skips it, --decimate K keeps every K-th sample)"
                    if self.csv_columns
                    else ""
                )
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
    from ..runner.plan import run
    from ..viz import figworker

    scenario, out, settings = _scenario_args(args, "")
    if args.no_csv:
        settings["output.csv"] = False
    if args.decimate is not None:
        settings["output.decimate"] = args.decimate
    # The grid figures are the core's, drawn while the tables are written; the
    # 3-D tool path of a Cartesian run needs matplotlib, which a process started
    # now imports while this one simulates (lwrsim.viz.figworker).
    path_figure = not args.no_figures and scenario["reference"]["type"] == "cartesian"
    csv_columns = 0 if args.no_csv else 1 + 13 * scenario.robot().dof
    progress = _Progress(f"running {scenario.name}", csv_columns)
    with figworker.started() if path_figure else contextlib.nullcontext():
        try:
            result = run(scenario, plant=args.plant, out=out, force=args.force, progress=progress, **settings)
        finally:
            progress.close()
    _print_run(result, out)
    viz_commands.after_run(args, result, out)
    return 0


def _cmd_compare(args) -> int:
    from ..runner.comparison import compare

    scenario, out, settings = _scenario_args(args, "-compare")
    comp = compare(scenario, plants=tuple(args.plants), out=out, force=args.force, **settings)
    s = comp.summary
    print(f"scenario {s['scenario']} on the {s['plants'][0]} and {s['plants'][1]} plants ({s['difference']})")
    print(f"{'joint':>8} {'max|dq| (rad)':>14} {'rms dq (rad)':>13} {'max|dqd| (rad/s)':>17} {'max|dtau| (N*m)':>16}")
    sig = s["signals"]
    for name in comp.results[s["plants"][0]].robot.joint_names:
        print(
            f"{name:>8} {sig['q'][name]['max']:>14.3e} {sig['q'][name]['rms']:>13.3e} "
            f"{sig['qd'][name]['max']:>17.3e} {sig['tau_cmd'][name]['max']:>16.3e}"
        )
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
    print(
        f"reference of {scenario.name}: {scenario['reference']['type']}, {t[-1]:.3f} s, {len(t)} samples "
        f"at {scenario['timing']['ts']:g} s"
    )
    print(
        f"largest change of q_d in one sample: {step:.3e} rad; max |qd_d| {np.abs(arrays['qd_d']).max():.3f} rad/s, "
        f"max |qdd_d| {np.abs(arrays['qdd_d']).max():.3f} rad/s^2"
    )
    figures = ", figures" if not args.no_figures and settings.get("output.figures", True) else ""
    print(f"written to {out}/ (reference.csv, reference.npz{figures})")
    return 0


def add_commands(sub) -> None:
    run = sub.add_parser("run", help="run a scenario and write its run directory")
    run.add_argument("scenario", help=f"built-in name ({', '.join(builtin_scenarios())}) or a scenario TOML file")
    run.add_argument("--plant", choices=PLANTS, default=None, help="override the scenario's plant")
    run.add_argument("--out", default=None, help="run directory (default runs/NAME-TIMESTAMP)")
    run.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario field, e.g. --set controller.omega=20 (repeatable)",
    )
    run.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    run.add_argument(
        "--format",
        choices=["npz", "mat"],
        default="npz",
        help="mat: also write timeseries.mat (MATLAB, the names of timeseries.npz)",
    )
    viz_commands.add_report_option(run)
    run.add_argument("--no-csv", action="store_true", help="skip timeseries.csv (the .npz holds the same)")
    run.add_argument(
        "--decimate",
        type=int,
        default=None,
        metavar="K",
        help="keep every K-th sample in timeseries.csv/.npz (the summary uses all)",
    )
    run.add_argument("--force", action="store_true", help="replace a previous output in --out")
    run.set_defaults(func=_cmd_run)

    cmp_ = sub.add_parser("compare", help="run a scenario on two plants and compare every signal")
    cmp_.add_argument("scenario", help="built-in name or a scenario TOML file")
    cmp_.add_argument(
        "--plants",
        nargs=2,
        default=["analytic", "mujoco"],
        choices=PLANTS,
        metavar="PLANT",
        help="the two plants (default: analytic mujoco)",
    )
    cmp_.add_argument("--out", default=None, help="output directory (default runs/NAME-compare-TIMESTAMP)")
    cmp_.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario field (repeatable)")
    cmp_.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    cmp_.add_argument(
        "--format",
        choices=["npz", "mat"],
        default="npz",
        help="mat: also write timeseries.mat in each plant's run directory",
    )
    cmp_.add_argument("--force", action="store_true", help="replace a previous output in --out")
    cmp_.set_defaults(func=_cmd_compare)

    ref = sub.add_parser("reference", help="generate a scenario's reference alone (q_d, its rates, X_d) with figures")
    ref.add_argument("scenario", help="built-in name or a scenario TOML file")
    ref.add_argument("--out", default=None, help="output directory (default runs/NAME-reference-TIMESTAMP)")
    ref.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario field (repeatable)")
    ref.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    ref.add_argument("--force", action="store_true", help="replace a previous output in --out")
    ref.set_defaults(func=_cmd_reference)
