"""The gain checks: each joint's sampled loop must be stable (docs/model.md §17)."""

from __future__ import annotations

import numpy as np

from .. import _core
from ..model.robot import Robot
from .section import _Section


def hold_gain(plant: str, integrator: str, substeps: int) -> float:
    """How far one period's held acceleration a moves the position, in units of
    ts² a, for the plant's own integration step (the stability checks use it, not
    the ideal hold): 1/2 for the analytic plant, whose steps are midpoint
    drift–kick–drift (exact for a held acceleration, whatever the sub-steps) or
    RK4, and for MuJoCo's RK4; (s + 1) / (2 s) for MuJoCo's semi-implicit Euler
    steps (euler, implicit, implicitfast). The core's rule
    (lwrsim_core::stability)."""
    return _core.hold_gain(plant, integrator, int(substeps))


def ctc_spectral_radius(kp: float, kv: float, ts: float, delay: int, hold: float = 0.5) -> float:
    """Spectral radius of the sampled error loop of one joint under computed torque
    with a perfect model (the core's, lwrsim_core::stability). Below 1 means stable."""
    return _core.ctc_spectral_radius(float(kp), float(kv), float(ts), int(delay), float(hold))


def pid_spectral_radius(kp: float, ki: float, kd: float, inertia: float, ts: float, delay: int,
                        hold: float = 0.5) -> float:
    """Spectral radius of the sampled loop of one joint under the discrete PID of
    docs/model.md §15, the joint an inertia (no friction: the conservative case; the
    core's, lwrsim_core::stability). Below 1 is stable."""
    return _core.pid_spectral_radius(float(kp), float(ki), float(kd), float(inertia), float(ts), int(delay),
                                     float(hold))


def _check_pid_stability(sec: _Section, robot: Robot, points: np.ndarray, ts: float, delay: int,
                         hold: float = 0.5) -> None:
    """Each joint's loop must be stable over the inertia it sees along the reference
    (the diagonal of A(q) at the reference points, smallest and largest)."""
    diag = np.array([np.diag(robot.inertia(p)) for p in points])
    kp, ki, kd = (np.array(sec.out[k]) for k in ("kp", "ki", "kd"))
    for j in range(robot.dof):
        for inertia in (diag[:, j].min(), diag[:, j].max()):
            rho = pid_spectral_radius(kp[j], ki[j], kd[j], inertia, ts, delay, hold)
            if rho >= 1.0:
                raise sec.error(
                    "",
                    f"joint {j + 1} ({robot.joint_names[j]}): gains kp = {kp[j]:.4g}, ki = {ki[j]:.4g}, kd = {kd[j]:.4g} "
                    f"are unstable on an inertia of {inertia:.3g} kg*m^2 at Ts = {ts:g} s with a {delay}-sample delay "
                    f"(sampled loop spectral radius {rho:.3f} >= 1): lower kd or kp, or Ts",
                )


def _check_ctc_stability(sec: _Section, kp: np.ndarray, kv: np.ndarray, ts: float, delay: int,
                         hold: float = 0.5) -> None:
    for j in range(len(kp)):
        rho = ctc_spectral_radius(kp[j], kv[j], ts, delay, hold)
        if rho >= 1.0:
            raise sec.error(
                "omega" if sec.has("omega") or not sec.has("kp") else "kp",
                f"joint {j + 1}: gains Kp = {kp[j]:.4g}, Kv = {kv[j]:.4g} are unstable at Ts = {ts:g} s with a "
                f"{delay}-sample delay and the plant's own integration step (sampled error loop spectral radius "
                f"{rho:.3f} >= 1); lower omega or Ts",
            )
