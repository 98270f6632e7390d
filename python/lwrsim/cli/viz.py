"""The `lwrsim` sub-commands that look at runs: animate, view, report, lab (and
the `--report` option of run and compare). Registered by lwrsim.cli.app."""

from __future__ import annotations

import sys
from pathlib import Path


def _load(run_dir: str):
    from ..output.reader import load_run

    return load_run(run_dir)


def _cmd_animate(args) -> int:
    from ..viz.animate import animate, parse_size

    size = parse_size(args.size)  # bad options before the run is read
    result = _load(args.run_dir)
    out = Path(args.out) if args.out else Path(args.run_dir) / "animation.mp4"
    if out.suffix.lower() == ".png":
        from ..viz.animate import still

        print(f"written to {still(result, out, at=args.at, size=size, force=args.force)}")
        return 0
    path = animate(
        result, out, fps=args.fps, speed=args.speed, size=size, progress=_progress("rendering"), force=args.force
    )
    print(f"written to {path}")
    return 0


def _cmd_report(args) -> int:
    from ..viz.report import report

    result = _load(args.run_dir)
    path = report(result, Path(args.out) if args.out else None, force=args.force)
    print(f"written to {path} ({path.stat().st_size / 1e6:.1f} MB; opens offline in any browser)")
    return 0


def _cmd_view(args) -> int:
    import signal

    from ..viz.view import view

    # The viewer writes nothing, so SIGTERM ends it at once, as it ends any window:
    # the command line's own handler (SystemExit, to clean half-written outputs)
    # would wait for the viewer's loop to give the main thread back.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    result = _load(args.run_dir)
    view(result, speed=args.speed)
    return 0


def _cmd_lab(args) -> int:
    from ..viz.lab import lab

    out = Path(args.out) if args.out else Path(f"{Path(args.scenario).stem}_lab.html")
    path = lab(args.scenario, out, force=args.force)
    print(f"written to {path} ({path.stat().st_size / 1e6:.1f} MB; opens offline in any browser, the core runs in it)")
    return 0


def _progress(label: str):
    """A progress line on a terminal (nothing when the output is a file or a pipe)."""
    if not sys.stderr.isatty():
        return None

    def show(i: int, n: int) -> None:
        end = "\n" if i == n else ""
        print(f"\r{label}: frame {i}/{n}", end=end, file=sys.stderr, flush=True)

    return show


def add_commands(sub) -> None:
    a = sub.add_parser("animate", help="render a run directory to a video (MP4, H.264) or GIF, offscreen")
    a.add_argument("run_dir", metavar="RUN_DIR", help="a run directory written by `lwrsim run`")
    a.add_argument(
        "--out",
        default=None,
        help="the video file, .mp4 (the video extra) or .gif, or .png for a still (default RUN_DIR/animation.mp4)",
    )
    a.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    a.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = real time (default 1)")
    a.add_argument("--size", default="960x540", help="WIDTHxHEIGHT in pixels (default 960x540)")
    a.add_argument(
        "--at",
        type=float,
        default=None,
        help="with --out FILE.png: the time (s) of a single still (default the middle of the run)",
    )
    a.add_argument("--force", action="store_true", help="replace an existing file (never a file of the run itself)")
    a.set_defaults(func=_cmd_animate)

    v = sub.add_parser("view", help="replay a run directory in MuJoCo's interactive viewer (needs a display)")
    v.add_argument("run_dir", metavar="RUN_DIR", help="a run directory written by `lwrsim run`")
    v.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = real time (default 1)")
    v.set_defaults(func=_cmd_view)

    r = sub.add_parser("report", help="write a run directory's self-contained HTML report (plots, 3-D replay)")
    r.add_argument("run_dir", metavar="RUN_DIR", help="a run directory written by `lwrsim run`")
    r.add_argument("--out", default=None, help="the HTML file (default RUN_DIR/report.html)")
    r.add_argument("--force", action="store_true", help="replace an existing file (never a file of the run itself)")
    r.set_defaults(func=_cmd_report)

    b = sub.add_parser(
        "lab",
        help="write the lab page: one offline HTML file with the core in WebAssembly "
        "(teach the arm, solve the IGM, re-run the controller in the browser)",
    )
    b.add_argument(
        "scenario",
        metavar="SCENARIO",
        nargs="?",
        default="joint",
        help="a built-in scenario or a scenario file with a joint reference (default joint)",
    )
    b.add_argument("--out", default=None, help="the HTML file (default SCENARIO_lab.html)")
    b.add_argument("--force", action="store_true", help="replace an existing file")
    b.set_defaults(func=_cmd_lab)


def add_report_option(parser) -> None:
    parser.add_argument(
        "--report",
        action="store_true",
        help="also write report.html (self-contained, interactive) in the output directory",
    )


def after_run(args, result, out: Path) -> None:
    if getattr(args, "report", False):
        from ..viz.report import report

        print(f"report: {report(result, Path(out) / 'report.html')}")


def after_compare(args, comp, out: Path) -> None:
    print(f"report: {comp.report(Path(out) / 'report.html')}")


__all__ = ["add_commands", "add_report_option", "after_run", "after_compare"]
