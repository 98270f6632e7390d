"""The gain checks: each joint's sampled loop must be stable (docs/model.md §17)."""

from __future__ import annotations

import functools
import math

import numpy as np

from ..robot import Robot
from .section import _Section


def hold_gain(plant: str, integrator: str, substeps: int) -> float:
    """How far one period's held acceleration a moves the position, in units of
    ts² a, for the plant's own integration step (the stability checks use it, not
    the ideal hold): 1/2 for the analytic plant, whose steps are midpoint
    drift–kick–drift (exact for a held acceleration, whatever the sub-steps) or
    RK4, and for MuJoCo's RK4; (s + 1) / (2 s) for MuJoCo's semi-implicit Euler
    steps (euler, implicit, implicitfast: s steps per period, the velocity updated
    first, then moving the position)."""
    if plant == "analytic" or integrator == "rk4":
        return 0.5
    return (substeps + 1) / (2 * substeps)


@functools.lru_cache(maxsize=4096)  # a pure function of numbers; a run asks it once per joint
def ctc_spectral_radius(kp: float, kv: float, ts: float, delay: int, hold: float = 0.5) -> float:
    """Spectral radius of the sampled error loop of one joint under computed torque
    with a perfect model: a double integrator driven through a zero-order hold by
    w = -kp e - kv ė, delayed by `delay` periods, the position advanced by
    hold · ts² per unit acceleration (hold_gain). Below 1 means stable."""
    # State: e, ė, then the `delay` commands waiting in the delay line.
    a = np.array([[1.0, ts], [0.0, 1.0]])
    b = np.array([ts * ts * hold, ts])
    k = np.array([kp, kv])
    size = 2 + delay
    m = np.zeros((size, size))
    m[:2, :2] = a
    if delay == 0:
        m[:2, :2] -= np.outer(b, k)
    else:
        m[:2, 2 + delay - 1] = b          # the oldest command acts now
        m[2, :2] = -k                      # the newest command enters the line
        for i in range(1, delay):
            m[2 + i, 2 + i - 1] = 1.0
    if not np.all(np.isfinite(m)):  # gains so large they overflow: unstable
        return math.inf
    return float(max(abs(np.linalg.eigvals(m))))


@functools.lru_cache(maxsize=4096)
def pid_spectral_radius(kp: float, ki: float, kd: float, inertia: float, ts: float, delay: int,
                        hold: float = 0.5) -> float:
    """Spectral radius of the sampled loop of one joint under the discrete PID of
    docs/model.md §15 (checked as in §17), the joint seen as an inertia driven through a zero-order hold and a
    `delay`-period delay (no friction: the conservative case). Below 1 is stable."""
    a = np.array([[1.0, ts], [0.0, 1.0]])
    b = np.array([ts * ts * hold, ts]) / inertia
    # State: q, q̇, I_{k-1}, delay line. Reference 0: e = -q, I_k = I_{k-1} - Ts q,
    # u = Kp e + Ki I_k - Kd q̇ = -(Kp + Ki Ts) q - Kd q̇ + Ki I_{k-1}.
    # Without integral action the integrator state is decoupled (an eigenvalue 1
    # that the loop never sees): leave it out.
    k = np.array([-(kp + ki * ts), -kd, ki])
    s = 3 if ki > 0 else 2
    size = s + delay
    m = np.zeros((size, size))
    m[:2, :2] = a
    if s == 3:
        m[2, 0], m[2, 2] = -ts, 1.0
    if delay == 0:
        m[:2, :s] += np.outer(b, k[:s])
    else:
        m[:2, s + delay - 1] = b
        m[s, :s] = k[:s]
        for i in range(1, delay):
            m[s + i, s + i - 1] = 1.0
    if not np.all(np.isfinite(m)):  # gains so large they overflow: unstable
        return math.inf
    return float(max(abs(np.linalg.eigvals(m))))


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
