"""The analytic plant through the binding (docs/model.md §19–§20): its accelerations solve the
robot's forward dynamics, its sensor torque is the link-side IDM, stiction holds a
joint exactly, a released joint stops where Coulomb + viscous friction say."""

import numpy as np
import pytest
from sim_robots import single_joint

import lwrsim
from lwrsim import _core

Q0 = np.array([0.2, 0.7, -0.3, -1.0, 0.4, 0.6, 0.1])
QD0 = np.array([0.5, -0.6, 0.7, 0.8, -0.9, 0.5, 0.6])


@pytest.fixture(scope="module")
def robot():
    return lwrsim.Robot.load()


def test_rk4_acceleration_is_the_forward_dynamics(robot):
    # With |q̇| >> ε, tanh(q̇/ε) = sign(q̇) to 1e-16: the plant's q̈ at the end of the
    # step equals Robot.forward (Cholesky of the CRBA matrix, another code path).
    plant = _core.AnalyticPlant(robot, integrator="rk4", substeps=2, friction_epsilon=1e-4)
    plant.reset(Q0, QD0)
    tau = np.array([10.0, 40.0, 5.0, -20.0, 2.0, 1.0, 0.5])
    plant.step(tau, 1e-3)
    q, qd, qdd, tau_s = plant.measurement()
    np.testing.assert_allclose(qdd, robot.forward(q, qd, tau), atol=1e-9)
    np.testing.assert_allclose(tau_s, robot.idm(q, qd, qdd, side="link"), atol=1e-9)


def test_time_stepping_holds_below_coulomb(robot):
    g = robot.h(Q0, np.zeros(7))  # gravity + offsets at rest
    p = robot.parameters().reshape(7, 17)
    fc = p[:, 2] + p[:, 15]
    plant = _core.AnalyticPlant(robot)
    plant.reset(Q0, np.zeros(7))
    for _ in range(500):
        plant.step(g - 0.95 * fc, 1e-3)
    q, qd, qdd, _ = plant.measurement()
    np.testing.assert_array_equal(q, Q0)
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)


def test_released_joint_stops_at_the_closed_form_position():
    inertia, fv, fc, v0 = 0.8, 1.2, 1.5, 2.0
    plant = _core.AnalyticPlant(single_joint(inertia, fv, fc))
    plant.reset([0.0], [v0])
    for _ in range(2000):
        plant.step([0.0], 1e-3)
    q, qd, _, _ = plant.measurement()
    x_stop = inertia / fv * (v0 - fc / fv * np.log1p(fv * v0 / fc))
    assert qd[0] == 0.0
    # Second-order scheme; the stop lands within a step: |error| <= h² Fc / I.
    assert abs(q[0] - x_stop) <= 1e-6 * fc / inertia


def test_rk4_stiffness_of_the_regularised_friction(robot):
    # Largest generalised eigenvalue of (diag(Fv + Fc/ε), A(q)), by scipy.
    from scipy.linalg import eigh

    eps = 1e-3
    plant = _core.AnalyticPlant(robot, integrator="rk4", friction_epsilon=eps)
    p = robot.parameters().reshape(7, 17)
    d = np.diag(p[:, 1] + p[:, 14] + (p[:, 2] + p[:, 15]) / eps)
    want = eigh(d, robot.inertia(Q0), eigvals_only=True).max()
    assert plant.friction_stiffness(Q0) == pytest.approx(want, rel=1e-10)
    assert plant.rk4_substeps_needed(1e-3, Q0) == int(np.ceil(1e-3 * want / 2.78))
    # The LWR's wrist at ε = 1e-3 rad/s needs several sub-steps at 1 kHz.
    assert plant.rk4_substeps_needed(1e-3, Q0) > 1


def test_properties_and_refusals(robot):
    plant = _core.AnalyticPlant(robot, integrator="rk4", substeps=4, friction_epsilon=1e-2)
    assert (plant.dof, plant.integrator, plant.substeps, plant.friction_epsilon) == (7, "rk4", 4, 1e-2)
    assert plant.robot is robot
    with pytest.raises(ValueError, match="integrator"):
        _core.AnalyticPlant(robot, integrator="euler")
    with pytest.raises(ValueError, match="substeps"):
        _core.AnalyticPlant(robot, substeps=0)
    with pytest.raises(ValueError, match="friction_epsilon"):
        _core.AnalyticPlant(robot, friction_epsilon=-1.0)
    with pytest.raises(TypeError, match="robot must be a Robot"):
        _core.AnalyticPlant("kuka_lwr4")
    with pytest.raises(ValueError, match="q0 must have 7"):
        plant.reset(np.zeros(6), np.zeros(7))
