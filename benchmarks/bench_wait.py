"""What a person waits for, as ratios: `lwrsim run joint` end to end against the
same run with --no-figures, and `lwrsim sweep model_error` end to end against the
time of its runs alone (the batch's own wall time, printed by the command).
Each command is a fresh process, timed from start to exit (wall) with its CPU
time (user + system, children included: the figure process too); the commands
are interleaved, so a burst of load from other jobs hits every row alike.

    python benchmarks/bench_wait.py [--repeat 5] [--sweep-repeat 1] [--baseline-python PY]

--baseline-python: the interpreter of another installation of lwrsim (e.g. an
earlier commit built in its own venv), timed beside this one in the same run.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import print_machine, table  # noqa: E402

# As an installed package runs: its bytecode cached (pip compiles it on install;
# a PYTHONDONTWRITEBYTECODE shell would have every command compile lwrsim again).
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def timed(cmd: list[str]) -> tuple[float, float, str]:
    """(wall s, CPU s, stdout) of one command."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, check=True, capture_output=True, text=True, env=ENV)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime, proc.stdout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--sweep-repeat", type=int, default=1, help="0: no sweep")
    ap.add_argument("--baseline-python", help="interpreter of another lwrsim installation, timed beside this one")
    args = ap.parse_args()
    print_machine()
    builds = {"this build": sys.executable}
    if args.baseline_python:
        builds["baseline"] = args.baseline_python
    tmp = Path(tempfile.mkdtemp(prefix="bench-wait-"))
    runs: dict[tuple[str, str], list[tuple[float, float]]] = {}
    sweeps: dict[str, list[tuple[float, float, float]]] = {}
    for label, py in builds.items():  # untimed: writes the bytecode, warms the file cache
        timed([py, "-m", "lwrsim", "run", "joint", "--out", str(tmp / f"warm-{label.replace(' ', '_')}")])
    for i in range(args.repeat):
        for label, py in builds.items():
            for variant, extra in (("figures", []), ("--no-figures", ["--no-figures"])):
                out = tmp / f"run-{i}-{label.replace(' ', '_')}-{variant.strip('-')}"
                wall, cpu, _ = timed([py, "-m", "lwrsim", "run", "joint", "--out", str(out), *extra])
                runs.setdefault((label, variant), []).append((wall, cpu))
    for i in range(args.sweep_repeat):
        for label, py in builds.items():
            out = tmp / f"sweep-{i}-{label.replace(' ', '_')}"
            wall, cpu, stdout = timed([py, "-m", "lwrsim", "sweep", "model_error", "--out", str(out)])
            m = re.search(r"runs of \S+ in ([0-9.]+) s", stdout)
            sweeps.setdefault(label, []).append((wall, cpu, float(m.group(1)) if m else float("nan")))
    shutil.rmtree(tmp, ignore_errors=True)
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    rows = []
    for label in builds:
        fig, nofig = runs[(label, "figures")], runs[(label, "--no-figures")]
        med = [statistics.median(w for w, _ in x) for x in (fig, nofig)]
        best = [min(w for w, _ in x) for x in (fig, nofig)]
        cpu = [statistics.median(c for _, c in x) for x in (fig, nofig)]
        rows.append(
            [
                label,
                f"{med[0]:.2f} ({best[0]:.2f})",
                f"{med[1]:.2f} ({best[1]:.2f})",
                f"{med[0] / med[1]:.2f} ({best[0] / best[1]:.2f})",
                f"{cpu[0]:.2f} / {cpu[1]:.2f}",
            ]
        )
    print("\n`lwrsim run joint`, wall median (best) in s, and the ratio figures / --no-figures:\n")
    print(table(["build", "with figures", "--no-figures", "ratio", "CPU s, figures / none"], rows))
    if sweeps:
        rows = []
        for label, xs in sweeps.items():
            w, c, r = (statistics.median(x[k] for x in xs) for k in range(3))
            rows.append([label, f"{w:.2f}", f"{r:.2f}", f"{w / r:.2f}", f"{c:.2f}"])
        print("\n`lwrsim sweep model_error` (160 runs), median wall s:\n")
        print(table(["build", "end to end", "its runs", "ratio", "CPU s"], rows))


if __name__ == "__main__":
    main()
