"""Cost of one inverse geometric model (IGM) solve on the default 7-joint robot,
side by side with Robotics Toolbox and a Pinocchio CLIK loop on the same poses,
in one run.

    python benchmarks/bench_igm.py [--no-rust] [--rounds 5] [--steps 2000] [--clock cpu|wall] [--json out.json]

Two cases, the same poses for every solver (and for the criterion bench
crates/lwrsim-core/benches/igm.rs, which repeats the formulas):

- warm: a Cartesian path sampled at 1 kHz, the DGM of the periodic joint path
  q_j(t) = C_j + 0.25 sin(2π t / 2 s + 0.9 j) (q2, q4, q6 at least 0.45 rad from
  the LWR's singular values 0), each solve seeded with the solver's previous
  solution (the last successful one after a failure).
- cold: 200 targets, the DGM of well-spread configurations, each solved from
  another well-spread (far) configuration.

Solvers and their settings (same tolerance where the solver allows it):

- lwrsim from Rust (criterion) and from Python (``Robot.igm``; in one warm row
  the binding ``lwrsim._core.igm`` alone, without the wrapper): stops when
  |p_d - p| < 1e-10 m and |log(R_d Rᵀ)| < 1e-10 rad, at most 100 iterations,
  joint limits respected, restarts 0 (and 4 in one cold row).
- Robotics Toolbox ``ikine_LM`` (Python) and ``ik_LM`` (its C++ solver) on an
  ``rtb.DHRobot`` of ``RevoluteMDH`` links built from the MDH table, with
  Sugihara's damping E I + 1e-4 I (and ikine_LM's default, Chan's k E I, in a
  row of its own: at this tolerance its damping vanishes, JᵀJ of the redundant
  arm is singular and the solve stops on numpy's LinAlgError): stops when
  E = ½|e|² < ½·1e-20 (|e| < 1e-10, e the angle-axis error), ilimit 100,
  slimit 1 (one search from the seed; 5 in one cold row, its further searches
  from random configurations), solutions outside the limits rejected.
- Pinocchio damped CLIK loop in Python (log6 of the frame placement error,
  ``getFrameJacobian`` LOCAL, Jlog6, damped least squares with damping 1e-12,
  ``integrate``): full step (dt = 1, ``--pin-dt``), stops when the linear and
  angular parts of log6 are each < 1e-10, at most 100 iterations; no limit
  handling in the loop: angles are brought into (-π, π] afterwards and a
  solution still outside the limits is counted a failure.

Success: the solver says it converged and q is within the joint limits. The
residual column is recomputed for every solver with lwrsim's DGM (max over the
successful solves of |p_d - p| and of the rotation angle of R_d Rᵀ). Before
timing, Robotics Toolbox's fkine and Pinocchio's frame placement are compared
with lwrsim's dgm on random configurations.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from importlib import metadata

import numpy as np

sys.path.insert(0, __import__("os").path.dirname(__file__))
from common import ROOT, criterion_estimates, print_machine, run_criterion, table  # noqa: E402

import lwrsim  # noqa: E402

# The path and the spread sequences: the same formulas as benches/igm.rs.
PATH_CENTRE = np.array([0.3, 0.7, -0.3, -1.4, 0.4, 0.9, 0.2])
PATH_AMPLITUDE = 0.25
PATH_PERIOD = 2.0
PATH_PHASE = 0.9
PATH_RATE = 1000.0
COLD_COUNT = 200
TARGET_PRIMES = (2, 3, 5, 7, 11, 13, 17)
SEED_PRIMES = (19, 23, 29, 31, 37, 41, 43)

TOL = 1e-10
MAX_ITER = 100
# Sugihara's damping E I + k I, k from the toolbox's advised range (0.1 to 1e-4):
# Chan's default k E I vanishes with E on a redundant arm, J^T J is then
# singular and ikine_LM stops on numpy's LinAlgError (its own row shows it).
RTB_K = 1e-4
RTB_CHAN = "rtb ikine_LM (chan, default)"
RTB = f"rtb ikine_LM (sugihara {RTB_K:g})"
RTB_CPP = f"rtb ik_LM C++ (sugihara {RTB_K:g})"


def path_configurations(steps: int) -> np.ndarray:
    t = np.arange(steps)[:, None] / PATH_RATE
    j = np.arange(len(PATH_CENTRE))
    return PATH_CENTRE + PATH_AMPLITUDE * np.sin(2 * np.pi * t / PATH_PERIOD + j * PATH_PHASE)


def spread_configurations(robot, count: int, primes) -> np.ndarray:
    """Weyl sequence frac(0.5 + i frac(√p_j)) in the joint box, 5 % in from each limit."""
    steps = np.sqrt(np.asarray(primes, dtype=float)) % 1.0
    u = (0.5 + np.arange(count)[:, None] * steps) % 1.0
    return robot.q_min + (robot.q_max - robot.q_min) * (0.05 + 0.9 * u)


def rotation_angle(r: np.ndarray) -> float:
    """Angle of a rotation matrix, accurate near 0 (atan2 of sin and cos)."""
    s = 0.5 * np.linalg.norm([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return float(np.arctan2(s, 0.5 * (np.trace(r) - 1.0)))


def residual(robot, target: np.ndarray, q: np.ndarray) -> tuple[float, float]:
    t = robot.dgm(q)
    return float(np.linalg.norm(target[:3, 3] - t[:3, 3])), rotation_angle(target[:3, :3] @ t[:3, :3].T)


# --- solvers: solve(target 4x4, seed) -> (q, converged, iterations) ---------------


def lwrsim_solver(robot, restarts: int, binding_only: bool = False):
    """``Robot.igm``, the public call (binding, then the report's dataclass), or
    with `binding_only` the binding ``_core.igm`` alone (report as a dict)."""
    from lwrsim import _core

    opts = dict(tol_p=TOL, tol_o=TOL, max_iter=MAX_ITER, restarts=restarts)

    def solve(target, seed):
        try:
            q, rep = robot.igm(target, seed, **opts)
            return q, True, rep.iterations
        except lwrsim.IgmError as e:
            return None, False, e.iterations

    def solve_core(target, seed):
        try:
            q, rep = _core.igm(robot, target, seed, **opts)
            return q, True, rep["iterations"]
        except lwrsim.IgmError as e:
            return None, False, e.iterations

    return solve_core if binding_only else solve


def has_lwrsim_igm(robot) -> bool:
    return hasattr(robot, "igm") and hasattr(lwrsim, "IgmError")


def rtb_model(robot):
    """The robot as an ``rtb.DHRobot`` of ``RevoluteMDH`` links (Craig's modified
    DH: a = lwrsim's d, d = lwrsim's r), with base, tool and limits."""
    import roboticstoolbox as rtb
    from spatialmath import SE3

    links = []
    for (sigma, alpha, d, theta, r), lo, hi in zip(robot.mdh, robot.q_min, robot.q_max):
        if sigma != 0:
            raise ValueError("the Robotics Toolbox model here is for revolute joints only")
        links.append(rtb.RevoluteMDH(d=r, a=d, alpha=alpha, offset=theta, qlim=[lo, hi]))
    return rtb.DHRobot(links, name=robot.name, base=SE3(robot.base, check=False), tool=SE3(robot.tool, check=False))


def rtb_solvers(ets, slimit: int, method: str, k: float):
    """``ikine_LM`` (Python) and ``ik_LM`` (C++) on `ets`, built once (DHRobot's own
    methods would rebuild the ETS on every call)."""
    tol_e = 0.5 * TOL**2

    def ikine(target, seed):
        sol = ets.ikine_LM(
            target, q0=seed, ilimit=MAX_ITER, slimit=slimit, tol=tol_e, joint_limits=True, method=method, k=k, seed=0
        )
        return sol.q, bool(sol.success), sol.iterations

    def ik_cpp(target, seed):
        sol = ets.ik_LM(
            target, q0=seed, ilimit=MAX_ITER, slimit=slimit, tol=tol_e, joint_limits=True, method=method, k=k
        )
        return sol.q, bool(sol.success), sol.iterations

    return ikine, ik_cpp


def pinocchio_clik(model, dt: float, damp: float = 1e-12):
    """The damped CLIK loop of Pinocchio's inverse-kinematics example, on the tool frame."""
    import pinocchio as pin

    from lwrsim.interop.pinocchio import TOOL_FRAME

    data = model.createData()
    fid = model.getFrameId(TOOL_FRAME)
    eye6 = np.eye(6)
    local = pin.ReferenceFrame.LOCAL

    def solve(target, seed):
        o_m_des = pin.SE3(target[:3, :3], target[:3, 3])
        q = np.array(seed, dtype=float)
        for i in range(MAX_ITER + 1):
            pin.computeJointJacobians(model, data, q)  # forward kinematics and joint Jacobians, one pass
            i_m_d = pin.updateFramePlacement(model, data, fid).actInv(o_m_des)
            err = pin.log6(i_m_d).vector
            if np.linalg.norm(err[:3]) < TOL and np.linalg.norm(err[3:]) < TOL:
                return q, True, i
            if i == MAX_ITER:
                break
            jac = -pin.Jlog6(i_m_d.inverse()) @ pin.getFrameJacobian(model, data, fid, local)
            v = -jac.T @ np.linalg.solve(jac @ jac.T + damp * eye6, err)
            q = pin.integrate(model, q, v * dt)
        return q, False, MAX_ITER

    def solve_wrapped(target, seed):
        # The loop knows no limits: bring angles into (-π, π] as Robotics Toolbox
        # does before its own limit check.
        q, ok, it = solve(target, seed)
        return (q + np.pi) % (2 * np.pi) - np.pi, ok, it

    return solve_wrapped


# --- the agreement checks ---------------------------------------------------------


def check_models(robot, ets, dh, pin_model, count=20):
    """Largest |difference| of the 4x4 tool pose: Robotics Toolbox (DHRobot.fkine
    and its ETS) and Pinocchio vs lwrsim's dgm."""
    import pinocchio as pin

    from lwrsim.interop.pinocchio import TOOL_FRAME

    data = pin_model.createData()
    fid = pin_model.getFrameId(TOOL_FRAME)
    err = {"rtb fkine": 0.0, "rtb ets": 0.0, "pinocchio": 0.0}
    for q in robot.random_configurations(count, np.random.default_rng(3)):
        t = robot.dgm(q)
        err["rtb fkine"] = max(err["rtb fkine"], np.abs(dh.fkine(q).A - t).max())
        err["rtb ets"] = max(err["rtb ets"], np.abs(ets.eval(q) - t).max())
        pin.forwardKinematics(pin_model, data, q)
        err["pinocchio"] = max(
            err["pinocchio"], np.abs(pin.updateFramePlacement(pin_model, data, fid).homogeneous - t).max()
        )
    return err


# --- running and timing -------------------------------------------------------------


def run_path(solve, targets, q0):
    """Each target from the previous solution (the last good one after a failure)."""
    out = []
    seed = q0
    for t in targets:
        q, ok, it = solve(t, seed)
        out.append((q, ok, it))
        if ok:
            seed = q
    return out


def run_cold(solve, targets, seeds):
    return [solve(t, s) for t, s in zip(targets, seeds)]


def summarise(robot, targets, results, path: bool) -> dict:
    lo, hi = robot.q_min - 1e-12, robot.q_max + 1e-12
    good, iters, res_p, res_o, steps = 0, [], 0.0, 0.0, 0.0
    prev = None
    for t, (q, ok, it) in zip(targets, results):
        iters.append(it)
        if not ok or q is None:
            continue
        q = np.asarray(q)
        if np.any(q < lo) or np.any(q > hi):
            continue
        good += 1
        rp, ro = residual(robot, t, q)
        res_p, res_o = max(res_p, rp), max(res_o, ro)
        if path and prev is not None:
            steps = max(steps, float(np.abs(q - prev).max()))
        prev = q
    return {
        "solves": len(targets),
        "successes": good,
        "mean_iterations": float(np.mean(iters)),
        "max_residual_p": res_p,
        "max_residual_o": res_o,
        "max_step": steps if path else None,
    }


def timed_passes(runs: dict, rounds: int, clock: str) -> dict:
    """Each pass of each solver in turn, `rounds` rounds (a burst of load then hits
    every solver alike); µs per solve, best and median over the passes, of this
    process's CPU time (which time slicing by other load on a shared machine does
    not inflate; every solver here runs on one thread) or of wall time."""
    times = {k: [] for k in runs}
    first = {}
    for _ in range(rounds):
        for k, (fn, count) in runs.items():
            c0, t0 = time.process_time(), time.perf_counter()
            out = fn()
            dt = time.process_time() - c0 if clock == "cpu" else time.perf_counter() - t0
            times[k].append(dt / count * 1e6)
            first.setdefault(k, out)
    return {
        k: {"best": min(v), "median": statistics.median(v), "passes": len(v), "results": first[k]}
        for k, v in times.items()
    }


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--no-rust", action="store_true", help="skip the criterion run (use its last results if any)")
    ap.add_argument("--rounds", type=int, default=5, help="timed passes per solver (best and median over them)")
    ap.add_argument("--steps", type=int, default=int(PATH_PERIOD * PATH_RATE), help="path samples (1 kHz)")
    ap.add_argument("--stat", choices=("best", "median"), default="best")
    ap.add_argument(
        "--clock",
        choices=("cpu", "wall"),
        default="cpu",
        help="time of the Python passes: this process's CPU time (default) or wall time",
    )
    ap.add_argument("--pin-dt", type=float, default=1.0, help="step factor of the Pinocchio CLIK loop")
    ap.add_argument("--json", help="write the figures to this file")
    args = ap.parse_args(argv)

    from lwrsim.interop.pinocchio import to_pinocchio

    mach = print_machine()
    print("Peers: " + ", ".join(f"{d} {_version(d)}" for d in ("roboticstoolbox-python", "spatialmath-python", "pin")))
    robot = lwrsim.Robot.load()
    print(f"Robot: {robot.name}, {robot.dof} joints, tool at {robot.tool[:3, 3]} m from frame {robot.dof}")

    try:
        dh = rtb_model(robot)
        ets = dh.ets()
    except ImportError as e:
        print(f"Robotics Toolbox not available ({e}); its rows are left out")
        dh = ets = None
    pm = to_pinocchio(robot)
    if dh is not None:
        err = check_models(robot, ets, dh, pm)
        print(
            "Agreement of the tool pose with lwrsim's dgm (max |difference| over 20 configurations): "
            + ", ".join(f"{k} {v:.1e}" for k, v in err.items())
        )
        if max(err.values()) > 1e-12:
            raise SystemExit("the peer models differ from lwrsim's: not timing different robots")

    q_path = path_configurations(args.steps)
    path = [robot.dgm(q) for q in q_path]
    q0 = q_path[0]
    cold_t = [robot.dgm(q) for q in spread_configurations(robot, COLD_COUNT, TARGET_PRIMES)]
    cold_s = list(spread_configurations(robot, COLD_COUNT, SEED_PRIMES))
    sigma = [np.linalg.svd(robot.jacobian(q), compute_uv=False)[-1] for q in q_path]
    print(
        f"Warm path: {len(path)} poses at 1 kHz, σ_min(J) in [{min(sigma):.3f}, {max(sigma):.3f}]; "
        f"cold: {COLD_COUNT} targets from far seeds (mean |q_seed - q_target|∞ "
        f"{np.mean(np.abs(np.array(cold_s) - spread_configurations(robot, COLD_COUNT, TARGET_PRIMES)).max(axis=1)):.2f} rad)"
    )

    solvers_warm, solvers_cold = {}, {}
    if has_lwrsim_igm(robot):
        solvers_warm["lwrsim Python"] = lwrsim_solver(robot, 0)
        solvers_warm["lwrsim Python, _core.igm"] = lwrsim_solver(robot, 0, binding_only=True)
        solvers_cold["lwrsim Python"] = solvers_warm["lwrsim Python"]
        solvers_cold["lwrsim Python, restarts 4"] = lwrsim_solver(robot, 4)
    else:
        print("lwrsim's Python IGM binding is not built here: its rows are left out")
    if dh is not None:
        chan, _ = rtb_solvers(ets, 1, "chan", 1.0)
        ikine, ik_cpp = rtb_solvers(ets, 1, "sugihara", RTB_K)
        ikine5, _ = rtb_solvers(ets, 5, "sugihara", RTB_K)
        solvers_warm[RTB_CHAN] = solvers_cold[RTB_CHAN] = chan
        solvers_warm[RTB] = solvers_cold[RTB] = ikine
        solvers_cold[RTB + ", slimit 5"] = ikine5
        solvers_warm[RTB_CPP] = solvers_cold[RTB_CPP] = ik_cpp
    solvers_warm["Pinocchio CLIK"] = solvers_cold["Pinocchio CLIK"] = pinocchio_clik(pm, args.pin_dt)

    if not args.no_rust:
        print("Running the criterion bench (cargo bench -p lwrsim-core --bench igm) ...", flush=True)
        if not run_criterion("igm"):
            print("criterion run failed; Rust rows from earlier results if any")
    rust = criterion_estimates("igm")
    stats_file = ROOT / "target" / "criterion" / "igm_stats.json"
    rust_stats = json.loads(stats_file.read_text()) if stats_file.is_file() else {}

    print(f"Timing: {args.rounds} interleaved passes per solver ...", flush=True)
    warm = timed_passes(
        {k: ((lambda f=f: run_path(f, path, q0)), len(path)) for k, f in solvers_warm.items()}, args.rounds, args.clock
    )
    cold = timed_passes(
        {k: ((lambda f=f: run_cold(f, cold_t, cold_s)), COLD_COUNT) for k, f in solvers_cold.items()},
        args.rounds,
        args.clock,
    )

    report = {
        "machine": mach,
        "settings": {
            "tol": TOL,
            "max_iter": MAX_ITER,
            "pin_dt": args.pin_dt,
            "rounds": args.rounds,
            "stat": args.stat,
            "clock": args.clock,
        },
    }
    for case, timed, targets, key in (("warm", warm, path, "warm_path"), ("cold", cold, cold_t, "cold")):
        rows = {}
        if key in rust:
            rows["lwrsim Rust"] = {"us": rust[key][args.stat], **rust_stats.get(key, {}), "max_step": None}
            if "mean_iterations" in rows["lwrsim Rust"]:
                rows["lwrsim Rust"]["mean_iterations"] = float(rows["lwrsim Rust"]["mean_iterations"])
        for k, v in timed.items():
            rows[k] = {"us": v[args.stat], **summarise(robot, targets, v["results"], path=case == "warm")}
        report[case] = rows
        ref_rust = rows.get("lwrsim Rust", {}).get("us")
        ref_py = rows.get("lwrsim Python", {}).get("us")
        head = ["solver", "µs / solve", "iterations", "success", "max residual (m / rad)"]
        if case == "warm":
            head.append("max |Δq| step (rad)")
        head += ["× lwrsim Rust", "× lwrsim Py"]
        out = []
        for k, r in rows.items():
            line = [
                k,
                r["us"],
                r.get("mean_iterations"),
                f"{100 * r['successes'] / r['solves']:.1f} %" if "successes" in r else None,
                f"{r['max_residual_p']:.1e} / {r['max_residual_o']:.1e}" if "max_residual_p" in r else None,
            ]
            if case == "warm":
                line.append(None if r.get("max_step") is None else f"{r['max_step']:.1e}")
            line += [None if ref_rust is None else r["us"] / ref_rust, None if ref_py is None else r["us"] / ref_py]
            out.append(line)
        full = int(PATH_PERIOD * PATH_RATE)
        title = (
            f"Warm: {len(path)} poses of a 1 kHz path, each from the previous solution"
            + (f" (Rust row: all {full})" if len(path) != full else "")
            if case == "warm"
            else f"Cold: {COLD_COUNT} targets, each from a far seed"
        )
        print(
            f"\n{title}; µs per solve, {args.stat} of {args.rounds} passes, {args.clock} time "
            f"(Rust: criterion, {'best sample' if args.stat == 'best' else 'median'})\n"
        )
        print(table(head, out))

    print(
        f"\nTolerances: lwrsim |e_p| < {TOL:g} m and |e_o| < {TOL:g} rad; rtb E = ½|e|² < {0.5 * TOL**2:g} "
        f"(|e| < {TOL:g}); Pinocchio |log6| linear and angular parts < {TOL:g}; at most {MAX_ITER} iterations "
        f"per search. Pinocchio CLIK dt {args.pin_dt:g}, damping 1e-12."
    )
    w = report["warm"]
    targets = []
    if "lwrsim Rust" in w:
        targets.append(("Rust warm solve <= 5 µs", w["lwrsim Rust"]["us"] <= 5.0, f"{w['lwrsim Rust']['us']:.2f} µs"))
    ikine = [w[k]["us"] for k in (RTB, RTB_CHAN) if k in w]
    for ref in ("lwrsim Rust", "lwrsim Python"):
        if ref in w and ikine:
            # Against the faster of the two ikine_LM rows.
            x = min(ikine) / w[ref]["us"]
            targets.append((f"{ref} >= 100x faster than ikine_LM (warm)", x >= 100, f"{x:.0f}x"))
    print("\nTargets:")
    for label, ok, val in targets:
        print(f"  {label}: {val} -> {'met' if ok else 'MISSED'}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1, default=lambda o: None)


if __name__ == "__main__":
    main()
