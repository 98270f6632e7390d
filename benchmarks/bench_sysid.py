"""lwrsim's identification beside MuJoCo's `mujoco.sysid` on the real LWR4+
(tests/data, link-side torques), on the same training equations and the same
held-out ones: lwrsim's slow→fast validations (`validation.ratio_split`: per
joint, trained below half its largest |q̇| (or |q̈|), tested above three
quarters of it, so every tested value is at least 1.5 times every trained one).
Per split and per tool: held-out RMS per joint of measured minus predicted
link-side torque (N·m), the worst joint, Σ RMS², wall and CPU time, and what
was identified.

    python benchmarks/bench_sysid.py                      # both splits, sysid at most 30 iterations
    python benchmarks/bench_sysid.py --max-iters 5        # a quicker look
    python benchmarks/bench_sysid.py --lwrsim-only        # lwrsim's side alone (no sysid needed)

sysid's side: the model is the MJCF lwrsim writes (`plants/mjcf.py` `to_mjcf`)
of the a-priori robot `kuka_lwr4` with the drive inertias and motor friction
set to 0 (the link-side sensors do not see them). Its parameters are sysid's own:
per link the log-Cholesky pseudo-inertia (`body_inertia_param(...,
InertiaType.Pseudo)`, 10 numbers, physically consistent by construction, its
default box bounds: mass 0.1-10x, stretches 0.5-2x, shears and centre of mass
±0.5), per joint `damping` and `frictionloss` (through sysid Parameters whose
modifiers edit the MjSpec), and a per-joint torque offset (a Parameter with no
modifier, added to the prediction: the sensors' offsets). Its optimiser is
sysid's `optimize` (MuJoCo's bounded Gauss-Newton / Levenberg-Marquardt with
finite differences). Its residual is not a rollout: sysid's rollout residual,
driven open loop by the recorded torques, diverges within 50 ms on this arm
(the wrist link's inertia is about 1e-4 kg·m²: a torque error of 0.1 N·m
accelerates it at 1000 rad/s²). The residual is the inverse dynamics instead,
on the recorded q, q̇, q̈: `mj_inverse` of the compiled model (frictionloss
disabled as a constraint) plus frictionloss · sign(q̇) plus the offset, minus
the measured torque, each joint's residual divided by the norm of its measured
torque over √2 (sysid's `normalize_residual`), on the training equations only.
At the a-priori parameters this prediction equals lwrsim's link-side IDM to
1e-9 N·m (checked first).

Needs mujoco >= 4.1 with its sysid extras (colorama, absl-py, tabulate: the
`bench` extra of pyproject.toml). Single-threaded BLAS.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402
from common import ROOT, print_machine  # noqa: E402

import lwrsim  # noqa: E402
from lwrsim import PARAM_NAMES, PARAMS_PER_JOINT  # noqa: E402
from lwrsim.identification import (  # noqa: E402
    Measurements,
    identify,
    validation,  # noqa: E402
)

DATA = ROOT / "tests" / "data" / "lwr4plus_hw_measurements_1.npz"
SPLITS = {"slow_fast": ("slow→1.5× |q̇|", "qd"), "slow_fast_acceleration": ("slow→1.5× |q̈|", "qdd")}
_P = {k: i for i, k in enumerate(PARAM_NAMES)}


class SysidUnavailable(RuntimeError):
    """mujoco.sysid (or one of its dependencies) cannot be imported."""


def import_sysid():
    """mujoco and mujoco.sysid, or SysidUnavailable saying what is missing."""
    try:
        import mujoco
    except ImportError as e:
        raise SysidUnavailable(f"mujoco is not installed ({e}): pip install '.[bench]'") from None
    if not hasattr(mujoco, "MjSpec"):
        raise SysidUnavailable(f"mujoco {mujoco.__version__} has no MjSpec; sysid needs mujoco >= 4.1")
    missing = []
    for mod in ("colorama", "absl", "tabulate", "yaml"):
        try:
            __import__(mod)
        except ImportError:
            missing.append({"absl": "absl-py", "yaml": "pyyaml"}.get(mod, mod))
    if missing:
        raise SysidUnavailable(f"mujoco.sysid needs {', '.join(missing)}, not installed: pip install '.[bench]'")
    try:
        from mujoco import sysid

        sysid.optimize  # noqa: B018  (the package swallows a failed import of its parts)
    except (ImportError, AttributeError) as e:
        raise SysidUnavailable(
            f"mujoco {mujoco.__version__} has no usable mujoco.sysid ({e}); need mujoco >= 4.1"
        ) from None
    return mujoco, sysid


def link_side_robot(robot):
    """The robot without what link-side torque sensors cannot see (drive
    inertias, motor friction): its MJCF's inverse dynamics is the link side's."""
    chi = robot.parameters().reshape(robot.dof, PARAMS_PER_JOINT).copy()
    chi[:, [_P["Ia"], _P["Fvm"], _P["Fcm"]]] = 0.0
    return robot.with_parameters(chi.ravel())


def link_side_spec(mujoco, robot):
    """The MjSpec of the MJCF lwrsim writes for the link-side robot."""
    from lwrsim.plants.mjcf import to_mjcf

    return mujoco.MjSpec.from_string(to_mjcf(link_side_robot(robot)))


def rms(e: np.ndarray, mask: np.ndarray) -> np.ndarray:
    return np.array([np.sqrt(np.mean(e[mask[:, j], j] ** 2)) for j in range(e.shape[1])])


# --- lwrsim -------------------------------------------------------------------------
def run_lwrsim(robot, data, train):
    """lwrsim's default fit (the command's: the a-priori robot as a prior,
    correlation-aware weights) on the training equations."""
    w = robot.regressor_batch(data.q, data.qd, data.qdd, side="link")
    t0, c0 = time.perf_counter(), time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        ident = identify(robot, data.q, data.qd, data.qdd, data.tau, train=train, _regressor=w, **validation.DEFAULT)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    p = ident.chi.reshape(robot.dof, PARAMS_PER_JOINT)
    return {
        "pred": ident.fitted,
        "wall": wall,
        "cpu": cpu,
        "iterations": 2,
        "mass": p[:, _P["M"]],
        "Fv": p[:, _P["Fvl"]],
        "Fc": p[:, _P["Fcl"]],
        "off": p[:, _P["offl"]],
        "status": ident.solver["status"],
    }


# --- mujoco.sysid -------------------------------------------------------------------
class InverseResidual:
    """sysid's residual protocol, `fn(x, params) -> (residuals, preds, records)`,
    x one parameter vector or one per column (finite differences), with the
    inverse dynamics on the recorded states instead of a rollout."""

    def __init__(self, mujoco, sysid, spec, data, train, names):
        self.mujoco, self.sysid, self.spec, self.names = mujoco, sysid, spec, names
        rows = train.any(axis=1)  # samples with at least one training equation
        self.q, self.qd, self.qdd = data.q[rows], data.qd[rows], data.qdd[rows]
        self.tau, self.mask = data.tau[rows], train[rows]
        # sysid's normalize_residual: each sensor by its measured norm / √2.
        self.scale = np.array([np.linalg.norm(self.tau[self.mask[:, j], j]) for j in range(len(names))]) / np.sqrt(2)
        self.evaluations = 0

    def model(self, params):
        m = self.sysid.apply_param_modifiers(params, self.spec)
        m.opt.disableflags |= self.mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS  # Coulomb added below, as in the IDM
        return m

    def predict(self, params, q, qd, qdd) -> np.ndarray:
        mujoco = self.mujoco
        m = self.model(params)
        d = mujoco.MjData(m)
        out = np.empty_like(q)
        for k in range(len(q)):
            d.qpos[:], d.qvel[:], d.qacc[:] = q[k], qd[k], qdd[k]
            mujoco.mj_inverse(m, d)
            out[k] = d.qfrc_inverse
        return out + m.dof_frictionloss * np.sign(qd) + params["offset"].value[None, :]

    def __call__(self, x, params):
        cols = x.reshape(-1, 1) if x.ndim == 1 else x
        res = []
        for i in range(cols.shape[1]):
            params.update_from_vector(cols[:, i])
            e = (self.predict(params, self.q, self.qd, self.qdd) - self.tau) / self.scale
            res.append(e.T[self.mask.T])  # training equations, joint by joint
            self.evaluations += 1
        r = np.stack(res, axis=1)
        return [r.ravel() if x.ndim == 1 else r], None, None


def sysid_parameters(mujoco, sysid, robot, spec):
    """sysid Parameters: per link the pseudo-inertia (sysid's log-Cholesky
    parameterisation, its default bounds), per joint damping, frictionloss
    and a torque offset."""
    model = spec.compile()
    params = sysid.ParameterDict()
    for j in range(robot.dof):
        params.add(sysid.body_inertia_param(spec, model, f"link{j + 1}", inertia_type=sysid.InertiaType.Pseudo))
    p = robot.parameters().reshape(robot.dof, PARAMS_PER_JOINT)
    names = robot.joint_names

    def joint_setter(attr):
        def modify(spec, param):
            for name, v in zip(names, param.value):
                if attr == "damping":  # MuJoCo 4: damping is [linear, higher-order terms]
                    spec.joint(name).damping[0] = float(v)
                else:
                    setattr(spec.joint(name), attr, float(v))

        return modify

    params.add(
        sysid.Parameter(
            "damping", p[:, _P["Fvl"]], np.zeros(robot.dof), np.full(robot.dof, 5.0), modifier=joint_setter("damping")
        )
    )
    params.add(
        sysid.Parameter(
            "frictionloss",
            p[:, _P["Fcl"]],
            np.zeros(robot.dof),
            np.full(robot.dof, 5.0),
            modifier=joint_setter("frictionloss"),
        )
    )
    params.add(sysid.Parameter("offset", p[:, _P["offl"]], np.full(robot.dof, -5.0), np.full(robot.dof, 5.0)))
    return params


def check_sysid_model(mujoco, sysid, robot, data) -> None:
    """At the a-priori parameters, the sysid-side prediction is lwrsim's link-side IDM."""
    spec = link_side_spec(mujoco, robot)
    params = sysid_parameters(mujoco, sysid, robot, spec)
    fn = InverseResidual(mujoco, sysid, spec, data, np.ones_like(data.tau, dtype=bool), robot.joint_names)
    k = slice(0, len(data), 25)
    err = np.abs(
        fn.predict(params, data.q[k], data.qd[k], data.qdd[k])
        - robot.idm_batch(data.q[k], data.qd[k], data.qdd[k], side="link")
    ).max()
    if not err < 1e-9:
        raise SystemExit(f"the sysid model does not reproduce lwrsim's link-side IDM (max error {err:.3g} N·m)")


def run_sysid(mujoco, sysid, robot, data, train, max_iters: int):
    spec = link_side_spec(mujoco, robot)
    params = sysid_parameters(mujoco, sysid, robot, spec)
    fn = InverseResidual(mujoco, sysid, spec, data, train, robot.joint_names)
    t0, c0 = time.perf_counter(), time.process_time()
    opt, result = sysid.optimize(params, fn, optimizer="mujoco", verbose=False, max_iters=max_iters)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    pred = fn.predict(opt, data.q, data.qd, data.qdd)
    m = fn.model(opt)
    return {
        "pred": pred,
        "wall": wall,
        "cpu": cpu,
        "evaluations": fn.evaluations,
        "mass": m.body_mass[1:].copy(),
        "Fv": m.dof_damping.copy(),
        "Fc": m.dof_frictionloss.copy(),
        "off": opt["offset"].value.copy(),
        "size": params.size,
    }


# --- report -------------------------------------------------------------------------
def row(label, v, fit):
    return (
        f"| {label} | " + " | ".join(f"{x:.3f}" for x in v) + f" | {v.max():.3f} | {np.sum(v**2):.3f} "
        f"| {np.sum(fit**2):.3f} |"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--max-iters", type=int, default=30, help="sysid's iteration limit per split (default 30)")
    ap.add_argument("--splits", nargs="+", choices=list(SPLITS), default=list(SPLITS))
    ap.add_argument("--lwrsim-only", action="store_true", help="lwrsim's side only (mujoco.sysid not needed)")
    args = ap.parse_args(argv)
    if args.max_iters < 1:
        ap.error("--max-iters must be at least 1")
    mujoco = sysid = None
    if not args.lwrsim_only:
        try:
            mujoco, sysid = import_sysid()
        except SysidUnavailable as e:
            print(f"bench_sysid: {e} (or run with --lwrsim-only)", file=sys.stderr)
            return 2

    robot = lwrsim.Robot.load()
    data = Measurements.load(DATA).select(start=500, step=2)
    if sysid is not None:
        check_sysid_model(mujoco, sysid, robot, data)
    apriori = data.tau - robot.idm_batch(data.q, data.qd, data.qdd, side="link")
    joints = robot.joint_names
    print_machine()
    print(
        f"{data.source}: {len(data)} samples x {robot.dof} joints, link side; sysid at most {args.max_iters} iterations"
    )
    for name in args.splits:
        title, key = SPLITS[name]
        train, test = validation.ratio_split(getattr(data, key))
        results = {"lwrsim (default: prior, correlated weights)": run_lwrsim(robot, data, train)}
        if sysid is not None:
            results["mujoco.sysid (pseudo-inertia, inverse-dynamics residual)"] = run_sysid(
                mujoco, sysid, robot, data, train, args.max_iters
            )
        print(f"\n{title}: {int(train.sum())} training and {int(test.sum())} held-out equations\n")
        print("| model | " + " | ".join(joints) + " | worst | Σ RMS² | Σ RMS² on the training equations |")
        print("|---|" + "---|" * (len(joints) + 3))
        print(row("a priori", rms(apriori, test), rms(apriori, train)))
        for label, r in results.items():
            e = data.tau - r["pred"]
            print(row(label, rms(e, test), rms(e, train)))
        print("\n| model | wall (s) | CPU (s) | work |")
        print("|---|---|---|---|")
        for label, r in results.items():
            work = (
                f"{r['iterations']} SDP solves ({r['status']})"
                if "status" in r
                else f"{r['evaluations']} residual evaluations ({r['size']} parameters)"
            )
            print(f"| {label} | {r['wall']:.1f} | {r['cpu']:.1f} | {work} |")
        print("\n| model | " + " | ".join(f"{q} {j}" for q in ("M", "Fv", "Fc") for j in ("A1", "A4", "A7")) + " |")
        print("|---|" + "---|" * 9)
        p0 = robot.parameters().reshape(robot.dof, PARAMS_PER_JOINT)
        base = {"mass": p0[:, _P["M"]], "Fv": p0[:, _P["Fvl"]], "Fc": p0[:, _P["Fcl"]]}
        for label, r in {"a priori": base, **results}.items():
            print(
                f"| {label} | " + " | ".join(f"{r[k][j]:.3g}" for k in ("mass", "Fv", "Fc") for j in (0, 3, 6)) + " |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
