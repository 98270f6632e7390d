"""A vectorised Python policy stepping many runs at once: lwrsim's lockstep against
MuJoCo's own ``mujoco.batch.Batch``, side by side in one process.

    python benchmarks/bench_lockstep.py [--runs 200] [--duration 10] [--repeat 3] [--json out.json]

Both step `runs` simulations of the LWR 4 at 1 kHz for `duration` s under the
same policy, one Python call per sample on (runs, 7) arrays:

    tau = Kp (q_d - q) - Kd q̇        (Kp = 400, Kd = 40; q_d from the joint scenario's trajectory)

- ``lwrsim lockstep``: ``lwrsim._core.simulate_lockstep`` on the analytic plant
  (time stepping, friction solved exactly), the loops of all runs advanced in Rust
  on every core, sensed, clipped, delayed, logged and stepped; only the policy is
  Python. Also ``lwrsim.batch(..., policy=)``, which adds the scenario checks.
- ``mujoco.batch``: a ``mujoco.batch.Batch`` of the project's MJCF of the same
  robot (RK4, 2 threads), q and q̇ read through ``bind``, the torque written to
  ``qfrc_applied``, one ``step()`` per sample; q_d from the same trajectory.

Reported: µs per simulated sample (wall time / (runs × samples)) and the ratio.
The two do different work per sample (lwrsim also logs every signal, clips the
command to the torque limits and solves Coulomb friction; MuJoCo integrates
with RK4, four dynamics evaluations per step), which is why both are shown with
what each does.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import print_machine, table, wall_s  # noqa: E402

import lwrsim  # noqa: E402
from lwrsim import _core  # noqa: E402

KP, KD = 400.0, 40.0


def policy(t, obs):
    return KP * (obs.q_d - obs.q) - KD * obs.qd


def lwrsim_specs(runs: int, duration: float):
    plan = lwrsim.run_plan("joint", plant="analytic", timing__duration=duration)
    return [
        _core.RunSpec(
            reference=plan.reference,
            controller=None,
            plant=plan.plant,
            ts=plan.ts,
            duration=plan.duration,
            delay_samples=plan.delay_samples,
        )
        for _ in range(runs)
    ], plan


def mujoco_batch(runs: int, duration: float, plan):
    import mujoco
    import mujoco.batch

    from lwrsim.plants.mjcf import load_model

    model = load_model(plan.robot, timestep=plan.ts, integrator="rk4")
    b = mujoco.batch.Batch(model, runs, nthread=2)
    steps = int(round(duration / plan.ts)) + 1
    t = np.arange(steps) * plan.ts
    q_d = plan.reference.sample(plan.ts, t_end=float(t[-1]))[1]

    def go():
        b.reset()
        qpos, qvel, qfrc = b.bind("qpos"), b.bind("qvel"), b.bind("qfrc_applied")
        qpos[:] = q_d[0]
        b.forward()
        for k in range(steps):
            qfrc[:] = KP * (q_d[k] - qpos) - KD * qvel
            b.step()
        return qpos.copy()

    return go, steps


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    m = print_machine()
    specs, plan = lwrsim_specs(args.runs, args.duration)
    samples = _core.sample_count(plan.duration, plan.ts)
    per = args.runs * samples

    def ours():
        out = _core.simulate_lockstep(specs, policy, workers=None, keep_every=0)
        assert all(s == "ok" for s in out["status"]), set(out["message"])

    def whole():
        variations = [{"timing.duration": args.duration}] * args.runs
        b = lwrsim.batch("joint", variations, plant="analytic", policy=policy)
        assert b.ok.all()

    go, steps = mujoco_batch(args.runs, args.duration, plan)
    rows, result = [], {"machine": m, "runs": args.runs, "samples": samples}
    for name, fn, count in (
        ("lwrsim lockstep (simulate_lockstep)", ours, per),
        ("lwrsim.batch(policy=), checks included", whole, per),
        ("mujoco.batch.Batch, RK4, 2 threads", go, args.runs * steps),
    ):
        w = wall_s(fn, repeat=args.repeat)
        us = w["best"] / count * 1e6
        result[name] = {"us_per_sample": us, **w}
        rows.append([name, us, w["best"], w["cpu_best"]])
    base = result["mujoco.batch.Batch, RK4, 2 threads"]["us_per_sample"]
    for r in rows:
        r.append(base / r[1])
    print(
        f"{args.runs} runs of {args.duration:g} s at {1 / plan.ts:g} Hz ({samples} samples each), "
        f"policy tau = Kp (q_d - q) - Kd qd on ({args.runs}, 7) arrays, one call per sample"
    )
    print(table(["", "µs per simulated sample", "wall (s, best)", "CPU (s)", "× mujoco.batch"], rows))
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
