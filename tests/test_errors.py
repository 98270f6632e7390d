"""Each kind of the core's error reaches Python as its own class of lwrsim._core
(docs/bad-input.md), with the core's message, and keeps the base its errors had
before (a refused argument is still a ValueError)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import IDX

import lwrsim
from lwrsim import _core

ONES = np.ones(7)


def _hold():
    return _core.JointTrajectory(np.zeros((2, 7)), ONES, ONES)


def test_every_class_lives_in_one_module_and_is_exported():
    names = [
        "ModelError",
        "TrajectoryError",
        "ControlError",
        "PlantError",
        "ConfigError",
        "LimitError",
        "IgmError",
        "SingularInertiaError",
        "SimulationError",
    ]
    for name in names:
        cls = getattr(_core, name)
        assert cls.__module__ == "lwrsim._core", name
        assert getattr(lwrsim, name) is cls and name in lwrsim.__all__, name


def test_model():
    with pytest.raises(_core.ModelError, match="^a robot needs at least one joint$") as e:
        _core.Robot("x", [], np.zeros((0, 5)), np.zeros(0), np.zeros((0, 5)), [0, 0, -9.81], np.eye(4), np.eye(4))
    assert isinstance(e.value, ValueError)


def test_trajectory():
    with pytest.raises(_core.TrajectoryError, match=r"points must have at least 2 rows \(start and end\), got 1"):
        _core.JointTrajectory(np.zeros((1, 7)), ONES, ONES)
    assert issubclass(_core.TrajectoryError, ValueError)


def test_control(lwr4):
    with pytest.raises(_core.ControlError, match='friction must be "model", "desired" or "none", got "sign"'):
        _core.ComputedTorque(lwr4, ONES, ONES, friction="sign")
    with pytest.raises(_core.ControlError, match=r"kp\[2\] \(joint 3\)"):
        _core.ComputedTorque(lwr4, [1, 1, -1, 1, 1, 1, 1], ONES)
    assert issubclass(_core.ControlError, ValueError)


def test_plant(lwr4):
    with pytest.raises(_core.PlantError, match="integrator must be") as refused:
        _core.AnalyticPlant(lwr4, integrator="euler")
    plant = _core.AnalyticPlant(lwr4)
    with pytest.raises(_core.PlantError, match=r"tau_cmd\[2\] \(joint 3\)") as failed:
        plant.step([0, 0, np.nan, 0, 0, 0, 0], 1e-3)
    # A refused setting was a ValueError and a failed step a RuntimeError: both still are.
    assert isinstance(refused.value, ValueError) and isinstance(failed.value, RuntimeError)


def test_config(lwr4):
    with pytest.raises(_core.ConfigError, match="max_iter must be at least 1"):
        _core.igm(lwr4, np.eye(4), np.zeros(7), max_iter=0)
    plant = _core.AnalyticPlant(lwr4)
    ctc = _core.ComputedTorque.from_omega(lwr4, 30.0)
    with pytest.raises(_core.ConfigError, match="delay_samples"):
        _core.simulate(_hold(), ctc, plant, 1e-3, 0.01, 20)
    assert issubclass(_core.ConfigError, ValueError)


def test_limit():
    with pytest.raises(_core.LimitError, match="timing.duration") as e:
        _core.sample_count(1e9, 1e-6, 7)
    assert e.value.field == "timing.duration"


def test_igm_and_the_cartesian_reference(lwr4):
    with pytest.raises(_core.IgmError, match="out of reach") as e:
        _core.igm(lwr4, [2.0] * 6, np.zeros(7))
    assert e.value.reason == "out of reach" and e.value.time is None
    x0 = lwr4.pose(np.array([0.0, 0.4, 0.0, -0.8, 0.0, 0.6, 0.0]))
    traj = _core.CartesianTrajectory([x0, x0 + [0.01, 0, 0, 0, 0, 0]], np.ones(6), np.ones(6))
    # A bad setting of a Cartesian reference is a ConfigError, not an IgmError.
    with pytest.raises(_core.ConfigError, match="tol_p must be a finite number > 0") as e:
        _core.CartesianReference(lwr4, traj, np.zeros(7), tol_p=-1.0)
    assert not isinstance(e.value, _core.IgmError)
    ref = _core.CartesianReference(lwr4, traj, np.zeros(7))
    with pytest.raises(_core.TrajectoryError, match="Cartesian reference: time NaN is not finite"):
        ref.evaluate(float("nan"))


def test_singular_inertia(lwr4):
    p = lwr4.parameters().reshape(7, 17).copy()
    p[:, IDX["Ia"]] = 0.0
    p[:, IDX["ZZ"]] = -10.0
    bad = lwr4.with_parameters(p.ravel(), check_consistency=False)
    with pytest.raises(_core.SingularInertiaError, match=r"^the inertia matrix A\(q\) is not positive definite") as e:
        bad.forward(np.zeros(7), np.zeros(7), np.zeros(7))
    assert isinstance(e.value, ArithmeticError)


def test_simulation(lwr4):
    pid = _core.Pid(np.zeros(7), np.zeros(7), np.zeros(7))
    slow = np.full(7, 1e-3)
    plant = _core.AnalyticPlant(lwr4)
    q0 = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # the arm falls under gravity
    with pytest.raises(_core.SimulationError, match=r"^at t = [0-9.]+ s, joint \d: ") as e:
        _core.simulate(_hold(), pid, plant, 1e-3, 1.0, q0=q0, qd_max=slow)
    assert e.value.time > 0 and e.value.joint is not None and len(e.value.result["t"]) > 0
