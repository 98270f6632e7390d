"""Scenario files: each kind of mistake is refused before anything runs, with a
message naming the file and the field; defaults are filled in; overrides work."""

import copy
import math

import numpy as np
import pytest

import lwrsim
from lwrsim.scenario import Scenario, ScenarioError, ctc_spectral_radius, pid_spectral_radius

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

from importlib import resources


def builtin_doc(name):
    path = resources.files("lwrsim") / "data" / "scenarios" / f"{name}.toml"
    return tomllib.loads(path.read_text())


def check(doc):
    return Scenario.from_dict(doc, source="test.toml")


def assert_refused(doc, words):
    """The scenario is refused with a message naming the file and holding every word."""
    with pytest.raises(ScenarioError) as info:
        check(doc)
    message = str(info.value)
    assert message.startswith("test.toml"), message
    for w in words:
        assert w in message, f"{w!r} not in {message!r}"


@pytest.mark.parametrize("name", lwrsim.builtin_scenarios())
def test_builtins_load_and_resolve(name):
    sc = Scenario.load(name)
    r = sc.resolved
    assert r["name"] == name
    # Every section is present with its defaults filled in, in SI units.
    for section in ("robot", "plant", "timing", "reference", "controller", "model_error", "output"):
        assert section in r
    assert r["plant"]["integrator"] in ("time_stepping", "rk4", "implicitfast", "implicit", "euler")
    assert r["timing"]["ts"] > 0
    # A resolved scenario is itself a valid scenario, and resolves to itself.
    again = Scenario.from_dict(copy.deepcopy(r))
    assert again.resolved == r


def test_degrees_become_radians():
    r = Scenario.load("joint").resolved["reference"]
    doc = builtin_doc("joint")["reference"]
    np.testing.assert_allclose(r["points"], np.radians(doc["points_deg"]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(r["qd_max"], [math.radians(doc["qd_max_deg_s"])] * 7)


MISTAKES = [
    # (edit of the joint scenario, words the message must contain)
    (lambda d: d.update(bogus=1), ["'bogus'", "unknown section"]),
    (lambda d: d["plant"].update(tpye="mujoco"), ["plant.tpye", "unknown field"]),
    (lambda d: d["plant"].update(type="adams"), ["plant.type", "'analytic'"]),
    (lambda d: d["plant"].update(integrator="time_stepping"), ["plant.integrator", "implicitfast"]),
    (lambda d: d["plant"].update(friction_solref=[0.0005, 1.0]), ["plant.friction_solref", ">= 2 MuJoCo steps"]),
    (lambda d: d["plant"].update(friction_solimp=[0.99, 0.9, 0.001]), ["plant.friction_solimp", "d0 <= d_width"]),
    (lambda d: d["plant"].update(type="analytic"), ["plant.friction_solref", "only for the mujoco plant"]),
    (lambda d: d["plant"].update(substeps=0), ["plant.substeps", ">= 1"]),
    (lambda d: d["plant"].update(substeps=1.5), ["plant.substeps", "integer"]),
    (lambda d: d["plant"].update(friction="yes"), ["plant.friction", "true or false"]),
    (lambda d: d["timing"].update(ts=0.0), ["timing.ts", "> 0"]),
    (lambda d: d["timing"].update(ts="1ms"), ["timing.ts", "finite number"]),
    (lambda d: d["timing"].update(ts=float("nan")), ["timing.ts", "finite number"]),
    (lambda d: d["timing"].update(delay_samples=-1), ["timing.delay_samples", ">= 0"]),
    (lambda d: d["reference"].update(type="spline"), ["reference.type"]),
    (lambda d: d["reference"].pop("points_deg"), ["reference.points", "missing"]),
    (lambda d: d["reference"].update(points_deg=[[0] * 7]), ["reference.points_deg", "at least 2"]),
    (lambda d: d["reference"]["points_deg"].__setitem__(1, [0] * 6), ["point 2", "7 joint values"]),
    (
        lambda d: d["reference"]["points_deg"][1].__setitem__(3, 150),
        ["point 2, joint 4 (A4)", "outside the joint limits"],
    ),
    (lambda d: d["reference"]["points_deg"][2].__setitem__(0, "x"), ["point 3, joint 1", "finite number"]),
    (lambda d: d["reference"].update(qd_max_deg_s=0), ["reference.qd_max_deg_s", "must be > 0"]),
    (lambda d: d["reference"].update(qd_max_deg_s=[60] * 6), ["reference.qd_max_deg_s", "list of 7"]),
    (lambda d: d["reference"].update(qd_max_deg_s=500), ["reference.qd_max", "exceeds the robot's velocity limit"]),
    (lambda d: d["reference"].update(qd_max=1.0), ["reference.qd_max", "not both"]),
    (lambda d: d["reference"].pop("qdd_max_deg_s2"), ["reference.qdd_max", "no acceleration limits"]),
    (lambda d: d["reference"].update(dwell=-1), ["reference.dwell", ">= 0"]),
    (lambda d: d["controller"].update(type="lqr"), ["controller.type", "'pid'"]),
    (lambda d: d["controller"].update(omega=-3), ["controller.omega", "must be > 0"]),
    (lambda d: d["controller"].update(kp=100.0), ["controller.omega", "not both"]),
    (lambda d: d["controller"].update(ki=1.0), ["controller.ki", "not a computed-torque field"]),
    (lambda d: d["controller"].update(friction="sometimes"), ["controller.friction", "'model'"]),
    (lambda d: d["controller"].update(omega=900.0), ["controller.omega", "unstable", "spectral radius"]),
    (lambda d: d["robot"].update(name="no_such_robot"), ["robot.name", "unknown robot"]),
    (lambda d: d.update(model_error={"scale": 0}), ["model_error.scale", "> 0"]),
    (lambda d: d.update(output={"figures": 1}), ["output.figures", "true or false"]),
    (lambda d: d.pop("name"), ["'name'", "missing"]),
]


@pytest.mark.parametrize("edit, words", MISTAKES, ids=[w[0] for _, w in MISTAKES])
def test_each_mistake_has_its_own_error(edit, words):
    doc = builtin_doc("joint")
    edit(doc)
    assert_refused(doc, words)


PID_MISTAKES = [
    (lambda c: c.update(kd=[5000] * 7), ["unstable", "joint 1 (A1)"]),
    (lambda c: c.update(kp=-1), ["controller.kp", ">= 0"]),
    (lambda c: c.update(fc=600.0), ["controller.fc", "Nyquist"]),
    (lambda c: c.update(omega=30.0), ["controller.omega", "not a PID field"]),
    (lambda c: c.pop("ki"), ["controller.ki", "missing"]),
]


@pytest.mark.parametrize("edit, words", PID_MISTAKES, ids=[w[0] for _, w in PID_MISTAKES])
def test_pid_mistakes(edit, words):
    doc = builtin_doc("validate")
    edit(doc["controller"])
    assert_refused(doc, words)


def test_bad_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\n[plant\n")
    with pytest.raises(ScenarioError, match="bad.toml: not valid TOML"):
        Scenario.load(bad)
    with pytest.raises(ScenarioError, match="no such scenario file"):
        Scenario.load(tmp_path / "missing.toml")
    with pytest.raises(ScenarioError, match="unknown scenario 'nope'"):
        Scenario.load("nope")


def test_robot_path_relative_to_scenario(tmp_path):
    src = resources.files("lwrsim") / "data" / "robots" / "kuka_lwr4.toml"
    (tmp_path / "arm.toml").write_text(src.read_text().replace('name = "kuka_lwr4"', 'name = "my_arm"'))
    doc = builtin_doc("joint")
    doc["robot"]["name"] = "arm.toml"
    path = tmp_path / "exp.toml"
    import tomli_w

    path.write_text(tomli_w.dumps(doc))
    assert Scenario.load(path).robot().name == "my_arm"


def test_a_repeated_check_is_the_same_check_until_a_robot_file_changes(tmp_path):
    """A document checked again (every run checks its scenario twice) is answered from
    the checks already made while the robot files it reads are unchanged: each load
    gets its own copy of the resolved document, an edited robot file is read again,
    and a deleted one is reported as the full check reports it."""
    import os

    import tomli_w

    src = resources.files("lwrsim") / "data" / "robots" / "kuka_lwr4.toml"
    arm = tmp_path / "arm.toml"
    arm.write_text(src.read_text().replace('name = "kuka_lwr4"', 'name = "arm_a"'))
    doc = builtin_doc("joint")
    doc["robot"]["name"] = "arm.toml"
    path = tmp_path / "exp.toml"
    path.write_text(tomli_w.dumps(doc))
    first, again = Scenario.load(path), Scenario.load(path)
    assert first.resolved == again.resolved and again.robot() is first.robot()
    first.resolved["timing"]["ts"] = 0.5  # a copy of its own: the next load is not changed
    assert Scenario.load(path)["timing"]["ts"] == again["timing"]["ts"] != 0.5
    # The robot file edited (another name, another size): the scenario reads the new robot.
    arm.write_text(src.read_text().replace('name = "kuka_lwr4"', 'name = "arm_bb"'))
    st = arm.stat()
    os.utime(arm, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    assert Scenario.load(path).robot().name == "arm_bb"
    arm.unlink()
    with pytest.raises(ScenarioError, match="robot.name"):
        Scenario.load(path)


def test_overrides():
    sc = Scenario.load("joint")
    s2 = sc.with_settings({"controller.omega": 20, "plant.type": "mujoco", "reference.qd_max": 0.5})
    assert s2["controller"]["omega"] == [20.0] * 7
    assert s2["plant"]["type"] == "mujoco"
    assert s2["plant"]["integrator"] == "implicitfast"  # the new plant's default
    assert s2["reference"]["qd_max"] == [0.5] * 7
    # Gains given directly replace omega and zeta.
    s3 = sc.with_settings({"controller.kp": 400, "controller.kv": 40})
    assert "omega" not in s3["controller"] and s3["controller"]["kp"] == [400.0] * 7
    with pytest.raises(ScenarioError, match="section.field"):
        sc.with_settings({"omega": 3})
    with pytest.raises(ScenarioError, match="controller.omega"):
        sc.with_settings({"controller.omega": "fast"})


def test_model_error_and_friction_switch():
    sc = Scenario.load("joint").with_settings(
        {"model_error.robot": "kuka_lwr4_cad", "model_error.scale": 1.1, "plant.friction": False}
    )
    plant_robot = sc.robot()
    chi = plant_robot.parameters().reshape(7, 17)
    assert np.all(chi[:, [1, 2, 14, 15]] == 0.0)
    model = sc.controller_model(plant_robot)
    cad = lwrsim.Robot.load("kuka_lwr4_cad").without_friction()
    np.testing.assert_allclose(model.parameters(), 1.1 * cad.parameters())


def test_ctc_spectral_radius_matches_continuous_limit():
    # For small omega*Ts the sampled poles approach exp(s Ts), s the continuous poles
    # of e'' + Kv e' + Kp e = 0 (zeta = 2: distinct real poles), an independent closed
    # form; the discretisation error is of order (omega Ts)^2.
    for omega in (5.0, 20.0):
        ts, zeta = 1e-4, 2.0
        s = -omega * (zeta - math.sqrt(zeta**2 - 1))
        rho = ctc_spectral_radius(omega**2, 2 * zeta * omega, ts, 0)
        assert abs(rho - math.exp(s * ts)) < (omega * ts) ** 2
    # Undamped gains sit on the unit circle at zero delay; any delay makes them unstable.
    assert ctc_spectral_radius(100.0, 1e-9, 1e-3, 1) > 1.0


def test_pid_spectral_radius_pd_limit():
    # PD on an inertia m, no delay, small Ts: poles near the continuous ones
    # s = (-kd ± sqrt(kd^2 - 4 m kp)) / 2m, sampled as exp(s Ts).
    m, kp, kd, ts = 2.0, 800.0, 120.0, 1e-4  # distinct real poles
    s = np.roots([m, kd, kp])
    expected = max(abs(np.exp(s * ts)))
    assert abs(pid_spectral_radius(kp, 0.0, kd, m, ts, 0) - expected) < (kd / m * ts) ** 2
    # Integral action adds a slow pole but keeps a well-tuned loop stable.
    assert pid_spectral_radius(kp, 4 * kp, kd, m, ts, 1) < 1.0


CARTESIAN_MISTAKES = [
    (lambda r: r.pop("seed_deg"), ["reference.seed", "missing"]),
    (lambda r: r.update(seed_deg=[0, -30, 0, 150, 0, -45, 0]), ["seed, joint 4 (A4)", "outside the joint limits"]),
    (lambda r: r.pop("positions"), ["reference.positions", "missing"]),
    (lambda r: r["orientations_deg"].pop(), ["reference.orientations_deg", "one per position"]),
    (lambda r: r["positions"].__setitem__(1, [0.4, 0.2]), ["position 2", "3 values"]),
    (lambda r: r.update(orientation="euler"), ["reference.orientation", "'geodesic'"]),
    (lambda r: r.update(v_max=-0.1), ["reference.v_max", "coordinate 1", "> 0"]),
    (lambda r: r.pop("wd_max_deg_s2"), ["reference.wd_max", "missing"]),
    (lambda r: r.pop("joint_qdd_max_deg_s2"), ["reference.joint_qdd_max", "no acceleration limits"]),
    (lambda r: r["positions"].__setitem__(2, [0.9, 0.0, 0.3]), ["position 3", "out of reach", "0.7900 m"]),
    (lambda r: r.update(points_deg=[[0] * 7, [1] * 7]), ["reference.points_deg", "unknown field"]),
]


@pytest.mark.parametrize("edit, words", CARTESIAN_MISTAKES, ids=[w[0] for _, w in CARTESIAN_MISTAKES])
def test_cartesian_mistakes(edit, words):
    doc = builtin_doc("cartesian")
    edit(doc["reference"])
    assert_refused(doc, words)
