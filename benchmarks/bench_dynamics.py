"""Per-call cost of the dynamic and geometric model of the default 7-joint robot,
side by side with Pinocchio and MuJoCo on the same robot, in one run.

    python benchmarks/bench_dynamics.py [--no-rust] [--repeat 31] [--json out.json]

Columns: lwrsim from Rust (criterion, run here unless --no-rust), lwrsim from
Python (``lwrsim.Robot.load()`` methods), Pinocchio from Python (``rnea``,
``crba``, ``aba``, ``computeJointTorqueRegressor``, frame placement, frame
Jacobian) and MuJoCo from Python (``mj_rne``, ``mj_fullM``, ``mj_forward`` with
the stages each needs), then the ratios peer / lwrsim from Python; and, compiled
code against compiled code, the same MuJoCo stage sequences timed from C
(benchmarks/native/mujoco_calls.c, built with the C compiler if there is one)
beside lwrsim from Rust. Pinocchio's wheel ships no Eigen headers, so Pinocchio
is timed from Python only.

Like with like: every engine gets the same 7-joint model (Pinocchio via
``lwrsim.interop.pinocchio.to_pinocchio``, MuJoCo via
``lwrsim.plants.mjcf.load_model(friction=False)``), drive inertias as
armature. lwrsim's idm and forward also evaluate friction (the peers' calls do
not); the cost is the same with friction zero (a row shows it). Before timing,
the results of the three engines are compared on a few random states and the
largest difference is printed, so the table times equal quantities.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

sys.path.insert(0, __import__("os").path.dirname(__file__))
from common import criterion_estimates, interleaved_us, per_call_us, print_machine, run_criterion, table  # noqa: E402

import lwrsim  # noqa: E402

FRICTION = ("Fvm", "Fcm", "Fvl", "Fcl", "offm", "offl")


def frictionless(robot):
    chi = robot.parameters().reshape(robot.dof, 17).copy()
    for name in FRICTION:
        chi[:, lwrsim.PARAM_NAMES.index(name)] = 0.0
    return robot.with_parameters(chi.ravel())


def states(robot, count, seed=1):
    rng = np.random.default_rng(seed)
    q = robot.random_configurations(count, rng)
    qd = rng.uniform(-1.5, 1.5, (count, robot.dof))
    qdd = rng.uniform(-3.0, 3.0, (count, robot.dof))
    tau = rng.uniform(-20.0, 20.0, (count, robot.dof))
    return q, qd, qdd, tau


def full_inertia(m, d, out):
    """mj_fullM across MuJoCo 3 (from d.qM) and 4 (from d)."""
    import mujoco

    if hasattr(d, "qM"):
        mujoco.mj_fullM(m, out, d.qM)
    else:
        mujoco.mj_fullM(m, d, out)
    return out


def mujoco_native(robot, q, qd, qdd, tau) -> dict[str, dict]:
    """MuJoCo's calls timed from C (benchmarks/native/mujoco_calls.c, built here
    with the C compiler against the mujoco wheel's library); {} if that fails."""
    import os
    import shutil
    import subprocess
    import tempfile

    import mujoco

    from lwrsim.plants.mjcf import write_mjcf

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return {}
    pkg = os.path.dirname(mujoco.__file__)
    libs = [f for f in os.listdir(pkg) if f.startswith("libmujoco.so")]
    if not libs:
        return {}
    src = os.path.join(os.path.dirname(os.path.abspath(__file__)), "native", "mujoco_calls.c")
    with tempfile.TemporaryDirectory() as tmp:
        exe, xml = os.path.join(tmp, "mujoco_calls"), os.path.join(tmp, "robot.xml")
        build = subprocess.run(
            [
                cc,
                "-O2",
                "-o",
                exe,
                src,
                "-I",
                os.path.join(pkg, "include"),
                os.path.join(pkg, libs[0]),
                f"-Wl,-rpath,{pkg}",
            ],
            capture_output=True,
            text=True,
        )
        if build.returncode != 0:
            print("native MuJoCo bench not built:", build.stderr[-500:])
            return {}
        write_mjcf(robot, xml, friction=False)
        args = [repr(float(x)) for v in (q, qd, qdd, tau) for x in v]
        run = subprocess.run([exe, xml, *args], capture_output=True, text=True)
        if run.returncode != 0:
            print("native MuJoCo bench failed:", run.stderr[-500:])
            return {}
    out = {}
    for line in run.stdout.splitlines():
        name, us = line.split()
        out[name] = {"best": float(us), "median": float(us)}
    return out


def check_agreement(robot, pin_model, mj_model, count=20):
    """Largest difference lwrsim vs Pinocchio and vs MuJoCo on random states."""
    import mujoco
    import pinocchio as pin

    r0 = frictionless(robot)
    pdata = pin_model.createData()
    d = mujoco.MjData(mj_model)
    n = robot.dof
    err = {"idm": [0.0, 0.0], "inertia": [0.0, 0.0], "forward": [0.0, 0.0], "regressor": [0.0, None]}
    mass = np.zeros((n, n))
    rne = np.zeros(n)
    for q, qd, qdd, tau in zip(*states(robot, count, seed=7)):
        t = r0.idm(q, qd, qdd)
        err["idm"][0] = max(err["idm"][0], np.abs(t - pin.rnea(pin_model, pdata, q, qd, qdd)).max())
        a = r0.inertia(q)
        pa = pin.crba(pin_model, pdata, q)
        pa = np.triu(pa) + np.triu(pa, 1).T
        err["inertia"][0] = max(err["inertia"][0], np.abs(a - pa).max())
        f = r0.forward(q, qd, tau)
        err["forward"][0] = max(err["forward"][0], np.abs(f - pin.aba(pin_model, pdata, q, qd, tau)).max())
        # Pinocchio's regressor is n x 10n (no drive or friction columns).
        w = r0.regressor(q, qd, qdd).reshape(n, n, 17)
        pw = pin.computeJointTorqueRegressor(pin_model, pdata, q, qd, qdd).reshape(n, n, 10)
        # lwrsim's J is about O_j (tensor elements), Pinocchio's about the CoM
        # (same columns after a change of parameters): compare the torques.
        chi = r0.parameters().reshape(n, 17)
        pi = np.stack([pin_model.inertias[j + 1].toDynamicParameters() for j in range(n)])
        ia = chi[:, 0] * qdd
        err["regressor"][0] = max(
            err["regressor"][0],
            np.abs(np.einsum("ijk,jk->i", w, chi) - (np.einsum("ijk,jk->i", pw, pi) + ia)).max(),
        )
        d.qpos[:], d.qvel[:], d.qacc[:] = q, qd, qdd
        mujoco.mj_kinematics(mj_model, d)
        mujoco.mj_comPos(mj_model, d)
        mujoco.mj_crb(mj_model, d)
        mujoco.mj_comVel(mj_model, d)
        mujoco.mj_rne(mj_model, d, 1, rne)
        full_inertia(mj_model, d, mass)
        # mj_rne has no armature term: add Ia q̈ to compare with the motor-side idm.
        err["idm"][1] = max(err["idm"][1], np.abs(t - (rne + chi[:, 0] * qdd)).max())
        err["inertia"][1] = max(err["inertia"][1], np.abs(a - mass).max())
        d.ctrl[:] = tau
        mujoco.mj_forward(mj_model, d)
        err["forward"][1] = max(err["forward"][1], np.abs(f - d.qacc).max())
    return err


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--no-rust", action="store_true", help="skip the criterion run (use its last results if any)")
    ap.add_argument("--no-native", action="store_true", help="skip MuJoCo timed from C")
    ap.add_argument("--repeat", type=int, default=31, help="timed batches per call (best and median over them)")
    ap.add_argument(
        "--stat",
        choices=("best", "median"),
        default="best",
        help="statistic over the batches (best is the least disturbed by other load)",
    )
    ap.add_argument("--json", help="write the figures to this file")
    args = ap.parse_args(argv)

    import mujoco
    import pinocchio as pin

    from lwrsim.interop.pinocchio import TOOL_FRAME, to_pinocchio
    from lwrsim.plants.mjcf import load_model

    mach = print_machine()
    robot = lwrsim.Robot.load()
    n = robot.dof
    pm = to_pinocchio(robot)
    pd = pm.createData()
    tool = pm.getFrameId(TOOL_FRAME)
    mm = load_model(robot, friction=False)
    md = mujoco.MjData(mm)
    print(f"Robot: {robot.name}, {n} joints")

    err = check_agreement(robot, pm, mm)
    print(
        "Agreement (max |difference|, frictionless lwrsim vs Pinocchio / MuJoCo): "
        + ", ".join(f"{k} {a:.1e}" + (f" / {b:.1e}" if b is not None else "") for k, (a, b) in err.items())
    )

    q, qd, qdd, tau = (np.ascontiguousarray(x[0]) for x in states(robot, 1))
    r0 = frictionless(robot)
    mass = np.zeros((n, n))
    rne = np.zeros(n)
    LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def mj_set(acc=True):
        md.qpos[:] = q
        md.qvel[:] = qd
        if acc:
            md.qacc[:] = qdd

    def mj_idm():
        mj_set()
        mujoco.mj_kinematics(mm, md)
        mujoco.mj_comPos(mm, md)
        mujoco.mj_comVel(mm, md)
        mujoco.mj_rne(mm, md, 1, rne)
        return rne

    def mj_inertia():
        md.qpos[:] = q
        mujoco.mj_kinematics(mm, md)
        mujoco.mj_comPos(mm, md)
        mujoco.mj_crb(mm, md)
        return full_inertia(mm, md, mass)

    def mj_forward():
        mj_set(acc=False)
        md.ctrl[:] = tau
        mujoco.mj_forward(mm, md)
        return md.qacc

    def mj_dgm():
        md.qpos[:] = q
        mujoco.mj_kinematics(mm, md)
        return md.site_xpos

    jacp, jacr = np.zeros((3, mm.nv)), np.zeros((3, mm.nv))

    def mj_jacobian():
        md.qpos[:] = q
        mujoco.mj_kinematics(mm, md)
        mujoco.mj_comPos(mm, md)
        mujoco.mj_jacSite(mm, md, jacp, jacr, 0)
        return jacp

    def pin_dgm():
        pin.forwardKinematics(pm, pd, q)
        return pin.updateFramePlacement(pm, pd, tool)

    calls = {
        "idm": (
            lambda: robot.idm(q, qd, qdd),
            lambda: pin.rnea(pm, pd, q, qd, qdd),
            mj_idm,
            "rnea",
            "kinematics+comPos+comVel+mj_rne",
        ),
        "inertia": (
            lambda: robot.inertia(q),
            lambda: pin.crba(pm, pd, q),
            mj_inertia,
            "crba",
            "kinematics+comPos+mj_crb+mj_fullM",
        ),
        "forward": (
            lambda: robot.forward(q, qd, tau),
            lambda: pin.aba(pm, pd, q, qd, tau),
            mj_forward,
            "aba",
            "mj_forward",
        ),
        "regressor": (
            lambda: robot.regressor(q, qd, qdd),
            lambda: pin.computeJointTorqueRegressor(pm, pd, q, qd, qdd),
            None,
            "computeJointTorqueRegressor",
            "",
        ),
        "dgm": (
            lambda: robot.dgm(q),
            pin_dgm,
            mj_dgm,
            "forwardKinematics+updateFramePlacement",
            "mj_kinematics",
        ),
        "jacobian": (
            lambda: robot.jacobian(q),
            lambda: pin.computeFrameJacobian(pm, pd, q, tool, LWA),
            mj_jacobian,
            "computeFrameJacobian",
            "kinematics+comPos+mj_jacSite",
        ),
    }

    if not args.no_rust:
        print("Running the criterion bench (cargo bench -p lwrsim-core --bench dynamics) ...", flush=True)
        if not run_criterion("dynamics"):
            print("criterion run failed; Rust column from earlier results if any")
    rust = criterion_estimates("kuka_lwr4")
    native = {} if args.no_native else mujoco_native(robot, q, qd, qdd, tau)

    fns = {}
    for name, (ours, peer_pin, peer_mj, _, _) in calls.items():
        fns[(name, "python")] = ours
        fns[(name, "pinocchio")] = peer_pin
        if peer_mj:
            fns[(name, "mujoco")] = peer_mj
    fns[("idm (friction zero)", "python")] = lambda: r0.idm(q, qd, qdd)
    timed = interleaved_us(fns, args.repeat)
    results = {}
    for name in list(calls) + ["idm (friction zero)"]:
        results[name] = {
            "rust": rust.get(name),
            "mujoco_c": native.get(name),
            **{k: timed.get((name, k)) for k in ("python", "pinocchio", "mujoco")},
        }
    # The floor of any call from Python: a method that does nothing but return.
    floor = per_call_us(lambda: robot.dof, args.repeat)

    def us(r):
        return None if r is None else r[args.stat]

    def ratio(a, b):
        return None if a is None or b is None else a / b

    print(
        f"\nµs per call, {args.stat} of {args.repeat} interleaved batches (Rust: criterion's {args.stat} sample); "
        f"Python attribute-access floor {floor[args.stat]:.3f} µs\n"
    )
    rows = []
    for name, r in results.items():
        rows.append(
            [
                name,
                us(r["rust"]),
                us(r["python"]),
                us(r["pinocchio"]),
                us(r["mujoco"]),
                ratio(us(r["pinocchio"]), us(r["python"])),
                ratio(us(r["mujoco"]), us(r["python"])),
                ratio(us(r["python"]), us(r["rust"])),
            ]
        )
    print(
        table(
            [
                "quantity",
                "lwrsim Rust",
                "lwrsim Python",
                "Pinocchio Python",
                "MuJoCo Python",
                "Pinocchio / lwrsim (Py)",
                "MuJoCo / lwrsim (Py)",
                "lwrsim Py / Rust",
            ],
            rows,
        )
    )
    if native:
        print("\nCompiled code only: lwrsim from Rust vs MuJoCo from C (same stage sequences), µs\n")
        print(
            table(
                ["quantity", "lwrsim Rust", "MuJoCo C", "MuJoCo C / lwrsim Rust"],
                [
                    [name, us(r["rust"]), us(r["mujoco_c"]), ratio(us(r["mujoco_c"]), us(r["rust"]))]
                    for name, r in results.items()
                    if r.get("mujoco_c")
                ],
            )
        )
    print(
        "\nPeer calls: "
        + "; ".join(f"{k}: Pinocchio {v[3]}" + (f", MuJoCo {v[4]}" if v[4] else "") for k, v in calls.items())
    )
    targets = [
        ("Rust idm <= 0.5 µs", us(results["idm"]["rust"]), 0.5),
        ("Rust forward <= 1.5 µs", us(results["forward"]["rust"]), 1.5),
    ]
    for k, pname in (("idm", "rnea"), ("inertia", "crba"), ("forward", "aba"), ("regressor", "regressor")):
        targets.append((f"Python {k} <= Pinocchio {pname}", us(results[k]["python"]), us(results[k]["pinocchio"])))
    print("\nTargets:")
    for label, val, lim in targets:
        status = "n/a" if val is None or lim is None else ("met" if val <= lim else "MISSED")
        print(
            f"  {label}: {val if val is None else round(val, 3)} vs {lim if lim is None else round(lim, 3)} µs -> {status}"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": mach, "floor_us": floor, "agreement": err, "per_call_us": results}, f, indent=1)


if __name__ == "__main__":
    main()
