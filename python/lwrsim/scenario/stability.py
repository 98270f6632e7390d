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


def pid_spectral_radius(
    kp: float, ki: float, kd: float, inertia: float, ts: float, delay: int, hold: float = 0.5
) -> float:
    """Spectral radius of the sampled loop of one joint under the discrete PID of
    docs/model.md §15, the joint an inertia (no friction: the conservative case; the
    core's, lwrsim_core::stability). Below 1 is stable."""
    return _core.pid_spectral_radius(
        float(kp), float(ki), float(kd), float(inertia), float(ts), int(delay), float(hold)
    )


def _check_pid_stability(
    sec: _Section, robot: Robot, points: np.ndarray, ts: float, delay: int, hold: float = 0.5
) -> None:
    """Each joint's loop must be stable over the inertia it sees along the reference
    (the diagonal of A(q) at the reference points, smallest and largest). The rule
    and its message are the core's (lwrsim_core::stability::pid_refusal), which the
    lab page reports too."""
    diag = np.array([np.diag(robot.inertia(p)) for p in points])
    kp, ki, kd = (np.array(sec.out[k], dtype=float) for k in ("kp", "ki", "kd"))
    refusal = _core.pid_refusal(
        list(robot.joint_names), kp, ki, kd, diag.min(axis=0), diag.max(axis=0), float(ts), int(delay), float(hold)
    )
    if refusal is not None:
        raise sec.error("", refusal)


def _check_ctc_stability(
    sec: _Section, kp: np.ndarray, kv: np.ndarray, ts: float, delay: int, hold: float = 0.5
) -> None:
    """Each joint's error loop must be stable (the core's rule and message,
    lwrsim_core::stability::ctc_refusal, which the lab page reports too)."""
    refusal = _core.ctc_refusal(
        np.asarray(kp, dtype=float), np.asarray(kv, dtype=float), float(ts), int(delay), float(hold)
    )
    if refusal is not None:
        raise sec.error("omega" if sec.has("omega") or not sec.has("kp") else "kp", refusal)
