"""Studies: many joint runs through lwrsim.batch beside the same runs as
lwrsim.run calls, on one and on every worker, and through a local Ray.

    python benchmarks/bench_batch.py [--runs 1000] [--repeat 3] [--ray] [--json out.json]

The runs: the joint experiment (10.875 s at 1 kHz: the reference and its
settle time) on the analytic plant, summaries kept, the controller's model
drawn from ±10 % link mass/inertia errors (monte_carlo, seed 1), so every run
differs. Reported, best of --repeat:

- the core loop alone (``_core.simulate`` on prebuilt objects), per run;
- ``lwrsim.run`` per run (parse, check, build, loop, summary), and its ratio
  to the loop;
- ``lwrsim.batch`` wall time on 1 worker and on every core; the per-run
  overhead beyond the loop (1-worker wall / runs - loop) and the speed-up of
  the workers over one;
- with --ray, the same batch through a local Ray (ray.init(num_cpus=cores)),
  against the local backend.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import print_machine  # noqa: E402

import lwrsim  # noqa: E402
from lwrsim import _core  # noqa: E402
from lwrsim.runner.build import build_controller, build_plant, build_reference  # noqa: E402

CPU: dict[str, float] = {}


def best_of(repeat: int, f, name: str | None = None):
    """Best wall time of `repeat` calls; the CPU time (this process, every
    thread) of the best-CPU call goes to CPU[name]: on a shared machine whose
    CPU share is capped, CPU time is what a run costs."""
    out = None
    best = float("inf")
    cpu = float("inf")
    for _ in range(repeat):
        c = time.process_time()
        t = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t)
        cpu = min(cpu, time.process_time() - c)
    if name:
        CPU[name] = cpu
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--ray", action="store_true", help="also through a local Ray instance")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    print_machine()
    cores = os.cpu_count() or 1

    sc = lwrsim.Scenario.load("joint").with_settings({"plant.type": "analytic"})
    robot = sc.robot()
    ref, ctc, plant = build_reference(sc, robot), build_controller(sc, robot), build_plant(sc, robot)
    duration = ref.duration + sc["timing"]["settle"]
    loop, _ = best_of(
        max(20, args.repeat), lambda: _core.simulate(ref, ctc, plant, 1e-3, duration, delay_samples=1), "loop"
    )
    run, _ = best_of(max(20, args.repeat), lambda: lwrsim.run(sc), "run")

    variations = lwrsim.study.monte_carlo(args.runs, 1, {"model": lwrsim.study.link_scale(0.9, 1.1)})
    one, b1 = best_of(args.repeat, lambda: lwrsim.batch(sc, variations, workers=1), "one")
    every, bn = best_of(args.repeat, lambda: lwrsim.batch(sc, variations, workers=cores), "every")
    assert (b1.table["status"] == "ok").all()
    assert b1.table.equals(bn.table), "the table depends on the number of workers"
    res = {
        "runs": args.runs,
        "cores": cores,
        "simulated_s_per_run": duration,
        "loop_ms": loop * 1e3,
        "run_ms": run * 1e3,
        "run_over_loop": run / loop,
        "batch_1_worker_s": one,
        "batch_all_workers_s": every,
        "overhead_per_run_ms": (one / args.runs - loop) * 1e3,
        "speedup_all_over_1": one / every,
        "lwrsim_run_calls_s_estimate": run * args.runs,
        "cpu_ms": {k: v * 1e3 for k, v in CPU.items()},
        "cpu_overhead_per_run_ms": (CPU["one"] / args.runs - CPU["loop"]) * 1e3,
        "cpu_all_over_1": CPU["every"] / CPU["one"],
    }
    if args.ray:
        import ray

        ray.init(num_cpus=cores, include_dashboard=False, log_to_driver=False)
        lwrsim.batch(sc, variations[: 2 * cores], backend="ray")  # workers started
        tr, br = best_of(args.repeat, lambda: lwrsim.batch(sc, variations, backend="ray"))
        assert br.table.equals(bn.table), "the Ray table differs from the local one"
        res["ray_s"] = tr
        res["ray_over_local"] = tr / every
        ray.shutdown()

    print(f"\n{args.runs} joint runs of {duration:.3f} s (analytic plant, summaries), best of {args.repeat}:")
    print(f"  core loop, one run                 {loop * 1e3:8.2f} ms")
    print(f"  lwrsim.run, one run                {run * 1e3:8.2f} ms  ({run / loop:.2f}x the loop)")
    print(f"  {args.runs} lwrsim.run calls (estimate) {run * args.runs:8.2f} s")
    print(
        f"  lwrsim.batch, 1 worker             {one:8.2f} s  (overhead beyond the loop {res['overhead_per_run_ms']:.3f} ms/run)"
    )
    print(f"  lwrsim.batch, {cores} workers            {every:8.2f} s  ({one / every:.2f}x one worker)")
    print(
        f"  CPU time: loop {CPU['loop'] * 1e3:.2f} ms, lwrsim.run {CPU['run'] * 1e3:.2f} ms "
        f"({CPU['run'] / CPU['loop']:.2f}x), batch {CPU['one'] / args.runs * 1e3:.2f} ms/run on 1 worker "
        f"(overhead {res['cpu_overhead_per_run_ms']:.3f} ms/run), {CPU['every'] / args.runs * 1e3:.2f} ms/run "
        f"on {cores} ({res['cpu_all_over_1']:.3f}x the CPU of one: the workers' own cost)"
    )
    if args.ray:
        print(
            f"  lwrsim.batch, Ray ({cores} CPUs)         {res['ray_s']:8.2f} s  ({res['ray_over_local']:.2f}x the local backend)"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
