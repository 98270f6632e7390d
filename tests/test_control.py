"""Controllers through the binding (docs/model.md §15–§16). PID: the response of a unit-inertia
joint to a reference step, with one period of delay, equals the closed form
z_k = Φ^k z_0 of the difference equations written here. Computed torque with a
perfect model: the error follows ë + Kv ė + Kp e = 0."""

import numpy as np
import pytest
from sim_robots import single_joint

import lwrsim
from lwrsim import _core


class Step:
    """q_d = 0 at t = 0, 1 afterwards (q̇_d, q̈_d reported 0): the derivative filter
    sees the jump (a derivative kick) at the second sample."""

    duration = 1.0

    def evaluate(self, t):
        return np.array([0.0 if t == 0.0 else 1.0]), np.zeros(1), np.zeros(1)


def test_pid_step_response_matches_the_closed_form():
    kp, ki, kd, fc, ts = 900.0, 4000.0, 50.0, 30.0, 1e-3
    pid = _core.Pid([kp], [ki], [kd], fc=fc)
    # Unit inertia, no friction, no gravity torque: q̈ = u; RK4 is exact for a held
    # u, so the plant is q+ = q + Ts v + Ts²/2 ua, v+ = v + Ts ua.
    plant = _core.AnalyticPlant(single_joint(inertia=1.0, tau_max=1e9), integrator="rk4")
    out = _core.simulate(Step(), pid, plant, ts, 1.5, delay_samples=1, q0=[0.0], qd0=[0.0])

    # Sample k: e = r - q; I += Ts e; vf = a vf + (1 - a)(r - r_prev)/Ts;
    # u = Kp e + Ki I + Kd (vf - v); applied ua_k = u_{k-1} (ua_0 = u_0).
    # State z_k = [q, v, I_{k-1}, u_{k-1}, vf_{k-1}, r_{k-1}] with r = 1 from k = 1.
    a = np.exp(-2 * np.pi * fc * ts)
    e = np.array([-1.0, 0, 0, 0, 0, 0]), 1.0  # e = -q + 1 (constant part)
    # Rows as (coefficients on z, constant).
    i_row = (ts * e[0] + np.eye(6)[2], ts * e[1])
    vf_row = (a * np.eye(6)[4] - (1 - a) / ts * np.eye(6)[5], (1 - a) / ts)
    u_row = (kp * e[0] + ki * i_row[0] + kd * (vf_row[0] - np.eye(6)[1]), kp * e[1] + ki * i_row[1] + kd * vf_row[1])
    phi = np.zeros((7, 7))  # affine map on [z, 1]
    phi[0, :6], phi[1, :6] = [1, ts, 0, ts**2 / 2, 0, 0], [0, 1, 0, ts, 0, 0]
    phi[2] = np.append(*i_row)
    phi[3] = np.append(*u_row)
    phi[4] = np.append(*vf_row)
    phi[5, 6] = 1.0  # r_k = 1
    phi[6, 6] = 1.0
    # k = 0: r = 0, q = v = 0: u_0 = 0, I_0 = 0, vf_0 = 0, applied u_0 = 0.
    z1 = np.array([0, 0, 0, 0, 0, 0, 1.0])
    z = np.array([np.linalg.matrix_power(phi, k - 1) @ z1 for k in range(1, len(out["t"]))])
    np.testing.assert_allclose(out["q"][1:, 0], z[:, 0], atol=1e-10)
    np.testing.assert_allclose(out["qd"][1:, 0], z[:, 1], atol=1e-9)
    assert abs(out["q"][-1, 0] - 1.0) < 1e-3  # settles on the step


def test_computed_torque_error_law():
    # Perfect model (friction off in both), no delay, RK4 plant, Ts = 0.2 ms.
    # ζ = 1: e(t) = (e0 + (ė0 + ω e0) t) exp(-ω t). The hold perturbs this by
    # about ω Ts / 2 of the error: bound 2e-4 rad for |e0| = 0.03 rad.
    base = lwrsim.Robot.load()
    chi = base.parameters().reshape(7, 17).copy()
    chi[:, [1, 2, 3, 14, 15, 16]] = 0.0
    robot = base.with_parameters(chi.ravel())
    omega = 25.0
    ctc = _core.ComputedTorque.from_omega(robot, omega, zeta=1.0)
    pts = np.array([[0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0], [0.6, 0.9, 0.4, -0.5, 0.5, 0.2, 0.4]])
    traj = _core.JointTrajectory(pts, np.ones(7), np.full(7, 2.0))
    e0 = np.array([0.02, -0.01, 0.015, 0.01, -0.02, 0.01, 0.03])
    ed0 = np.array([0.0, 0.1, -0.05, 0.0, 0.05, 0.0, -0.1])
    out = _core.simulate(
        traj, ctc, _core.AnalyticPlant(robot, integrator="rk4"), 2e-4, 0.4, delay_samples=0, q0=pts[0] - e0, qd0=-ed0
    )
    t = out["t"][:, None]
    want = (e0 + (ed0 + omega * e0) * t) * np.exp(-omega * t)
    assert np.abs(out["e"] - want).max() < 2e-4


def test_friction_options_and_gains():
    robot = lwrsim.Robot.load()
    for f in ("model", "desired", "none"):
        assert _core.ComputedTorque(robot, np.ones(7), np.ones(7), friction=f).friction == f
    with pytest.raises(ValueError, match="friction must be"):
        _core.ComputedTorque(robot, np.ones(7), np.ones(7), friction="sign")
    with pytest.raises(ValueError, match="kp must have 7"):
        _core.ComputedTorque(robot, np.ones(6), np.ones(7))
    with pytest.raises(ValueError, match=r"omega\[0\] \(joint 1\)"):
        _core.ComputedTorque.from_omega(robot, 0.0)
    with pytest.raises(ValueError, match="fc"):
        _core.Pid([1.0], [1.0], [1.0], fc=-1.0)
    with pytest.raises(ValueError, match=r"kd\[0\]"):
        _core.Pid([1.0], [1.0], [np.nan])
    with pytest.raises(TypeError, match="gravity_model must be a Robot"):
        _core.Pid([1.0], [1.0], [1.0], gravity_model="lwr")
    pid = _core.Pid(np.ones(7), 2 * np.ones(7), 3 * np.ones(7), fc=20.0, i_max=np.ones(7), gravity_model=robot)
    assert pid.dof == 7 and pid.fc == 20.0 and pid.gravity_model is robot
    np.testing.assert_array_equal(pid.kd, 3.0)
    np.testing.assert_array_equal(pid.i_max, 1.0)
    assert _core.Pid([1.0], [1.0], [1.0]).i_max is None
    ctc = _core.ComputedTorque.from_omega(robot, np.arange(1.0, 8.0), zeta=0.5)
    np.testing.assert_array_equal(ctc.kp, np.arange(1.0, 8.0) ** 2)
    np.testing.assert_array_equal(ctc.kv, np.arange(1.0, 8.0))
    assert ctc.model is robot
    # The rule Python asks for: Kp = ω², Kv = 2ζω, against the closed form.
    kp, kv = _core.gains_from_omega(np.arange(1.0, 8.0), np.full(7, 0.5))
    np.testing.assert_array_equal(kp, np.arange(1.0, 8.0) ** 2)
    np.testing.assert_array_equal(kv, np.arange(1.0, 8.0))
