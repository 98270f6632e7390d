"""The joint experiment's closed loop, lwrsim beside the same experiment written
the way a user would today with Pinocchio or MuJoCo, in one run.

    python benchmarks/bench_loop.py [--runs 5] [--no-rust] [--json out.json]

The experiment (docs/model.md §22, scenario 2, analytic plant): the default KUKA LWR 4,
10 s at 1 kHz (10 001 samples), degree-5 trajectory through three points,
computed torque τ = Â w + Ĥ with ω = 2π·10 rad/s, ζ = 1 (friction compensated on
q̇_d, as in the scenario), a delay of one sample and a zero-order hold.

- lwrsim: ``lwrsim._core.simulate`` (the loop in Rust, full log returned),
  time-stepping plant with exact Coulomb friction; also on the frictionless robot.
- Pinocchio: a Python loop, computed torque by ``rnea`` (armature included),
  plant by ``aba`` and semi-implicit Euler (or RK4 with --rk4) at 1 kHz.
- MuJoCo: a Python loop, computed torque by ``mj_rne`` (+ armature · w) after the
  position and velocity stages, plant by ``mj_step`` (Euler, 1 kHz).

The peers run on the frictionless model (Pinocchio has no joint friction; the
MJCF has friction off) and get the reference precomputed into arrays outside
the timed loop, and log only q, q̇ and τ: the ratios are lower bounds of what a
user's loop would cost. Each loop's tracking error is printed as a check that
all three run the same experiment.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import criterion_estimates, print_machine, run_criterion, table, wall_s  # noqa: E402

import lwrsim  # noqa: E402
from lwrsim import _core  # noqa: E402

TS = 1e-3
DURATION = 10.0
OMEGA = 2 * math.pi * 10.0
ZETA = 1.0
POINTS = np.array(
    [
        [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0],
        [0.6, 0.9, 0.4, -0.5, 0.5, 0.2, 0.4],
        [-0.3, 0.4, -0.2, -1.4, -0.4, 0.8, -0.3],
    ]
)
FRICTION = ("Fvm", "Fcm", "Fvl", "Fcl", "offm", "offl")


def frictionless(robot):
    chi = robot.parameters().reshape(robot.dof, 17).copy()
    for name in FRICTION:
        chi[:, lwrsim.PARAM_NAMES.index(name)] = 0.0
    return robot.with_parameters(chi.ravel())


def trajectory(robot):
    return _core.JointTrajectory(POINTS, 0.5 * robot.qd_max, np.full(robot.dof, 2.0))


def reference(robot):
    """q_d, q̇_d, q̈_d at the 10 001 samples (held after the trajectory ends)."""
    _, q, qd, qdd = trajectory(robot).sample(TS, DURATION)
    return q, qd, qdd


def lwrsim_run(robot):
    def run():
        n = robot.dof
        ctc = _core.ComputedTorque.from_omega(robot, np.full(n, OMEGA), np.full(n, ZETA), friction="desired")
        plant = _core.AnalyticPlant(robot)
        return _core.simulate(trajectory(robot), ctc, plant, TS, DURATION)

    return run


def pinocchio_run(robot, ref, rk4=False):
    import pinocchio as pin

    from lwrsim.interop.pinocchio import to_pinocchio

    model = to_pinocchio(robot)
    data = model.createData()
    q_d, qd_d, qdd_d = ref
    n, rows = robot.dof, len(q_d)
    kp, kv = OMEGA**2, 2 * ZETA * OMEGA
    h = TS

    def run():
        Q, V, T = np.zeros((rows, n)), np.zeros((rows, n)), np.zeros((rows, n))
        q, v = q_d[0].copy(), np.zeros(n)
        applied = None
        for k in range(rows):
            Q[k], V[k] = q, v
            w = qdd_d[k] + kv * (qd_d[k] - v) + kp * (q_d[k] - q)
            tau = pin.rnea(model, data, q, v, w)
            T[k] = tau
            applied, tau = (tau if applied is None else applied), tau  # one-sample delay
            if rk4:

                def f(q_, v_, applied=applied):
                    return v_, pin.aba(model, data, q_, v_, applied)

                k1q, k1v = f(q, v)
                k2q, k2v = f(q + h / 2 * k1q, v + h / 2 * k1v)
                k3q, k3v = f(q + h / 2 * k2q, v + h / 2 * k2v)
                k4q, k4v = f(q + h * k3q, v + h * k3v)
                q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
                v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            else:
                v = v + h * pin.aba(model, data, q, v, applied)
                q = q + h * v
            applied = tau
        return {"q": Q, "qd": V, "tau_ctrl": T, "q_d": q_d, "qd_d": qd_d}

    return run


def mujoco_run(robot, ref):
    import mujoco

    from lwrsim.plants.mjcf import load_model

    m = load_model(robot, friction=False, integrator="euler", timestep=TS)
    d = mujoco.MjData(m)
    q_d, qd_d, qdd_d = ref
    n, rows = robot.dof, len(q_d)
    kp, kv = OMEGA**2, 2 * ZETA * OMEGA
    armature = np.array(m.dof_armature)
    rne = np.zeros(n)

    def run():
        mujoco.mj_resetData(m, d)
        Q, V, T = np.zeros((rows, n)), np.zeros((rows, n)), np.zeros((rows, n))
        d.qpos[:] = q_d[0]
        applied = None
        for k in range(rows):
            q, v = d.qpos, d.qvel
            Q[k], V[k] = q, v
            w = qdd_d[k] + kv * (qd_d[k] - v) + kp * (q_d[k] - q)
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_comVel(m, d)
            d.qacc[:] = w
            mujoco.mj_rne(m, d, 1, rne)
            tau = rne + armature * w
            T[k] = tau
            d.ctrl[:] = tau if applied is None else applied
            mujoco.mj_step(m, d)
            applied = tau
        return {"q": Q, "qd": V, "tau_ctrl": T, "q_d": q_d, "qd_d": qd_d}

    return run


def errors(log):
    e = np.abs(np.asarray(log["q_d"]) - np.asarray(log["q"])).max()
    ed = np.abs(np.asarray(log["qd_d"]) - np.asarray(log["qd"])).max()
    return e, ed


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="timed runs of each loop (best and median)")
    ap.add_argument("--peer-runs", type=int, default=3, help="timed runs of each Python peer loop")
    ap.add_argument("--rk4", action="store_true", help="Pinocchio plant by RK4 instead of semi-implicit Euler")
    ap.add_argument("--no-rust", action="store_true", help="skip the criterion loop bench (use its last results)")
    ap.add_argument(
        "--stat",
        choices=("cpu", "wall"),
        default="cpu",
        help="ratios from the best CPU time (default: robust to other load) or best wall time",
    )
    ap.add_argument(
        "--pairs",
        type=int,
        default=15,
        help="rounds of lwrsim.run and the Pinocchio loop timed back to back (0: none)",
    )
    ap.add_argument("--json", help="write the figures to this file")
    args = ap.parse_args(argv)

    mach = print_machine()
    robot = lwrsim.Robot.load()
    r0 = frictionless(robot)
    ref = reference(robot)
    rows = len(ref[0])
    print(
        f"Joint experiment: {robot.name}, {DURATION:g} s at {1 / TS:g} Hz ({rows} samples), "
        f"trajectory {trajectory(robot).duration:.2f} s then hold\n"
    )

    loops = {}
    if hasattr(_core, "simulate"):
        loops["lwrsim (simulate, friction)"] = lwrsim_run(robot)
        loops["lwrsim (simulate, frictionless)"] = lwrsim_run(r0)
    # What a user calls: the scenario's run (checks, summary and all); the joint
    # scenario simulates 10.875 s, so its time is given per 10 s simulated.
    scenario_s = lwrsim.run("joint", plant="analytic").t[-1] + TS
    run_key = f"lwrsim.run('joint', plant='analytic'), per {DURATION:g} s (scenario: {scenario_s:.3f} s)"
    loops[run_key] = lambda: lwrsim.run("joint", plant="analytic").arrays
    loops[f"Pinocchio loop (rnea + aba, {'RK4' if args.rk4 else 'semi-implicit Euler'})"] = pinocchio_run(
        r0, ref, args.rk4
    )
    loops["MuJoCo loop (mj_rne + mj_step, Euler)"] = mujoco_run(r0, ref)

    res = {}
    for name, run in loops.items():
        log = run()  # warm up, and the tracking check
        e, ed = errors(log)
        runs = args.runs if name.startswith("lwrsim") else args.peer_runs
        t = wall_s(run, runs)
        if name == run_key:
            t = {k: v if k == "runs" else v * DURATION / scenario_s for k, v in t.items()}
        res[name] = {"wall_s": t, "max_e": float(e), "max_ed": float(ed)}

    if not args.no_rust:
        print("Running the criterion loop bench (cargo bench -p lwrsim-core --bench loop) ...", flush=True)
        run_criterion("loop", measurement_s=5.0)
    crit = criterion_estimates("joint_experiment")
    step = criterion_estimates("joint_experiment_step")
    if "loop_10s_1kHz" in crit:
        c = crit["loop_10s_1kHz"]
        res["lwrsim Rust loop (criterion)"] = {
            "wall_s": {"best": c["best"] * 1e-6, "median": c["median"] * 1e-6},
            "max_e": None,
            "max_ed": None,
        }

    base_key = next((k for k in res if k.startswith("lwrsim")), None)
    stat = "cpu_best" if args.stat == "cpu" else "best"

    def secs(r):
        return r["wall_s"].get(stat, r["wall_s"]["best"])

    base = secs(res[base_key]) if base_key else None
    rows_out = []
    for name, r in res.items():
        w = r["wall_s"]
        rows_out.append(
            [
                name,
                w.get("cpu_best"),
                w["best"] * 1e3,
                w["median"] * 1e3,
                DURATION / secs(r),
                None if base is None else secs(r) / base,
                None if r["max_e"] is None else f"{r['max_e']:.1e}",
                None if r["max_ed"] is None else f"{r['max_ed']:.1e}",
            ]
        )
        if rows_out[-1][1] is not None:
            rows_out[-1][1] *= 1e3
    label = "CPU" if args.stat == "cpu" else "wall"
    print(
        table(
            [
                "loop",
                "CPU best (ms)",
                "wall best (ms)",
                "wall median (ms)",
                f"× real time ({label})",
                f"time / {base_key} ({label})",
                "max |e| rad",
                "max |ė| rad/s",
            ],
            rows_out,
        )
    )

    # Overhead: the loop's CPU time per sample against the dynamics it calls per
    # sample, timed alone (criterion best samples): controller idm + plant bias,
    # inertia and Cholesky solve, i.e. idm + forward.
    dyn = criterion_estimates("kuka_lwr4")
    ours = res.get("lwrsim (simulate, friction)")
    if ours and "idm_plus_forward" in step:
        per_sample = ours["wall_s"]["cpu_best"] / rows * 1e6
        ref_calls = {"idm + forward (what one sample calls)": step["idm_plus_forward"]["best"]}
        if all(k in dyn for k in ("idm", "inertia", "forward")):
            ref_calls["idm + inertia + forward"] = sum(dyn[k]["best"] for k in ("idm", "inertia", "forward"))
        print(f"\nLoop overhead: {per_sample:.3f} µs CPU per sample (simulate, friction) against")
        for label, us in ref_calls.items():
            print(f"  {label}: {us:.3f} µs -> overhead {100 * (per_sample / us - 1):.0f} %")
        res["overhead"] = {"per_sample_us": per_sample, **ref_calls}
    # The machine's speed can move by 2x between one loop's runs and the next's: the
    # ratio is also taken round by round, each lwrsim.run timed next to a Pinocchio loop.
    pin_key = next(k for k in loops if k.startswith("Pinocchio"))
    if args.pairs > 0:
        ratios = []
        for _ in range(args.pairs):
            c0 = time.process_time()
            loops[run_key]()
            c1 = time.process_time()
            loops[pin_key]()
            c2 = time.process_time()
            ratios.append((c2 - c1) / ((c1 - c0) * DURATION / scenario_s))
        ratios.sort()
        print(
            f"\nPinocchio loop / lwrsim.run per {DURATION:g} s, {args.pairs} rounds back to back (CPU): "
            f"median {statistics.median(ratios):.1f}x, quartiles {ratios[len(ratios) // 4]:.1f}x to "
            f"{ratios[(3 * len(ratios)) // 4]:.1f}x"
        )
        res["paired_ratio"] = {"median": statistics.median(ratios), "all": ratios}
    print("\nTargets: lwrsim ≤ 15 ms (≥ 650× real time), ≥ 10× faster than both peers, loop overhead ≤ 50 %")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": mach, "loops": res}, f, indent=1)


if __name__ == "__main__":
    main()
