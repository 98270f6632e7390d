"""Controllers written in Python, called by the Rust loop: the interface
(t, measurement, reference, reset), the shipped example, and every way a user
controller can fail (exception, wrong shape, NaN, not an array)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import lwrsim
from lwrsim import _core
from lwrsim.scenario import Scenario, ScenarioError

EXAMPLES = Path(__file__).parent.parent / "docs" / "examples"
TS = 1e-3


@pytest.fixture(scope="module")
def setup(lwr4):
    points = np.array([[0, 0.5, 0, -1, 0, 0.5, 0], [0.6, 0.9, 0.4, -0.5, 0.5, 0.2, 0.4]])
    traj = _core.JointTrajectory(points, 0.5 * lwr4.qd_max, np.full(7, 2.0))
    return lwr4, traj


class PythonComputedTorque:
    """The core's computed-torque law (friction on the measured q̇), in Python."""

    def __init__(self, omega=2 * np.pi * 10):
        self.kp, self.kv = omega**2, 2 * omega

    def reset(self, ts, model):
        self.model, self.ts, self.times = model, ts, []

    def command(self, t, m, ref):
        self.times.append(t)
        w = ref.qdd + self.kv * (ref.qd - m.qd) + self.kp * (ref.q - m.q)
        return self.model.idm(m.q, m.qd, w)


def test_python_controller_reproduces_the_core_law(setup):
    """Same law, same numbers: the adapter passes t, the measurement and the
    reference of each sample, and the torque back, exactly."""
    robot, traj = setup
    omega = 2 * np.pi * 10
    native = _core.simulate(
        traj,
        _core.ComputedTorque(robot, np.full(7, omega**2), np.full(7, 2 * omega)),
        _core.AnalyticPlant(robot),
        TS,
        2.0,
    )
    ctrl = PythonComputedTorque(omega)
    user = _core.simulate(traj, _core.PythonController(ctrl, 7, robot), _core.AnalyticPlant(robot), TS, 2.0)
    for key in ("q", "qd", "tau_cmd", "tau_s"):
        np.testing.assert_allclose(user[key], native[key], rtol=0, atol=1e-9 * max(1.0, np.abs(native[key]).max()))
    assert ctrl.ts == TS
    np.testing.assert_allclose(ctrl.times, native["t"], rtol=0, atol=1e-12)


def test_plain_function_and_run_keyword(lwr4):
    seen = []

    def hold(t, m, ref):
        seen.append((t, m.q.copy(), ref.q.copy()))
        return lwr4.gravity(m.q) + 400.0 * (ref.q - m.q) - 40.0 * m.qd

    result = lwrsim.run("joint", plant="analytic", controller=hold, timing__duration=0.2)
    assert result.summary["controller"].startswith("python (")
    assert len(seen) == len(result.arrays["t"]) == 201
    np.testing.assert_array_equal(np.array([s[1] for s in seen]), result.arrays["q"])
    np.testing.assert_array_equal(np.array([s[2] for s in seen]), result.arrays["q_d"])


def test_ctrl_c_inside_a_python_controller_is_an_interrupt(lwr4):
    """Ctrl-C arrives inside the user's function (it holds the GIL): the run stops
    as an interrupt (the CLI's exit 130), not as a controller failure."""
    calls = []

    def interrupted(t, m, ref):
        calls.append(t)
        if len(calls) == 50:
            raise KeyboardInterrupt
        return lwr4.gravity(m.q)

    with pytest.raises(KeyboardInterrupt):
        lwrsim.run("joint", plant="analytic", controller=interrupted, timing__duration=0.2)
    assert len(calls) == 50


def test_measurement_arrays_are_read_only(setup):
    robot, traj = setup

    def writes(t, m, ref):
        m.q[0] = 1.0
        return np.zeros(7)

    with pytest.raises(_core.SimulationError, match="read-only"):
        _core.simulate(traj, _core.PythonController(writes, 7), _core.AnalyticPlant(robot), TS, 0.1)


def test_exception_stops_the_run_with_time_traceback_and_partial_log(setup):
    robot, traj = setup

    def fails_later(t, m, ref):
        if t >= 0.25:
            raise ZeroDivisionError("gain schedule ran out")
        return robot.gravity(m.q)

    with pytest.raises(_core.SimulationError) as info:
        _core.simulate(traj, _core.PythonController(fails_later, 7), _core.AnalyticPlant(robot), TS, 1.0)
    e = info.value
    assert e.time == pytest.approx(0.25)
    text = str(e)
    assert "t = 0.250000 s" in text and "ZeroDivisionError: gain schedule ran out" in text
    assert "Traceback" in text and "fails_later" in text
    assert isinstance(e.__cause__, ZeroDivisionError)
    assert len(e.result["t"]) == 250 and e.result["t"][-1] == pytest.approx(0.249)


def test_exception_in_reset(setup):
    robot, traj = setup

    class BadReset:
        def reset(self, ts, model):
            raise KeyError("gains")

        def command(self, t, m, ref):
            return np.zeros(7)

    with pytest.raises(_core.SimulationError, match=r"(?s)t = 0.000000 s: controller reset.*KeyError"):
        _core.simulate(traj, _core.PythonController(BadReset(), 7), _core.AnalyticPlant(robot), TS, 0.1)


@pytest.mark.parametrize(
    "value, message",
    [
        (np.zeros(6), r"shape \(7,\).*got an array of shape \(6,\)"),
        (np.zeros((7, 1)), r"got an array of shape \(7, 1\)"),
        (np.zeros(7, dtype=np.float32), "dtype float32"),
        ([0.0] * 7, "got list"),
        (None, "got NoneType"),
    ],
)
def test_wrong_return_value_is_named(setup, value, message):
    robot, traj = setup
    with pytest.raises(_core.SimulationError, match=message) as info:
        _core.simulate(traj, _core.PythonController(lambda t, m, r: value, 7), _core.AnalyticPlant(robot), TS, 0.1)
    assert info.value.time == 0.0


def test_nan_names_the_time_and_joint(setup):
    robot, traj = setup

    def nan_at_joint_3(t, m, ref):
        tau = robot.gravity(m.q)
        if t > 0.05:
            tau[2] = np.nan
        return tau

    with pytest.raises(
        _core.SimulationError, match=r"t = 0.051000 s, joint 3: the controller's command is NaN"
    ) as info:
        _core.simulate(traj, _core.PythonController(nan_at_joint_3, 7), _core.AnalyticPlant(robot), TS, 0.1)
    assert len(info.value.result["t"]) == 51


def test_not_a_controller():
    with pytest.raises(TypeError, match="command"):
        _core.PythonController(42, 7)


def test_shipped_example_runs_on_both_plants(tmp_path):
    """docs/examples: the PD + gravity compensation controller, from its scenario
    file (object given as a file path) and as an object; same run either way."""
    scenario = EXAMPLES / "pd_gravity.toml"
    from_file = lwrsim.run(scenario, out=tmp_path / "run")
    assert (tmp_path / "run" / "summary.json").is_file()
    assert from_file.summary["controller"] == "python (pd_gravity.py:PDGravity)"
    # It tracks; at rest a PD holds each joint within its stiction band Fc / Kp
    # (gravity is compensated; the rest of the band is the sensors' quantisation).
    assert from_file.summary["max_position_error"] < 0.1
    robot = from_file.robot
    fc = np.array([robot.link_parameters(j)["Fcm"] + robot.link_parameters(j)["Fcl"] for j in range(7)])
    kp = np.array(Scenario.load(scenario)["controller"]["params"]["kp"])
    assert np.all(np.abs(from_file.arrays["e"][-1]) <= fc / kp + 1e-3)
    import importlib.util

    spec = importlib.util.spec_from_file_location("pd_gravity_example", EXAMPLES / "pd_gravity.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    sc = Scenario.load(scenario)
    params = sc["controller"]["params"]
    as_object = lwrsim.run(scenario, controller=module.PDGravity(**params))
    np.testing.assert_array_equal(as_object.arrays["q"], from_file.arrays["q"])
    on_mujoco = lwrsim.run(scenario, plant="mujoco", timing__duration=0.5)
    assert on_mujoco.summary["max_position_error"] < 0.1


def test_scenario_errors_name_the_field(tmp_path):
    base = Scenario.load(EXAMPLES / "pd_gravity.toml").resolved
    shutil.copy(EXAMPLES / "pd_gravity.py", tmp_path / "mine.py")

    def check(controller, message):
        doc = dict(base, controller=controller)
        with pytest.raises(ScenarioError, match=message):
            Scenario.from_dict(doc, base_dir=tmp_path)

    check({"type": "python"}, r"controller.object': missing")
    check({"type": "python", "object": "mine.py"}, "module:attribute")
    check({"type": "python", "object": "nowhere.py:X"}, "no such file")
    check({"type": "python", "object": "mine.py:Not-a-name"}, "is not a Python name")
    check({"type": "python", "object": "no such/module:f"}, "neither a module name")
    check({"type": "python", "object": "mine.py:PDGravity", "kp": 1.0}, "controller.kp': not a python-controller field")

    # Reading a scenario never imports its code: what only an import can tell is
    # refused when a run starts, naming the field, before anything is called.
    def refused_at_run(controller, message):
        sc = Scenario.from_dict(dict(base, controller=controller), base_dir=tmp_path)  # checked, nothing imported
        with pytest.raises(ScenarioError, match=f"controller.object': .*{message}"):
            lwrsim.run(sc, timing__duration=0.05)

    refused_at_run({"type": "python", "object": "mine.py:Nope"}, "has no attribute 'Nope'")
    refused_at_run({"type": "python", "object": "no_such_module_xyz:f"}, "cannot import module")
    refused_at_run({"type": "python", "object": "numpy:pi"}, "has no command")
    check({"type": "pid", "kp": 1, "ki": 0, "kd": 1, "object": "mine.py:PDGravity"}, "not a PID field")
    ok = Scenario.from_dict(dict(base, controller={"type": "python", "object": "mine.py:PDGravity"}), base_dir=tmp_path)
    assert ok["controller"]["object"] == "mine.py:PDGravity"


def test_command_line_runs_a_python_controller(tmp_path):
    """`lwrsim run FILE.toml` with controller.type = "python", as a user would; a
    controller that raises exits with status 2 and the time and traceback."""
    import subprocess
    import sys

    shutil.copy(EXAMPLES / "pd_gravity.py", tmp_path / "pd_gravity.py")
    shutil.copy(EXAMPLES / "pd_gravity.toml", tmp_path / "pd_gravity.toml")
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "lwrsim.cli",
            "run",
            str(tmp_path / "pd_gravity.toml"),
            "--out",
            str(out),
            "--no-figures",
            "--set",
            "timing.duration=0.3",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert "q_sensed_A1" in header and "tau_s_sensed_A7" in header
    (tmp_path / "broken.py").write_text(
        "def command(t, m, ref):\n    if t > 0.1:\n        raise RuntimeError('sensor fusion diverged')\n"
        "    import numpy as np\n    return np.zeros(7)\n"
    )
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "lwrsim.cli",
            "run",
            str(tmp_path / "pd_gravity.toml"),
            "--no-figures",
            "--set",
            "controller.object=broken.py:command",
            "--set",
            "timing.duration=0.3",
            "--out",
            str(tmp_path / "broken"),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    # Running a scenario that names code says which code it loads, first.
    loading, rest = proc.stderr.split("\n", 1)
    assert loading == f"lwrsim: loading Python controller code: {tmp_path / 'broken.py'} (broken.py:command)"
    assert rest.startswith("lwrsim: error: at t = 0.101000 s: controller raised RuntimeError: sensor fusion diverged")
    assert "Traceback" in proc.stderr and "broken.py" in proc.stderr


def test_cartesian_impedance_example():
    """docs/examples/cartesian_impedance.py: Jᵀ-only, so it starts at the singular
    q = 0; the same on both plants; without friction it settles on X_d = DGM(q_d)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("cartesian_impedance_example", EXAMPLES / "cartesian_impedance.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)

    def tool_error(result):
        robot, q, q_d = result.robot, result.arrays["q"], result.arrays["q_d"]
        return np.array([np.linalg.norm(robot.dgm(a)[:3, 3] - robot.dgm(b)[:3, 3]) for a, b in zip(q[::25], q_d[::25])])

    runs = {
        p: lwrsim.run("joint", plant=p, controller=module.CartesianImpedance(), timing__duration=3.0)
        for p in ("analytic", "mujoco")
    }
    errors = {p: tool_error(r) for p, r in runs.items()}
    assert errors["analytic"].max() < 0.1
    np.testing.assert_allclose(errors["mujoco"], errors["analytic"], rtol=0, atol=2e-3)
    free = lwrsim.run(
        "joint", plant="analytic", controller=module.CartesianImpedance(), plant__friction=False, timing__settle=2.0
    )
    e = tool_error(free)
    assert e[-1] < 2e-3 and e[-1] < e.max() / 20
