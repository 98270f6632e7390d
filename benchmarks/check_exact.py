"""Quick exactness check to run after any change for speed in the core: idm,
inertia, forward and regressor against Pinocchio on random states, to 1e-12
(relative to the size of the quantity), on the default robot, the CAD robot and
a general arm (arbitrary α, d, r, θ offsets, prismatic joints, base and tool
transforms) that exercises the paths the LWR's right angles skip.

    python benchmarks/check_exact.py [--states 200]

The full tests live in tests/; this is the fast loop while optimising.
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import tomllib

import lwrsim
from lwrsim.interop.pinocchio import TOOL_FRAME, to_pinocchio

TOL = 1e-12
FRICTION = ("Fvm", "Fcm", "Fvl", "Fcl", "offm", "offl")


def general_robot(rng) -> lwrsim.Robot:
    path = Path(lwrsim.__file__).parent / "data" / "robots" / "kuka_lwr4.toml"
    doc = tomllib.loads(path.read_text())
    doc = copy.deepcopy(doc)
    doc["name"] = "general"
    doc["base"] = {"translation": [0.1, -0.2, 0.3], "bryant_deg": [10.0, -20.0, 30.0]}
    doc["tool"] = {"translation": [0.02, 0.03, 0.1], "bryant_deg": [-5.0, 15.0, 40.0]}
    for j, jd in enumerate(doc["joints"]):
        prismatic = j in (2, 5)
        jd["mdh"] = {
            "sigma": 1 if prismatic else 0,
            "alpha": float(rng.uniform(-np.pi, np.pi)),
            "d": float(rng.uniform(-0.2, 0.2)),
            "theta_offset": float(rng.uniform(-np.pi, np.pi)),
            "r": float(rng.uniform(-0.2, 0.2)),
        }
        if prismatic:
            jd["limits"] = {"q_min": -0.3, "q_max": 0.3, "qd_max": 1.0, "tau_max": 500.0}
    return lwrsim.Robot.from_dict(doc)


def frictionless(robot):
    chi = robot.parameters().reshape(robot.dof, 17).copy()
    for name in FRICTION:
        chi[:, lwrsim.PARAM_NAMES.index(name)] = 0.0
    return robot.with_parameters(chi.ravel())


def rel(a, b) -> float:
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def check(robot, states: int, rng) -> dict:
    n = robot.dof
    r0 = frictionless(robot)
    pm = to_pinocchio(robot)
    pd = pm.createData()
    tool = pm.getFrameId(TOOL_FRAME)
    chi = robot.parameters().reshape(n, 17)
    err = dict.fromkeys(
        (
            "idm",
            "idm_friction",
            "idm_wrench",
            "inertia",
            "forward",
            "forward_friction",
            "regressor",
            "regressor_pin",
            "dgm",
            "jacobian",
        ),
        0.0,
    )
    q_all = robot.random_configurations(states, rng)
    for q in q_all:
        qd = rng.uniform(-2, 2, n)
        qdd = rng.uniform(-5, 5, n)
        tau = rng.uniform(-30, 30, n)
        t_pin = pin.rnea(pm, pd, q, qd, qdd)
        err["idm"] = max(err["idm"], rel(r0.idm(q, qd, qdd), t_pin))
        # Friction and offsets by the formula of docs/model.md §7 on top of Pinocchio's rigid body.
        c = {k: chi[:, lwrsim.PARAM_NAMES.index(k)] for k in FRICTION}
        fr = (c["Fvl"] + c["Fvm"]) * qd + (c["Fcl"] + c["Fcm"]) * np.sign(qd) + c["offm"]
        err["idm_friction"] = max(err["idm_friction"], rel(robot.idm(q, qd, qdd), t_pin + fr))
        # A tool wrench adds Jᵀ w (the arm pushes on the environment with w).
        w = rng.uniform(-20, 20, 6)
        j = robot.jacobian(q)
        err["idm_wrench"] = max(err["idm_wrench"], rel(r0.idm(q, qd, qdd, wrench=w), t_pin + j.T @ w))
        a_pin = pin.crba(pm, pd, q)
        a_pin = np.triu(a_pin) + np.triu(a_pin, 1).T
        err["inertia"] = max(err["inertia"], rel(robot.inertia(q), a_pin))
        err["forward"] = max(err["forward"], rel(r0.forward(q, qd, tau), pin.aba(pm, pd, q, qd, tau)))
        h_fr = (c["Fvl"] + c["Fvm"]) * qd + (c["Fcl"] + c["Fcm"]) * np.sign(qd) + c["offm"]
        err["forward_friction"] = max(
            err["forward_friction"], rel(robot.forward(q, qd, tau), pin.aba(pm, pd, q, qd, tau - h_fr))
        )
        wr = robot.regressor(q, qd, qdd)
        err["regressor"] = max(err["regressor"], rel(wr @ robot.parameters(), t_pin + fr))
        pw = pin.computeJointTorqueRegressor(pm, pd, q, qd, qdd)
        # Pinocchio's columns are linear in the same parameters (inertia about the
        # joint frame's origin), in the order m, mc, Ixx Ixy Iyy Ixz Iyz Izz:
        # compare column by column.
        w3 = wr.reshape(n, n, 17)
        pw3 = pw.reshape(n, n, 10)[:, :, [4, 5, 7, 6, 8, 9, 1, 2, 3, 0]]
        err["regressor_pin"] = max(err["regressor_pin"], rel(w3[:, :, 4:14], pw3))
        pin.framesForwardKinematics(pm, pd, q)
        err["dgm"] = max(err["dgm"], rel(robot.dgm(q), pd.oMf[tool].homogeneous))
        jp = pin.computeFrameJacobian(pm, pd, q, tool, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        err["jacobian"] = max(err["jacobian"], rel(j, jp))
    return err


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--states", type=int, default=200)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(3)
    ok = True
    for robot in (lwrsim.Robot.load(), lwrsim.Robot.load("kuka_lwr4_cad"), general_robot(rng)):
        err = check(robot, args.states, rng)
        bad = [k for k, v in err.items() if not v <= TOL]
        ok &= not bad
        print(
            f"{robot.name:12s} "
            + " ".join(f"{k} {v:.1e}" for k, v in err.items())
            + ("  FAIL: " + ", ".join(bad) if bad else "  ok")
        )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
