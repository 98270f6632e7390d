"""The study command: `sweep` (a study file run on every core or a Ray cluster)."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

from ..study.batches import STATUSES, BatchInterrupted
from ..study.studyfile import PARQUET_MISSING, Study, parquet_available, run_study, varied_columns
from ..study.variations import BatchError
from ..viz import figworker
from .common import _default_out


def _cmd_sweep(args) -> int:
    """`lwrsim sweep`: runs the study, prints where it went; Ctrl-C keeps the finished rows (exit 130)."""
    study = Study.load(args.study)
    if args.workers is not None and args.workers < 1:
        raise BatchError(f"--workers: expected an integer >= 1, got {args.workers}")
    out = Path(args.out) if args.out else _default_out(study.name)
    try:
        # Processes for the figures, started now: they import matplotlib and pandas
        # in the time the runs leave free (niced: the runs come first), then draw
        # the figures (lwrsim.viz.figworker).
        with (
            figworker.started(preload=("pandas",), workers=2, nice=10)
            if study.scenario["output"]["figures"]
            else contextlib.nullcontext()
        ):
            result = run_study(study, out, workers=args.workers, ray=args.ray, force=args.force)
    except BatchInterrupted as e:
        done = int((e.batch.table["status"] != "not run").sum())
        print(f"lwrsim: interrupted: {done} of {len(e.batch)} runs finished, written to {out}/", file=sys.stderr)
        return 130
    counts = result.table["status"].value_counts()
    print(
        f"study {study.name}: {len(result)} runs of {study.scenario.name} in {result.wall_time:.2f} s "
        f"({', '.join(f'{int(counts[s])} {s}' for s in STATUSES if counts.get(s, 0))})"
    )
    varied = varied_columns(result)
    if varied:
        print(f"varied: {', '.join(varied)}")
    parquet = parquet_available()
    print(
        f"written to {out}/ (table.csv{', table.parquet' if parquet else ''}, study.toml"
        + (", figures" if study.scenario["output"]["figures"] and varied else "")
        + ")"
    )
    if not parquet:
        print(f"table.parquet not written: {PARQUET_MISSING}")
    return 0


def add_commands(sub) -> None:
    sw = sub.add_parser("sweep", help="run a study (a scenario and its variations) on every core or a Ray cluster")
    sw.add_argument("study", help="a study TOML file, or a built-in study name (docs/studies.md)")
    sw.add_argument("--out", default=None, help="study directory (default runs/NAME-TIMESTAMP)")
    sw.add_argument("--workers", type=int, default=None, help="worker threads (default: every core)")
    sw.add_argument("--force", action="store_true", help="replace a previous output in --out")
    sw.add_argument(
        "--ray",
        default=None,
        metavar="ADDRESS",
        help="run on Ray: 'auto' (a running cluster), 'local' (start one here) or the head's address",
    )
    sw.set_defaults(func=_cmd_sweep)
