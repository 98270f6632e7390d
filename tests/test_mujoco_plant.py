"""The MuJoCo plant (docs/model.md §19, §21) against independent references: scipy's DOP853
on the core's forward dynamics (open loop), the core's forward and inverse
dynamics (measurements), and the analytic plant in the closed loop."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import lwrsim
from lwrsim.plants.mujoco import MjcfError, MujocoPlant, MujocoPlantError

TS = 1e-3
LOSSES = ("Fvm", "Fcm", "Fvl", "Fcl")


def frictionless(robot: lwrsim.Robot, offsets: bool = False) -> lwrsim.Robot:
    """The robot without friction; with `offsets`, non-zero offm and offl (they
    must pass through the plant as measurement offsets only)."""
    chi = robot.parameters().reshape(robot.dof, 17).copy()
    for key in LOSSES:
        chi[:, lwrsim.PARAM_NAMES.index(key)] = 0.0
    rng = np.random.default_rng(11)
    for key in ("offm", "offl"):
        chi[:, lwrsim.PARAM_NAMES.index(key)] = rng.uniform(-2, 2, robot.dof) if offsets else 0.0
    return robot.with_parameters(chi.ravel())


@pytest.fixture(scope="module")
def lwr():
    return lwrsim.Robot.load()


Q0 = np.array([0.1, 0.5, -0.2, -1.0, 0.3, 0.4, 0.1])
QD0 = np.array([0.5, -0.3, 0.2, 0.4, -0.6, 1.0, 0.8])


def pd_law(robot):
    # Gravity compensation, a stiff PD around Q0 and a sine: keeps the arm moving
    # well inside its limits (MuJoCo's limit constraints stay inactive).
    return lambda t, q, qd: robot.gravity(q) + 200.0 * (Q0 - q) - 20.0 * qd + 5.0 * np.sin(5.0 * t)


def test_rk4_plant_matches_dop853_open_loop(lwr):
    """Same sampled feedback law on MuJoCo (RK4, 1 ms) and on scipy's DOP853
    (rtol 1e-12) integrating the core's forward dynamics. RK4's local error at
    1 ms is ~h^5 |q^(5)| ≈ 1e-15 here, so 1e-10 rad over 0.2 s is a margin of
    10^4 over what was measured (3e-14) and far below any model error."""
    robot = frictionless(lwr, offsets=True)
    law = pd_law(robot)
    plant = MujocoPlant(robot, integrator="RK4", friction=False)
    plant.reset(Q0, QD0)
    x = np.concatenate([Q0, QD0])
    q, qd = Q0, QD0
    n = robot.dof
    for k in range(200):
        tau = law(k * TS, x[:n], x[n:])
        sol = solve_ivp(
            lambda t, y, tau=tau: np.concatenate([y[n:], robot.forward(y[:n], y[n:], tau)]),
            (k * TS, (k + 1) * TS), x, method="DOP853", rtol=1e-12, atol=1e-13,
        )  # fmt: skip
        x = sol.y[:, -1]
        plant.step(law(k * TS, q, qd), TS)
        q, qd, _, _ = plant.measurement()
    assert np.abs(q - x[:n]).max() < 1e-10
    assert np.abs(qd - x[n:]).max() < 1e-9


@pytest.mark.parametrize("integrator", ["RK4", "implicitfast", "Euler"])
def test_measurement_is_forward_and_inverse_dynamics(lwr, integrator):
    """q̈ is the forward dynamics under the held command at the current state,
    and τ_s the link-side IDM of (q, q̇, q̈), offsets included. Both are one
    solve apart in double precision: 1e-9 relative."""
    robot = frictionless(lwr, offsets=True)
    law = pd_law(robot)
    plant = MujocoPlant(robot, integrator=integrator, friction=False, substeps=2)
    plant.reset(Q0, QD0)
    q, qd = Q0, QD0
    for k in range(100):
        tau = law(k * TS, q, qd)
        plant.step(tau, TS)
        q, qd, qdd, tau_s = plant.measurement()
        ref_qdd = robot.forward(q, qd, tau)
        ref_tau_s = robot.idm(q, qd, qdd, side="link")
        assert np.abs(qdd - ref_qdd).max() <= 1e-9 * max(1.0, np.abs(ref_qdd).max())
        assert np.abs(tau_s - ref_tau_s).max() <= 1e-9 * np.abs(ref_tau_s).max()
    assert plant.time == pytest.approx(0.1)


def test_step_acceleration_is_mujocos_last_step(lwr):
    """acceleration="step", Euler, one MuJoCo step per period, friction off:
    q̈_k is the forward dynamics at the previous sample under the held command,
    q̇_k = q̇_(k-1) + h q̈_k (Euler), and τ_s the link-side IDM at the previous
    sample with that q̈ (1e-9 relative: a few solves of rounding)."""
    robot = frictionless(lwr, offsets=True)
    law = pd_law(robot)
    plant = MujocoPlant(robot, integrator="Euler", friction=False, acceleration="step")
    plant.reset(Q0, QD0)
    q, qd = Q0.copy(), QD0.copy()
    for k in range(100):
        tau = law(k * TS, q, qd)
        plant.step(tau, TS)
        q_new, qd_new, qdd, tau_s = (x.copy() for x in plant.measurement())
        ref_qdd = robot.forward(q, qd, tau)
        ref_tau_s = robot.idm(q, qd, qdd, side="link")
        assert np.abs(qdd - ref_qdd).max() <= 1e-9 * max(1.0, np.abs(ref_qdd).max())
        assert np.abs(qd_new - (qd + TS * qdd)).max() <= 1e-12
        assert np.abs(tau_s - ref_tau_s).max() <= 1e-9 * np.abs(ref_tau_s).max()
        q, qd = q_new, qd_new
    with pytest.raises(ValueError, match="acceleration='step' needs an Euler-type integrator"):
        MujocoPlant(robot, integrator="RK4", acceleration="step")
    with pytest.raises(ValueError, match="acceleration: expected 'state' or 'step'"):
        MujocoPlant(robot, acceleration="end")


def test_reset_measurement_matches_analytic_convention(lwr):
    plant = MujocoPlant(lwr)
    plant.reset(Q0, QD0)
    q, qd, qdd, tau_s = plant.measurement()
    np.testing.assert_array_equal(q, Q0)
    np.testing.assert_array_equal(qd, QD0)
    np.testing.assert_array_equal(qdd, 0.0)
    np.testing.assert_allclose(tau_s, lwr.h(Q0, QD0, side="link"), rtol=1e-12)


def test_friction_motor_share_of_sensor_torque(lwr):
    """With friction, τ_s = τ_m - Ia q̈ - Fvm q̇ - (Fcm/Fc) f_c + offl, f_c being
    MuJoCo's joint friction force. While a joint slides fast, MuJoCo's friction
    force sits on its bound -Fc sign(q̇) (the constraint is soft only inside
    the bound), so τ_s is the link-side IDM to rounding: 1e-9 relative."""
    plant = MujocoPlant(lwr, substeps=4)
    plant.reset(Q0, 3.0 * QD0)
    tau = lwr.gravity(Q0)
    plant.step(tau, TS)
    q, qd, qdd, tau_s = plant.measurement()
    assert np.all(np.abs(qd) > 0.5)  # all joints sliding
    ref = lwr.idm(q, qd, qdd, side="link")
    assert np.abs(tau_s - ref).max() <= 1e-9 * np.abs(ref).max()


def test_substeps_and_timestep(lwr):
    plant = MujocoPlant(lwr, timestep=2.5e-4)
    plant.step(np.zeros(7), TS)
    assert plant.substeps == 4 and plant.timestep == 2.5e-4
    plant = MujocoPlant(lwr, substeps=5)
    plant.step(np.zeros(7), TS)
    assert plant.timestep == pytest.approx(2e-4)
    model = mujoco.MjModel.from_xml_string(plant.mjcf)
    assert model.opt.timestep == pytest.approx(2e-4)
    with pytest.raises(ValueError, match="not a whole number of MuJoCo steps"):
        MujocoPlant(lwr, timestep=3e-4).step(np.zeros(7), TS)
    with pytest.raises(ValueError, match="differs from timestep"):
        MujocoPlant(lwr, timestep=2e-4, substeps=2).step(np.zeros(7), TS)
    with pytest.raises(ValueError, match="substeps: expected an integer >= 1"):
        MujocoPlant(lwr, substeps=0)


def test_bad_input_is_refused(lwr, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warnings to ./MUJOCO_LOG.TXT
    plant = MujocoPlant(lwr)
    plant.reset(Q0, QD0)
    plant.step(np.zeros(7), TS)
    with pytest.raises(
        MujocoPlantError, match=r"at t = 0.001000 s: motor torque for joint 3 \(A3\) is nan, expected a finite number"
    ):
        plant.step(np.array([0, 0, np.nan, 0, 0, 0, 0]), TS)
    with pytest.raises(ValueError, match="tau: expected 7 motor torques"):
        plant.step(np.zeros(6), TS)
    with pytest.raises(ValueError, match="q0: expected 7 values"):
        plant.reset(np.zeros(3))
    with pytest.raises(ValueError, match="qd0: must be finite"):
        plant.reset(Q0, np.full(7, np.inf))
    with pytest.raises(MjcfError, match="integrator"):
        MujocoPlant(lwr, integrator="leapfrog")


def test_divergence_raises_with_time_and_warning(lwr, tmp_path, monkeypatch):
    """No drive inertia, no friction and a 0.2 s step: the explicit integration
    blows up within a few steps, and MuJoCo's warning becomes an exception."""
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warnings to ./MUJOCO_LOG.TXT
    chi = lwr.parameters().reshape(7, 17).copy()
    for key in ("Ia", *LOSSES):
        chi[:, lwrsim.PARAM_NAMES.index(key)] = 0.0
    plant = MujocoPlant(lwr.with_parameters(chi.ravel()), integrator="RK4")
    plant.reset(Q0, 3.0 * np.ones(7))
    with pytest.raises(MujocoPlantError, match=r"in the step from t = \d+\.\d+ s: MuJoCo warning mjWARN_BADQACC"):
        for _ in range(100):
            plant.step(np.zeros(7), 0.2)
    # A fresh reset clears the failure.
    plant.reset(Q0, np.zeros(7))
    plant.step(np.zeros(7), 1e-3)


def test_mjcf_property_loads(lwr):
    plant = MujocoPlant(lwr, integrator="RK4", friction=False)
    model = mujoco.MjModel.from_xml_string(plant.mjcf)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert not model.dof_damping.any()


def test_sensor_torque_at_a_joint_limit(lwr):
    """Joint 4 driven into its upper limit: the limit force is a link-side stop
    and MuJoCo solves it together with the friction rows (the friction force is
    then not at its bound), so the motor share must come from the friction row
    alone: τ_s = rigid link-side IDM + Fvl q̇ - (Fcl/Fc) f_friction - f_limit + offl,
    with f_friction, f_limit from MuJoCo's own constraint rows."""
    q0 = Q0.copy()
    q0[3] = lwr.q_max[3] + 1e-3
    qd0 = 3.0 * QD0
    qd0[3] = 1.0
    plant = MujocoPlant(lwr)
    plant.reset(q0, qd0)
    plant.step(lwr.gravity(q0), TS)
    q, qd, qdd, tau_s = plant.measurement()
    d = plant.data
    types, ids, forces = d.efc_type[: d.nefc], d.efc_id[: d.nefc], d.efc_force[: d.nefc]
    f_friction = np.zeros(7)
    for t, j, f in zip(types, ids, forces):
        if t == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF:
            f_friction[j] += f  # friction rows act on their dof with J = +1
    limit_rows = ids[types == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT]
    f_limit = d.qfrc_constraint - f_friction  # generalized force of the limit rows
    assert list(limit_rows) == [3] and abs(f_limit[3]) > 1.0
    chi = lwr.parameters().reshape(7, 17)
    fvl, fcm, fcl, offl = (chi[:, lwrsim.PARAM_NAMES.index(k)] for k in ("Fvl", "Fcm", "Fcl", "offl"))
    rigid = frictionless(lwr).idm(q, qd, qdd, side="link")
    ref = rigid + fvl * qd - fcl / (fcm + fcl) * f_friction - f_limit + offl
    assert np.abs(tau_s - ref).max() <= 1e-9 * np.abs(ref).max()


@pytest.mark.parametrize(
    "integrator, acceleration", [("implicitfast", "state"), ("RK4", "state"), ("implicitfast", "step")]
)
def test_native_plant_gives_the_python_plants_numbers(lwr, integrator, acceleration):
    """The Rust fast path runs the same MuJoCo calls and the same arithmetic in
    the same order: its measurements equal the Python plant's exactly, also
    when joint 4 is driven beyond its limit (the Python fallback)."""
    q0 = Q0.copy()
    q0[3] = lwr.q_max[3] - 0.02
    qd0 = QD0.copy()
    qd0[3] = 1.5
    python_plant = MujocoPlant(lwr, integrator=integrator, substeps=2, acceleration=acceleration)
    native = MujocoPlant(lwr, integrator=integrator, substeps=2, acceleration=acceleration).native()
    python_plant.reset(q0, qd0)
    native.reset(list(q0), list(qd0))
    beyond = 0
    for k in range(150):
        tau = lwr.gravity(python_plant.data.qpos) + 10.0 * np.sin(20.0 * k * TS)
        tau[3] -= 60.0 if k >= 40 else 0.0  # back out of the limit
        python_plant.step(tau, TS)
        native.step(list(tau), TS)
        expected = python_plant.measurement()
        for name, a, b in zip(("q", "qd", "qdd", "tau_s"), expected, native.measurement()):
            np.testing.assert_array_equal(np.asarray(b), a, err_msg=f"{name} at step {k}")
        beyond += bool(expected[0][3] > lwr.q_max[3])
    assert 0 < beyond < 150 and expected[0][3] < lwr.q_max[3]  # into the limit and out again


def test_native_plant_with_wrenches_gives_the_python_plants_numbers(lwr):
    """Both plants write the external wrenches through the core's
    _core.MujocoWrenches: the same forces, the same numbers to the bit."""
    wrenches = [
        {"body": "tool", "point": [0.0, 0.0, 0.1], "force": [10.0, -5.0, 20.0], "moment": [1.0, 0.5, -2.0]},
        {"body": 3, "point": [0.05, 0.0, 0.0], "force": [0.0, 7.0, 0.0]},
    ]
    python_plant = MujocoPlant(lwr, substeps=2, external_wrench=wrenches)
    native = MujocoPlant(lwr, substeps=2, external_wrench=wrenches).native()
    python_plant.reset(Q0, QD0)
    native.reset(list(Q0), list(QD0))
    for k in range(50):
        tau = lwr.gravity(python_plant.data.qpos)
        python_plant.step(tau, TS)
        native.step(list(tau), TS)
        for name, a, b in zip(("q", "qd", "qdd", "tau_s"), python_plant.measurement(), native.measurement()):
            np.testing.assert_array_equal(np.asarray(b), a, err_msg=f"{name} at step {k}")
    assert np.abs(python_plant.data.xfrc_applied).max() > 1.0  # the wrenches were applied


def test_native_plant_reports_mujoco_warnings(lwr, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warnings to ./MUJOCO_LOG.TXT
    native = MujocoPlant(lwr).native()
    native.reset(list(Q0), list(QD0))
    native.step([0.0] * 7, TS)
    with pytest.raises(
        RuntimeError, match=r"at t = 0.001000 s: motor torque for joint 2 \(A2\) is inf, expected a finite number"
    ):
        native.step([0.0, float("inf"), 0, 0, 0, 0, 0], TS)
    # A diverging model (as in test_divergence_raises_with_time_and_warning).
    chi = lwr.parameters().reshape(7, 17).copy()
    for key in ("Ia", *LOSSES):
        chi[:, lwrsim.PARAM_NAMES.index(key)] = 0.0
    native = MujocoPlant(lwr.with_parameters(chi.ravel()), integrator="RK4").native()
    native.reset(list(Q0), [3.0] * 7)
    with pytest.raises(RuntimeError, match=r"in the step from t = \d+\.\d+ s: MuJoCo warning mjWARN_BADQACC"):
        for _ in range(100):
            native.step([0.0] * 7, 0.2)


# --- closed loop: the same experiment on both plants --------------------------------

KP, KV = 400.0, 40.0  # ω = 20 rad/s, critically damped


def joint_experiment(robot: lwrsim.Robot, plant, friction: str = "model") -> dict:
    """Scenario 2: a degree-5 move between two configurations under computed
    torque with the exact model, one sample of delay."""
    from lwrsim import _core

    a = np.array([0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0])
    b = np.array([0.8, -0.4, 0.5, -0.6, 0.7, -0.5, 1.0])
    traj = _core.JointTrajectory(np.vstack([a, b]), 0.5 * robot.qd_max, np.full(7, 3.0))
    ctrl = _core.ComputedTorque(robot, np.full(7, KP), np.full(7, KV), friction=friction)
    return _core.simulate(traj, ctrl, plant, TS, traj.duration + 0.2)


def test_closed_loop_rk4_matches_analytic_plant(lwr):
    """Friction off, RK4 on both plants at 1 ms, the same held torques: both
    integrate the same ODE by the same scheme, so the runs differ by rounding
    only (measured ~1e-13 rad). 1e-9 rad is far inside the 1e-5 rad asked of
    the comparison and far below the tracking error (~1e-4)."""
    from lwrsim import _core

    robot = frictionless(lwr)
    ref = joint_experiment(robot, _core.AnalyticPlant(robot, integrator="rk4"))
    mj = joint_experiment(robot, MujocoPlant(robot, integrator="RK4", friction=False))
    assert np.abs(ref["e"]).max() > 1e-7  # the loop is doing work
    assert np.abs(mj["q"] - ref["q"]).max() <= 1e-9
    assert np.abs(mj["qd"] - ref["qd"]).max() <= 1e-8
    native = joint_experiment(robot, MujocoPlant(robot, integrator="RK4", friction=False).native())
    np.testing.assert_array_equal(native["q"], mj["q"])
    np.testing.assert_array_equal(native["tau_s"], mj["tau_s"])


def test_closed_loop_with_friction_stays_close_to_analytic_plant(lwr):
    """Friction on, each plant with its default integrator, friction
    compensated on q̇_d. The plants differ where a joint's speed passes
    through zero: the analytic plant sticks exactly, MuJoCo's frictionloss is
    a soft constraint (docs/mujoco.md). Measured: 5.9e-4 rad apart, MuJoCo's
    tracking error 5.8e-4 rad. 2e-3 rad leaves room for either integrator
    while a friction term lost on one side (~10 N·m uncompensated) gives more
    than 1e-2 rad."""
    from lwrsim import _core

    ref = joint_experiment(lwr, _core.AnalyticPlant(lwr), friction="desired")
    mj = joint_experiment(lwr, MujocoPlant(lwr).native(), friction="desired")
    assert np.abs(mj["q"] - ref["q"]).max() <= 2e-3
    assert np.abs(mj["e"]).max() <= 2e-3
    lost = joint_experiment(lwr, MujocoPlant(lwr, friction=False).native(), friction="desired")
    assert np.abs(lost["q"] - ref["q"]).max() > 1e-2
