"""Excitation trajectories for identification (Swevers, Ganseman, Tükel,
De Schutter, Van Brussel, "Optimal robot excitation and identification", IEEE
T-RA 1997): per joint a finite Fourier series of period T = 2π/ω_f,

    q_j(t) = q0_j + Σ_l  a_jl / (ω_f l) sin(ω_f l t) - b_jl / (ω_f l) cos(ω_f l t),

periodic (so the data can be averaged over periods and differentiated in the
frequency domain), band-limited (no excitation of the structure's resonances),
and designed: the coefficients minimise the condition number of the base
regressor stacked over one period, within the joint position, velocity and
acceleration limits, starting and ending each period at rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import LwrsimError


class ExcitationError(LwrsimError, ValueError):
    """Options that cannot give an excitation; the message says why."""


@dataclass(frozen=True)
class FourierTrajectory:
    """A periodic joint trajectory: `periods` periods of `period` s."""

    period: float
    a: np.ndarray  # (n, L) velocity amplitudes of the cosines (rad/s)
    b: np.ndarray  # (n, L) velocity amplitudes of the sines (rad/s)
    q0: np.ndarray  # (n,) offsets (rad)
    periods: int = 1

    @property
    def dof(self) -> int:
        return len(self.q0)

    @property
    def duration(self) -> float:
        return self.period * self.periods

    @property
    def core(self):
        """The same trajectory as the core's reference (_core.FourierTrajectory): the
        one place its law is written (crates/lwrsim-core/src/fourier.rs)."""
        from .. import _core

        return _core.FourierTrajectory(
            float(self.period),
            np.asarray(self.a, dtype=float),
            np.asarray(self.b, dtype=float),
            np.asarray(self.q0, dtype=float),
            int(self.periods),
        )

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, q̇, q̈ (len(t) × n) at times t (s), held at the ends."""
        return self.core.sample(np.atleast_1d(np.asarray(t, dtype=float)))

    def evaluate(self, t: float):
        """(q, q̇, q̈) at one time (held at the end of the last period)."""
        return self.core.evaluate(float(t))

    def table(self) -> dict:
        """The scenario's [reference] fields."""
        return {
            "type": "fourier",
            "period": float(self.period),
            "periods": int(self.periods),
            "offset": self.q0.tolist(),
            "a": self.a.tolist(),
            "b": self.b.tolist(),
        }

    @classmethod
    def from_table(cls, ref: dict) -> FourierTrajectory:
        return cls(
            float(ref["period"]),
            np.array(ref["a"], dtype=float),
            np.array(ref["b"], dtype=float),
            np.array(ref["offset"], dtype=float),
            int(ref["periods"]),
        )


def _basis(period: float, harmonics: int, t: np.ndarray):
    """Linear maps from x = [a (n L), b (n L), q0 (n)] to q, q̇, q̈ of one joint at times t."""
    w = 2 * math.pi / period
    lw = w * np.arange(1, harmonics + 1)
    c, s = np.cos(np.outer(t, lw)), np.sin(np.outer(t, lw))
    one = np.ones((len(t), 1))
    pos = np.hstack([s / lw, -c / lw, one])
    vel = np.hstack([c, s, 0 * one])
    acc = np.hstack([-s * lw, c * lw, 0 * one])
    return pos, vel, acc


MAX_HARMONICS = 20
"""The most harmonics per joint `design` takes: each one adds 2 unknowns per joint
to the optimisation, whose gradient is taken by finite differences."""


def design(
    robot,
    period: float = 10.0,
    harmonics: int = 5,
    samples: int = 150,
    speed: float = 0.6,
    acceleration=None,
    margin: float = 0.1,
    side: str = "link",
    seed: int = 0,
    maxiter: int = 60,
) -> tuple[FourierTrajectory, dict]:
    """The Fourier coefficients minimising cond(W_b) over `samples` times of
    one period (W_b the base regressor of `side`), subject to: q within the
    position limits less `margin` of their range at each end, |q̇| <= speed ·
    qd_max, |q̈| <= acceleration (rad/s², per joint or one value; default the
    robot's qdd_max where it has one, else 2 rad/s²), q̇ = q̈ = 0 at t = 0
    (each period starts and ends at rest). SLSQP from a random feasible
    start; the constraints are linear in the coefficients (exact Jacobians),
    the objective's gradient by finite differences.

    Returns the trajectory and a report (condition numbers before and after,
    the limits used, the optimiser's message).
    """
    from scipy.optimize import minimize

    n = robot.dof
    if not (period > 0 and math.isfinite(period)):
        raise ExcitationError(f"period must be a positive number of seconds, got {period!r}")
    if isinstance(harmonics, bool) or not isinstance(harmonics, int) or not 1 <= harmonics <= MAX_HARMONICS:
        raise ExcitationError(
            f"harmonics: expected a whole number from 1 to {MAX_HARMONICS}, got {harmonics!r} "
            f"(the optimisation's size grows with it: {MAX_HARMONICS} harmonics of 7 joints are "
            f"{7 * (2 * MAX_HARMONICS + 1)} unknowns)"
        )
    if samples < 10:
        raise ExcitationError(f"need samples >= 10, got {samples}")
    if not 0 < speed <= 1:
        raise ExcitationError(f"speed is a fraction of the velocity limit in (0, 1], got {speed!r}")
    if not 0 <= margin < 0.5:
        raise ExcitationError(f"margin is a fraction of the position range in [0, 0.5), got {margin!r}")
    if acceleration is None:
        acc_max = np.where(np.isfinite(robot.qdd_max), robot.qdd_max, 2.0)
    else:
        acc_max = np.broadcast_to(np.asarray(acceleration, dtype=float), (n,)).copy()
        if np.any(~np.isfinite(acc_max)) or np.any(acc_max <= 0):
            raise ExcitationError(f"acceleration limits must be positive numbers, got {acceleration!r}")
    span = robot.q_max - robot.q_min
    lo = robot.q_min + margin * span
    hi = robot.q_max - margin * span
    vmax = speed * robot.qd_max
    big_l = harmonics
    t = np.linspace(0.0, period, samples, endpoint=False)
    pos, vel, acc = _basis(period, big_l, t)
    per = 2 * big_l + 1  # unknowns per joint, in _basis order [a_j, b_j, q0_j]

    def unpack(x):
        x = x.reshape(n, per)
        return x[:, :big_l], x[:, big_l : 2 * big_l], x[:, -1]

    bp = robot.base_parameters(side=side)

    def cond(x):
        xr = x.reshape(n, per)
        q, qd, qdd = pos @ xr.T, vel @ xr.T, acc @ xr.T
        w = robot.regressor_batch(q, qd, qdd, side=side)[:, :, bp.columns].reshape(-1, len(bp))
        s = np.linalg.svd(w, compute_uv=False)
        return float(s[0] / s[-1]) if s[-1] > 0 else 1e12

    # Linear constraints, per joint block: G x >= h.
    rows, rhs = [], []

    def block(m, j):
        z = np.zeros((m.shape[0], n * per))
        z[:, j * per : (j + 1) * per] = m
        return z

    for j in range(n):
        rows += [block(pos, j), block(-pos, j), block(-vel, j), block(vel, j), block(-acc, j), block(acc, j)]
        rhs += [
            np.full(samples, lo[j]),
            np.full(samples, -hi[j]),
            np.full(samples, -vmax[j]),
            np.full(samples, -vmax[j]),
            np.full(samples, -acc_max[j]),
            np.full(samples, -acc_max[j]),
        ]
    g_in, h_in = np.vstack(rows), np.concatenate(rhs)
    # At rest at t = 0: q̇(0) = Σ a = 0, q̈(0) = Σ l ω b = 0.
    v0, a0 = _basis(period, big_l, np.array([0.0]))[1:]
    g_eq = np.vstack([block(v0, j) for j in range(n)] + [block(a0, j) for j in range(n)])

    # A feasible start: small random coefficients meeting the rest conditions,
    # scaled into the limits, offsets mid-range.
    rng = np.random.default_rng(seed)
    x0 = rng.normal(size=(n, per))
    x0[:, -1] = 0.0
    x0 = x0.ravel()
    x0 -= np.linalg.pinv(g_eq) @ (g_eq @ x0)  # project onto the rest conditions
    x0 = x0.reshape(n, per)
    mid = 0.5 * (lo + hi)
    for j in range(n):
        q, qd, qdd = pos @ x0[j], vel @ x0[j], acc @ x0[j]
        q = q - q.mean()
        k = 0.5 * min(
            0.5 * (hi[j] - lo[j]) / max(np.abs(q).max(), 1e-12),
            vmax[j] / max(np.abs(qd).max(), 1e-12),
            acc_max[j] / max(np.abs(qdd).max(), 1e-12),
        )
        x0[j, :-1] *= k
        x0[j, -1] = mid[j] - k * (pos[:, :-1] @ x0[j, :-1] / k).mean()
    x0 = x0.ravel()
    c0 = cond(x0)
    res = minimize(
        lambda x: math.log(cond(x)),
        x0,
        method="SLSQP",
        constraints=[
            {"type": "ineq", "fun": lambda x: g_in @ x - h_in, "jac": lambda x: g_in},
            {"type": "eq", "fun": lambda x: g_eq @ x, "jac": lambda x: g_eq},
        ],
        options={"maxiter": maxiter, "ftol": 1e-4},
    )
    x = res.x
    # SLSQP may stop a hair outside a linear constraint: the report must hold exactly.
    if np.min(g_in @ x - h_in) < -1e-6 * max(1.0, np.abs(h_in).max()) or np.abs(g_eq @ x).max() > 1e-6:
        x = x0 if cond(x0) <= cond(x) else x
        if np.min(g_in @ x - h_in) < -1e-6:
            raise ExcitationError(f"the optimiser left the limits ({res.message}); try another seed or fewer harmonics")
    a, b, q0 = unpack(x)
    # The limits hold on the grid; between its points the series may pass them by
    # a little: shrink each joint's oscillation (not its offset) to fit on a grid
    # twenty times finer, within 0.1 % of the limits (what a finer grid could
    # still find between its points is far smaller).
    fine = np.linspace(0.0, period, 20 * samples, endpoint=False)
    fp, fv, fa = _basis(period, big_l, fine)
    for j in range(n):
        xj = np.concatenate([a[j], b[j], [0.0]])
        dq, v, ac = fp @ xj, fv @ xj, fa @ xj
        k = min(
            1.0,
            (hi[j] - q0[j]) / max(dq.max(), 1e-300),
            (q0[j] - lo[j]) / max(-dq.min(), 1e-300),
            vmax[j] / max(np.abs(v).max(), 1e-300),
            acc_max[j] / max(np.abs(ac).max(), 1e-300),
        ) * (1 - 1e-3)
        a[j] *= k
        b[j] *= k
    traj = FourierTrajectory(float(period), a.copy(), b.copy(), q0.copy(), 1)
    x = np.hstack([a, b, q0[:, None]]).ravel()
    q, qd, qdd = traj.sample(t)
    info = {
        "condition_initial": c0,
        "condition": cond(x),
        "side": side,
        "base_parameters": len(bp),
        "period": period,
        "harmonics": harmonics,
        "samples": samples,
        "q_min": lo.tolist(),
        "q_max": hi.tolist(),
        "qd_max": vmax.tolist(),
        "qdd_max": acc_max.tolist(),
        "max_abs_qd": np.abs(qd).max(axis=0).tolist(),
        "max_abs_qdd": np.abs(qdd).max(axis=0).tolist(),
        "optimizer": str(res.message),
        "iterations": int(res.nit),
    }
    return traj, info


def check_excitation_output(periods: Any, ts: Any, period: float) -> None:
    """Refuses, before the design, a number of periods or a sample period that
    would write an empty or unbounded trajectory (ExcitationError naming the option)."""
    from .. import _core

    if isinstance(periods, bool) or not isinstance(periods, int) or periods < 1:
        raise ExcitationError(f"--periods: expected a whole number of periods >= 1, got {periods!r}")
    if isinstance(ts, bool) or not isinstance(ts, (int, float)) or not (math.isfinite(ts) and ts > 0):
        raise ExcitationError(f"--ts: expected a sample period > 0 s, got {ts!r}")
    if ts >= period:
        raise ExcitationError(f"--ts: the sample period {ts:g} s must be shorter than the period {period:g} s")
    try:  # the core's bound on a trajectory's size (t and 3 n columns, bounded like a run's log)
        _core.sample_count(periods * period, ts)
    except _core.LimitError as e:
        raise ExcitationError(f"--periods / --ts: {e}") from None


def write_excitation(
    traj: FourierTrajectory,
    robot,
    info: dict,
    out: str | Path,
    periods: int = 2,
    ts: float = 1e-3,
    plant: str = "analytic",
    force: bool = False,
) -> list[Path]:
    """DIR/excitation.toml (a scenario: the excitation tracked by computed
    torque, to run with `lwrsim run`), DIR/trajectory.csv (t, q, q̇, q̈ at `ts`,
    for a real robot's controller) and, for a robot read from a file, its copy
    (robot.toml or robot.urdf, which the scenario names). The directory is
    written whole or not at all (lwrsim.output.writer); a previous output there is
    replaced only with force."""
    import shutil

    import tomli_w

    from ..output.writer import output_directory

    check_excitation_output(periods, ts, traj.period)
    out = Path(out)
    traj = FourierTrajectory(traj.period, traj.a, traj.b, traj.q0, int(periods))
    source = Path(robot.source) if robot.source and not _builtin(robot) else None
    if source is not None and not source.is_file():
        source = None
    # A robot read from a file goes with the scenario (robot.toml, robot.urdf), named relative to it.
    robot_name = f"robot{source.suffix.lower() or '.toml'}" if source is not None else robot.name
    doc: dict[str, Any] = {
        "name": "excitation",
        "description": (
            f"Optimised Fourier excitation ({info['harmonics']} harmonics, period {traj.period:g} s, "
            f"{periods} periods; cond(W_b) {info['condition']:.3g}) tracked by computed torque"
        ),
        "robot": {"name": robot_name},
        "plant": {"type": plant},
        "timing": {"ts": ts, "settle": 0.5},
        "reference": traj.table(),
        "controller": {"type": "computed_torque", "omega": 2 * math.pi * 10, "zeta": 1.0, "friction": "desired"},
    }
    if plant == "mujoco":  # the stiff friction constraint of the built-in scenarios (docs/mujoco.md)
        doc["plant"].update({"friction_solref": [max(0.002, 2 * ts), 1.0], "friction_solimp": [0.99, 0.999, 0.001]})
    t = np.arange(int(round(traj.duration / ts)) + 1) * ts
    q, qd, qdd = traj.sample(t)
    names = robot.joint_names
    header = ",".join(["t"] + [f"q_{j}" for j in names] + [f"qd_{j}" for j in names] + [f"qdd_{j}" for j in names])
    with output_directory(out, "excitation", force) as tmp:
        if source is not None:
            shutil.copyfile(source, tmp / robot_name)
        (tmp / "excitation.toml").write_text(
            "# Written by lwrsim excite: run it with `lwrsim run excitation.toml`.\n" + tomli_w.dumps(doc)
        )
        np.savetxt(
            tmp / "trajectory.csv",
            np.hstack([t[:, None], q, qd, qdd]),
            delimiter=",",
            header=header,
            comments="",
            fmt="%.9g",
        )
    return [out / "excitation.toml", out / "trajectory.csv"]


def _builtin(robot) -> bool:
    from ..model.robot import builtin_robots

    return robot.name in builtin_robots() and Path(robot.source).parent.name == "robots"


def check_reference(sec, robot) -> np.ndarray:
    """Checks a scenario's `[reference] type = "fourier"` table (fields type,
    period, periods, offset, a, b) into `sec.out`; returns configurations along
    it (for the scenario's stability checks). Raises the scenario's error,
    naming the field."""
    n = robot.dof
    period = sec.number("period", minimum=0.0, strict=True)
    periods = sec.integer(
        "periods", default=1, minimum=1, maximum=100_000
    )  # the run length is bounded by the sample limit too
    offset = sec.per_joint("offset", n, unit="rad")
    coef = {}
    for key in ("a", "b"):
        rows = sec.table.get(key)
        if not isinstance(rows, list) or len(rows) != n:
            raise sec.error(key, f"expected {n} lists (one per joint) of Fourier coefficients (rad/s)")
        width = len(rows[0]) if isinstance(rows[0], list) else -1
        for j, r in enumerate(rows):
            if (
                not isinstance(r, list)
                or len(r) != width
                or width < 1
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in r)
            ):
                raise sec.error(
                    key, f"joint {j + 1}: expected {max(width, 1)} finite numbers like the first joint's, got {r!r}"
                )
        coef[key] = np.array(rows, dtype=float)
        sec.out[key] = coef[key].tolist()
    if coef["a"].shape != coef["b"].shape:
        raise sec.error("b", f"must have the shape of a ({coef['a'].shape}), got {coef['b'].shape}")
    traj = FourierTrajectory(period, coef["a"], coef["b"], np.asarray(offset, dtype=float), periods)
    t = np.linspace(0.0, period, 400, endpoint=False)
    q, qd, _ = traj.sample(t)
    for label, x, lo, hi in (
        ("position", q, robot.q_min, robot.q_max),
        ("velocity", np.abs(qd), -np.inf, robot.qd_max),
    ):
        bad = np.argwhere((x < lo) | (x > hi))
        if len(bad):
            k, j = bad[0]
            raise sec.error(
                "a",
                f"the trajectory leaves joint {j + 1} ({robot.joint_names[j]})'s {label} limits at "
                f"t = {t[k]:.3f} s ({x[k, j]:.4g})",
            )
    return q[::40]
