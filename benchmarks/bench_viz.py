"""How long a person waits to look at a run: `lwrsim run joint` from the shell
(process start to exit, figures included), where that time goes, `lwrsim
animate` of a 10 s run (30 fps, 960x540, offscreen), and `lwrsim report` (time
and size). Wall times, median of --repeat processes; the load average is
printed beside them since a shared machine's figures move with it.

    python benchmarks/bench_viz.py [--repeat 5] [--baseline COMMIT] [--run-only]

--baseline times `lwrsim run joint` with the Python package of an earlier
commit (its files from git, the same compiled core), for a before/after.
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
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ROOT, print_machine, table  # noqa: E402


def wall(cmd: list[str], env=None, repeat: int = 5) -> tuple[float, float, float]:
    """(median wall, best wall, median CPU) seconds of a command run `repeat`
    times. CPU time (user + system, the command and its children) moves less
    with the machine's load than wall time does."""
    times, cpu = [], []
    for _ in range(repeat):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)
        times.append(time.perf_counter() - t0)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu.append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
    return statistics.median(times), min(times), statistics.median(cpu)


def baseline_tree(commit: str, dst: Path) -> Path:
    """The package's Python files at `commit`, with this build's compiled core."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit, "python"], check=True, capture_output=True)
    subprocess.run(["tar", "-x", "-C", str(dst)], input=archive.stdout, check=True)
    core = next((ROOT / "python" / "lwrsim").glob("_core*.so"))
    shutil.copy(core, dst / "python" / "lwrsim" / core.name)
    return dst / "python"


def phases(out: Path) -> list[list]:
    """Where one in-process `run joint` spends its time."""
    code = f"""
import time; t0 = time.perf_counter()
import lwrsim.cli.app, lwrsim
t1 = time.perf_counter()
r = lwrsim.run("joint")
t2 = time.perf_counter()
r.scenario.resolved["output"]["figures"] = False
r.save({str(out)!r})
t3 = time.perf_counter()
from lwrsim.viz import figworker, grids
jobs = grids.run_grids(figworker.figure_data(r))
grids.write_pngs([({str(out)!r} + "/" + stem + ".png", g) for stem, g in jobs], r.scenario["output"]["dpi"])
t4 = time.perf_counter()
from lwrsim.viz.plots import iter_run_figures
for stem, fig in iter_run_figures(r):
    fig.savefig({str(out)!r} + "/mpl-" + stem + ".png", dpi=r.scenario["output"]["dpi"], pil_kwargs={{"compress_level": 1}})
t5 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4)
"""
    res = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    imp, sim, files, figs, mpl = (float(x) for x in res.stdout.split())
    return [
        ["imports (lwrsim and what it loads at once)", imp],
        ["build the plant and simulate 10.9 s", sim],
        ["write summary, CSV, npz, model", files],
        ["draw and write the 4 figures (the core: lwrsim-plot)", figs],
        ["the same 4 figures with matplotlib (Result.plot), import included", mpl],
    ]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--baseline", default=None, help="a commit to time `lwrsim run joint` against")
    ap.add_argument("--run-only", action="store_true", help="time `run joint` (and --baseline) only")
    args = ap.parse_args()
    print_machine()
    lwrsim = [sys.executable, "-m", "lwrsim"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run_dir = tmp / "joint"
        rows = []
        load = os.getloadavg()[0]
        rows.append(
            [
                "`lwrsim run joint` (figures included)",
                *wall(lwrsim + ["run", "joint", "--force", "--out", str(run_dir)], repeat=args.repeat),
                f"{load:.1f}",
            ]
        )
        if args.baseline:
            env = dict(os.environ, PYTHONPATH=str(baseline_tree(args.baseline, tmp)))
            base = wall(lwrsim + ["run", "joint", "--force", "--out", str(tmp / "base")], env=env, repeat=args.repeat)
            rows.append([f"the same at {args.baseline[:7]}", *base, f"{os.getloadavg()[0]:.1f}"])
        if args.run_only:
            print()
            print(table(["command", "wall, median (s)", "wall, best (s)", "CPU, median (s)", "load average"], rows))
            return
        load = os.getloadavg()[0]
        rep = wall(lwrsim + ["report", str(run_dir)], repeat=args.repeat)
        size = (run_dir / "report.html").stat().st_size / 1e6
        rows.append([f"`lwrsim report` ({size:.1f} MB)", *rep, f"{load:.1f}"])
        load = os.getloadavg()[0]
        anim = wall(lwrsim + ["animate", str(run_dir), "--out", str(tmp / "a.mp4")], repeat=1)
        rows.append(["`lwrsim animate` 10.9 s at 30 fps, 960x540 (328 frames)", *anim, f"{load:.1f}"])
        print()
        print(table(["command", "wall, median (s)", "wall, best (s)", "CPU, median (s)", "load average"], rows))
        print()
        print(table(["part of `run joint`, in one process", "s"], phases(tmp / "phases")))


if __name__ == "__main__":
    main()
