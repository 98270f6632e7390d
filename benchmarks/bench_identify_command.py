"""What a person waits for: `lwrsim identify tests/data/lwr4plus_hw_measurements_1.npz
--out DIR` from the shell, process start to exit, its four files written. Side by
side in the same run, interleaved, fresh processes each time:

- the command as it is (the figures drawn by a second process, lwrsim.viz.figworker,
  which imports matplotlib while the fits run, the identification figure drawn
  while the validations run);
- the same with the figures drawn in the command's process (the worker disabled):
  what the command did before;
- the command without --out (the fits and the printed report only: no figures).

Wall time (best and median) and CPU time (the command and its worker, from the
children's rusage), with the load average before and after: the machine is
shared, and CPU time does not grow with other load the way wall time does.
Single-threaded BLAS.

    python benchmarks/bench_identify_command.py            # 5 rounds
    python benchmarks/bench_identify_command.py --rounds 3
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

from common import ROOT, print_machine

DATA = ROOT / "tests" / "data" / "lwr4plus_hw_measurements_1.npz"
IN_PROCESS = (
    "import contextlib, sys, lwrsim.viz.figworker as f; "
    "f.started = lambda *a, **k: contextlib.nullcontext(None); "
    "from lwrsim.cli.app import main; sys.exit(main(sys.argv[1:]))"
)


def variants(out: str) -> dict[str, list[str]]:
    exe = sys.executable
    cmd = ["identify", str(DATA)]
    return {
        "lwrsim identify DATA --out DIR (figures by the worker)": [exe, "-m", "lwrsim", *cmd, "--out", out],
        "the same, figures drawn in the command's process": [exe, "-c", IN_PROCESS, *cmd, "--out", out],
        "lwrsim identify DATA (no --out: no figures, no files)": [exe, "-m", "lwrsim", *cmd],
    }


def run_once(argv: list[str], out: str) -> tuple[float, float]:
    shutil.rmtree(out, ignore_errors=True)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    # Single-threaded BLAS; the bytecode cached, as an installed package runs.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, env={**env, "OPENBLAS_NUM_THREADS": "1"})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if "--out" in argv:
        files = sorted(os.listdir(out))
        if files != [".lwrsim-run", "identification.json", "identification.png", "robot.toml", "validation.png"]:
            raise SystemExit(f"{argv}: wrote {files}")
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "ident")
        cases = variants(out)
        run_once(next(iter(cases.values())), out)  # warm the file cache
        times: dict[str, list[tuple[float, float]]] = {k: [] for k in cases}
        for _ in range(args.rounds):
            for name, argv in cases.items():
                times[name].append(run_once(argv, out))
    load1 = os.getloadavg()
    print_machine()
    print(
        f"load average (1, 5, 15 min): before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
        f"after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}; {args.rounds} rounds, interleaved"
    )
    first = None
    print(f"| {'what':<58} | best wall (s) | median wall (s) | best CPU (s) | wall / first |")
    print(f"|{'-' * 60}|--------------:|----------------:|-------------:|-------------:|")
    for name, ts in times.items():
        walls, cpus = [w for w, _ in ts], [c for _, c in ts]
        first = first or min(walls)
        print(
            f"| {name:<58} | {min(walls):13.2f} | {statistics.median(walls):15.2f} | {min(cpus):12.2f} "
            f"| {min(walls) / first:12.2f} |"
        )


if __name__ == "__main__":
    main()
