"""The sampled-loop stability check models the plant's own integration step: gains
just inside its bound run, gains just outside it diverge on the analytic plant
(whose midpoint drift–kick–drift step moves the position by ts²/2 per unit of held
acceleration, whatever the sub-steps)."""

from __future__ import annotations

import numpy as np
import pytest

import lwrsim
from lwrsim import _core
from lwrsim.scenario import ScenarioError, ctc_spectral_radius, hold_gain

TS, DELAY = 1e-3, 1


def omega_bound(hold: float) -> float:
    """The ω at which the sampled computed-torque loop (ζ = 1) reaches the unit circle."""
    lo, hi = 10.0, 2000.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        kp, kv = _core.gains_from_omega(np.array([mid]), np.array([1.0]))
        if ctc_spectral_radius(kp[0], kv[0], TS, DELAY, hold) < 1.0:
            lo = mid
        else:
            hi = mid
    return lo


def test_the_analytic_plant_holds_as_an_exact_integration():
    assert hold_gain("analytic", "time_stepping", 1) == hold_gain("analytic", "time_stepping", 4) == 0.5
    assert hold_gain("mujoco", "implicitfast", 1) == 1.0
    assert hold_gain("mujoco", "implicitfast", 4) == 5 / 8
    assert hold_gain("mujoco", "rk4", 1) == 0.5


def _run(omega: float) -> float:
    """Max |e| of a joint move on the analytic plant with these gains (inf: it
    diverged), the scenario's own check left out to see the far side of the bound."""
    robot = lwrsim.Robot.load().without_friction()  # the check's conservative case
    q0 = np.zeros(7)
    q1 = np.full(7, 0.2)
    traj = _core.JointTrajectory(np.array([q0, q1]), robot.qd_max * 0.5, np.full(7, 2.0), 0.5)
    ctc = _core.ComputedTorque.from_omega(robot, omega)
    plant = _core.AnalyticPlant(robot)
    try:
        # Unclipped: a saturated loop would stay bounded whatever its linear stability.
        log = _core.simulate(traj, ctc, plant, TS, 1.5, delay_samples=DELAY, tau_max=np.full(7, 1e9))
    except _core.SimulationError as e:
        assert "diverged" in str(e) or "not finite" in str(e)
        return np.inf
    return float(np.abs(log["e"]).max())


@pytest.mark.parametrize("side, factor", [("inside", 0.97), ("outside", 1.03)])
def test_gains_just_inside_run_and_just_outside_diverge(side, factor):
    bound = omega_bound(hold_gain("analytic", "time_stepping", 1))
    omega = bound * factor
    err = _run(omega)
    settings = {
        "controller__omega": omega,
        "controller__zeta": 1.0,
        "timing__duration": 1.5,
        "timing__delay_samples": DELAY,
    }
    if side == "inside":
        assert err < 1e-2
        lwrsim.run("joint", plant="analytic", **settings)  # the check lets it through
    else:
        assert err == np.inf
        with pytest.raises(ScenarioError, match="unstable"):
            lwrsim.run("joint", plant="analytic", **settings)
