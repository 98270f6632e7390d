"""Timing helpers shared by the benchmarks: per-call times in µs (best of N and
median over many repeats, since a shared machine is noisy), the description of
the machine the figures come from, and plain-text tables."""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _batch_size(fn: Callable[[], object], target_s: float) -> int:
    """Calls per timed batch so that one batch lasts about `target_s`."""
    fn()  # warm caches and any lazy initialisation
    number = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        dt = time.perf_counter() - t0
        if dt >= target_s / 4 or number >= 1 << 24:
            break
        number *= 4
    return max(1, int(number * target_s / max(dt, 1e-9)))


def _batch_us(fn: Callable[[], object], number: int) -> float:
    t0 = time.perf_counter()
    for _ in range(number):
        fn()
    return (time.perf_counter() - t0) / number * 1e6


def _summary(batches: list[float], number: int) -> dict:
    return {"best": min(batches), "median": statistics.median(batches), "calls": number * len(batches)}


def per_call_us(fn: Callable[[], object], repeat: int = 31, target_s: float = 0.01) -> dict:
    """Times `fn()` in `repeat` batches of about `target_s` each; best and median
    µs per call."""
    number = _batch_size(fn, target_s)
    return _summary([_batch_us(fn, number) for _ in range(repeat)], number)


def interleaved_us(fns: dict[str, Callable[[], object]], repeat: int = 31, target_s: float = 0.005) -> dict:
    """Like per_call_us for several calls, one batch of each in turn, `repeat`
    rounds: a burst of load from other processes then hits every call alike, so
    ratios stay meaningful on a shared machine."""
    numbers = {k: _batch_size(f, target_s) for k, f in fns.items()}
    batches: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeat):
        for k, f in fns.items():
            batches[k].append(_batch_us(f, numbers[k]))
    return {k: _summary(b, numbers[k]) for k, b in batches.items()}


def wall_s(fn: Callable[[], object], repeat: int = 5) -> dict:
    """Seconds for one long run of `fn()`, best and median of `repeat`: wall time,
    and this process's CPU time (which time slicing by other load on a shared
    machine does not inflate; for a single-threaded run on an idle machine the
    two agree)."""
    wall, cpu = [], []
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return {
        "best": min(wall),
        "median": statistics.median(wall),
        "cpu_best": min(cpu),
        "cpu_median": statistics.median(cpu),
        "runs": repeat,
    }


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _cpu_flags() -> set[str]:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def _rustc() -> str:
    try:
        return subprocess.run(["rustc", "--version"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "not found"


def machine() -> dict:
    """What the figures were measured on."""
    flags = _cpu_flags()
    simd = [f for f in ("sse4_2", "avx", "avx2", "fma", "avx512f") if f in flags]
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {
        "cpu": _cpu_model(),
        "simd": " ".join(simd),
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "os": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "numpy": _version("numpy"),
        "lwrsim": _version("lwrsim"),
        "pinocchio": _version("pin"),
        "mujoco": _version("mujoco"),
        "rustc": _rustc(),
    }


def print_machine(m: dict | None = None) -> dict:
    m = m or machine()
    print("Machine: " + m["cpu"] + f" ({m['simd']}), {m['cores']} cores ({m['usable_cores']} usable), {m['os']}")
    print(
        "Versions: "
        + ", ".join(f"{k} {m[k]}" for k in ("python", "numpy", "lwrsim", "pinocchio", "mujoco"))
        + f", {m['rustc']}"
    )
    return m


def table(headers: list[str], rows: list[list], aligns: str | None = None) -> str:
    """A Markdown table (pastes into docs/performance.md as is)."""
    cells = [[str(h) for h in headers]] + [[_fmt(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    aligns = aligns or "l" + "r" * (len(headers) - 1)
    out = []
    for k, r in enumerate(cells):
        out.append(
            "| " + " | ".join(c.ljust(w) if a == "l" else c.rjust(w) for c, w, a in zip(r, widths, aligns)) + " |"
        )
        if k == 0:
            out.append(
                "|"
                + "|".join(("-" * (w + 1) + ":") if a == "r" else ("-" * (w + 2)) for w, a in zip(widths, aligns))
                + "|"
            )
    return "\n".join(out)


def _fmt(x) -> str:
    if x is None:
        return "–"
    if isinstance(x, float):
        if x >= 100:
            return f"{x:.0f}"
        if x >= 10:
            return f"{x:.1f}"
        return f"{x:.2f}"
    return str(x)


def criterion_estimates(group: str) -> dict[str, dict]:
    """The last criterion results of a benchmark group (target/criterion), µs per
    iteration: the median estimate and the best sample (the least disturbed by
    other load on a shared machine)."""
    base = ROOT / "target" / "criterion" / group
    out = {}
    if not base.is_dir():
        return out
    for d in sorted(base.iterdir()):
        f = d / "new" / "estimates.json"
        if f.is_file():
            e = json.loads(f.read_text())
            sample = json.loads((d / "new" / "sample.json").read_text())
            best = min(t / i for t, i in zip(sample["times"], sample["iters"]))
            out[d.name] = {"median": e["median"]["point_estimate"] / 1e3, "best": best / 1e3}
    return out


def run_criterion(bench: str, filter_: str | None = None, measurement_s: float = 3.0) -> bool:
    """Runs a criterion bench of lwrsim-core (builds it if needed); False if cargo
    is missing or the bench fails."""
    cmd = ["cargo", "bench", "-q", "-p", "lwrsim-core", "--bench", bench, "--"]
    if filter_:
        cmd.append(filter_)
    cmd += ["--warm-up-time", "1", "--measurement-time", str(measurement_s), "--noplot"]
    try:
        r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    except OSError:
        return False
    if r.returncode != 0:
        print(r.stderr[-2000:])
    return r.returncode == 0
