"""The closed loop through the binding: the result dict, the delay line, Python
plants and references driven by the same loop, failures raised as
SimulationError with time, joint and the log so far, and the joint scenario's
tracking errors (docs/model.md §22)."""

import numpy as np
import pytest
from sim_robots import single_joint

import lwrsim
from lwrsim import _core

KEYS_2D = ["q_d", "qd_d", "qdd_d", "q", "qd", "qdd", "tau_ctrl", "tau_cmd", "tau_applied", "tau_s", "e", "ed"]
POINTS = np.array(
    [
        [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0],
        [0.6, 0.9, 0.4, -0.5, 0.5, 0.2, 0.4],
        [-0.3, 0.4, -0.2, -1.4, -0.4, 0.8, -0.3],
    ]
)


@pytest.fixture(scope="module")
def robot():
    return lwrsim.Robot.load()


@pytest.fixture(scope="module")
def traj(robot):
    return _core.JointTrajectory(POINTS, 0.5 * robot.qd_max, np.full(7, 2.0))


def ctc(robot, friction="desired"):
    return _core.ComputedTorque.from_omega(robot, 2 * np.pi * 10, zeta=1.0, friction=friction)


def test_result_layout_and_defaults(robot, traj):
    out = _core.simulate(traj, ctc(robot), _core.AnalyticPlant(robot), 1e-3, 0.5)
    n_samples = 501
    np.testing.assert_allclose(out["t"], np.arange(n_samples) * 1e-3, atol=1e-15)
    for k in KEYS_2D:
        assert out[k].shape == (n_samples, 7) and out[k].dtype == np.float64, k
        assert np.isfinite(out[k]).all(), k
    assert out["clipped"].shape == (n_samples, 7) and out["clipped"].dtype == bool
    np.testing.assert_array_equal(out["clip_count"], out["clipped"].sum(axis=0))
    # q0 defaults to the reference at t = 0, qd0 to zero.
    np.testing.assert_array_equal(out["q"][0], POINTS[0])
    np.testing.assert_array_equal(out["qd"][0], 0.0)
    np.testing.assert_allclose(out["e"], out["q_d"] - out["q"], atol=0)
    # Delay 1: what the plant holds over [t_k, t_k+1) is the command of k - 1.
    np.testing.assert_array_equal(out["tau_applied"][1:], out["tau_cmd"][:-1])
    np.testing.assert_array_equal(out["tau_applied"][0], out["tau_cmd"][0])


def test_clipping_is_counted(robot, traj):
    tau_max = np.full(7, 5.0)
    out = _core.simulate(traj, ctc(robot), _core.AnalyticPlant(robot), 1e-3, 0.2, tau_max=tau_max)
    assert np.abs(out["tau_cmd"]).max() <= 5.0
    clipped = np.abs(out["tau_ctrl"]) > 5.0
    np.testing.assert_array_equal(out["clipped"], clipped)
    assert out["clip_count"].sum() == clipped.sum() > 0


class DoubleIntegrator:
    """q̈ = τ, integrated exactly under the held torque (a plant written in Python)."""

    def reset(self, q0, qd0):
        self.q, self.qd, self.qdd = np.array(q0, float), np.array(qd0, float), np.zeros(len(q0))

    def step(self, tau, dt):
        self.q = self.q + dt * self.qd + dt**2 / 2 * tau
        self.qd = self.qd + dt * tau
        self.qdd = np.array(tau, float)

    def measurement(self):
        return self.q, self.qd, self.qdd, np.zeros_like(self.q)


class Limited(DoubleIntegrator):
    tau_max = np.array([1e9])  # read by simulate when no tau_max= is given


def test_python_plant_matches_the_analytic_plant():
    # Same unit-inertia joint: exact ZOH in Python vs RK4 in Rust (exact for a held
    # torque on a double integrator): equal to rounding.
    traj = _core.JointTrajectory(np.array([[0.0], [1.0]]), [1.0], [2.0])
    pid = _core.Pid([400.0], [100.0], [40.0])
    rust = _core.simulate(traj, pid, _core.AnalyticPlant(single_joint(1.0, tau_max=1e9), integrator="rk4"), 1e-3, 2.0)
    py = _core.simulate(traj, pid, Limited(), 1e-3, 2.0)
    np.testing.assert_allclose(py["q"], rust["q"], atol=1e-12)
    np.testing.assert_allclose(py["tau_cmd"], rust["tau_cmd"], atol=1e-8)


class Broken(Limited):
    def step(self, tau, dt):
        if self.q[0] > 0.01:
            raise RuntimeError("solver exploded")
        super().step(tau, dt)


def test_python_plant_error_is_chained():
    traj = _core.JointTrajectory(np.array([[0.0], [1.0]]), [1.0], [2.0])
    with pytest.raises(_core.SimulationError, match="plant.step: solver exploded") as info:
        _core.simulate(traj, _core.Pid([400.0], [0.0], [40.0]), Broken(), 1e-3, 2.0)
    assert isinstance(info.value.__cause__, RuntimeError)
    assert info.value.time > 0 and info.value.joint is None
    assert len(info.value.result["t"]) > 0


def test_divergence_raises_with_time_and_joint(robot, traj):
    kp = np.zeros(7)
    kp[4] = 1e7  # absurd: unstable at 1 kHz with one period of delay
    pid = _core.Pid(kp, np.zeros(7), np.zeros(7), gravity_model=robot)
    with pytest.raises(_core.SimulationError, match=r"at t = [0-9.]+ s, joint 5: .*diverged") as info:
        _core.simulate(traj, pid, _core.AnalyticPlant(robot), 1e-3, 2.0, tau_max=np.full(7, np.inf))
    err = info.value
    assert isinstance(err, RuntimeError) and err.joint == 4 and 0 < err.time < 2.0
    partial = err.result
    assert len(partial["t"]) == int(round(err.time / 1e-3))
    assert all(np.isfinite(partial[k]).all() for k in KEYS_2D)


def test_bad_arguments(robot, traj):
    plant = _core.AnalyticPlant(robot)
    with pytest.raises(ValueError, match="ts must be"):
        _core.simulate(traj, ctc(robot), plant, 0.0, 1.0)
    with pytest.raises(ValueError, match="q0 must have 7"):
        _core.simulate(traj, ctc(robot), plant, 1e-3, 1.0, q0=np.zeros(3))
    with pytest.raises(TypeError, match="plant must be"):
        _core.simulate(traj, ctc(robot), robot, 1e-3, 1.0)
    with pytest.raises(TypeError, match="controller must be"):
        _core.simulate(traj, object(), plant, 1e-3, 1.0)
    with pytest.raises(TypeError, match="reference must be"):
        _core.simulate(object(), ctc(robot), plant, 1e-3, 1.0)
    one = _core.JointTrajectory(np.array([[0.0], [1.0]]), [1.0], [2.0])
    with pytest.raises(ValueError, match="the controller has 7 joints, the plant 1"):
        _core.simulate(one, ctc(robot), _core.AnalyticPlant(single_joint()), 1e-3, 1.0)
    with pytest.raises(ValueError, match="the reference has 1 joints, the plant 7"):
        _core.simulate(one, ctc(robot), plant, 1e-3, 1.0)
    with pytest.raises(ValueError, match="too many"):
        _core.simulate(traj, ctc(robot), plant, 1e-6, 1e4)
    with pytest.raises(ValueError, match="tau_max is unknown"):
        _core.simulate(one, _core.Pid([1.0], [0.0], [0.0]), DoubleIntegrator(), 1e-3, 1.0)


def test_python_reference_object(robot, traj):
    class Wrapped:
        duration = traj.duration

        def evaluate(self, t):
            return traj.evaluate(t)

    a = _core.simulate(traj, ctc(robot), _core.AnalyticPlant(robot), 1e-3, 0.3)
    b = _core.simulate(Wrapped(), ctc(robot), _core.AnalyticPlant(robot), 1e-3, 0.3)
    np.testing.assert_array_equal(a["q"], b["q"])


def test_joint_scenario_errors(robot, traj):
    # Matched model, friction compensated on q̇_d, default plant (exact Coulomb):
    # docs/model.md §22 expects <= 1e-4 rad and <= 1e-3 rad/s (measured 5e-6, 2e-4).
    out = _core.simulate(traj, ctc(robot, "desired"), _core.AnalyticPlant(robot), 1e-3, traj.duration + 0.5)
    assert np.abs(out["e"]).max() <= 1e-4
    assert np.abs(out["ed"]).max() <= 1e-3
    assert out["clip_count"].sum() == 0
    # Compensating Coulomb friction on the measured q̇ sticks at the starts and
    # reversals: the error there is of the order of Fc / (A ω²) (mm-rad, not µrad).
    out = _core.simulate(traj, ctc(robot, "model"), _core.AnalyticPlant(robot), 1e-3, traj.duration + 0.5)
    assert 1e-4 < np.abs(out["e"]).max() < 1e-2


def test_a_runs_arrays_keep_their_numbers_while_later_runs_reuse_the_buffers_of_dead_ones(robot, traj):
    """A log's column buffers go back to the core's pool only when their arrays die
    (lwrsim_core::log::give_back_column): a later run never writes into a live array."""
    first = _core.simulate(traj, ctc(robot), _core.AnalyticPlant(robot), 1e-3, 0.4)
    kept = {k: np.array(first[k]) for k in KEYS_2D}
    view = first["q"][3:, 2]  # a view keeps its column's buffer alive
    del first
    for _ in range(3):  # dead logs' buffers filled again by other runs
        other = _core.simulate(traj, ctc(robot, friction="none"), _core.AnalyticPlant(robot), 1e-3, 0.4)
        assert not np.shares_memory(other["q"], view)
    np.testing.assert_array_equal(view, kept["q"][3:, 2])
    again = _core.simulate(traj, ctc(robot), _core.AnalyticPlant(robot), 1e-3, 0.4)
    for k in KEYS_2D:  # a reused buffer starts from zeros as a fresh one: the same log
        np.testing.assert_array_equal(again[k], kept[k], err_msg=k)


def test_log_figures_are_numpys_on_each_column_in_place_or_copied(robot, traj):
    log = _core.simulate(traj, ctc(robot), _core.AnalyticPlant(robot), 1e-3, 2.0)
    clip = np.count_nonzero(log["clipped"], axis=0).tolist()
    strided = {k: np.repeat(log[k], 2, axis=0)[::2] for k in ("e", "ed", "tau_cmd")}  # not contiguous
    for cols in ({k: log[k] for k in ("e", "ed", "tau_cmd")}, strided):
        figs = _core.log_figures({**cols, "clip_count": clip})
        for j in range(7):
            for name, col in (("rms_position_error", "e"), ("rms_velocity_error", "ed")):
                assert figs[name][j] == np.sqrt(np.mean(np.ascontiguousarray(cols[col][:, j]) ** 2)), (name, j)
            assert figs["max_position_error"][j] == np.abs(cols["e"][:, j]).max()
            assert figs["max_torque"][j] == np.abs(cols["tau_cmd"][:, j]).max()
