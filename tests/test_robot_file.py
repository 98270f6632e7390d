"""Robot files: every kind of bad input is refused with an error that names the
file, the joint and the field; the built-in robots load and are consistent."""

from __future__ import annotations

import re

import numpy as np
import pytest

import lwrsim
from lwrsim import RobotFileError
from lwrsim.model.robot import _resolve


@pytest.fixture(scope="module")
def default_text() -> str:
    return _resolve(None).read_text()


def edit_joint(text: str, joint: int, key: str, new_line: str | None) -> str:
    """Replaces (or with None deletes) the first `key = ...` line of joint `joint`
    (1-based); with key None, appends new_line after the joint's `[joints.<table>]`
    header given as new_line's first part 'table|line'."""
    head, *joints = text.split("[[joints]]")
    chunk = joints[joint - 1]
    if key is None:
        table, line = new_line.split("|")
        chunk = chunk.replace(f"[joints.{table}]\n", f"[joints.{table}]\n{line}\n", 1)
    else:
        pattern = re.compile(rf"^{re.escape(key)} = .*$\n", re.M)
        assert pattern.search(chunk), f"joint {joint} has no {key} line"
        chunk = pattern.sub("" if new_line is None else new_line + "\n", chunk, count=1)
    joints[joint - 1] = chunk
    return "[[joints]]".join([head, *joints])


def refused(tmp_path, text: str, *fragments: str) -> str:
    path = tmp_path / "arm.toml"
    path.write_text(text)
    with pytest.raises(RobotFileError) as err:
        lwrsim.Robot.load(path)
    msg = str(err.value)
    assert str(path) in msg, msg
    for f in fragments:
        assert f in msg, f"{f!r} not in: {msg}"
    return msg


# (joint, key to replace (None: insert), new line (None: delete), fragments the message must hold)
CASES = {
    "missing field": (3, "d", None, ["joint 3 (A3)", "mdh.d", "missing"]),
    "missing parameter": (5, "ZZ", None, ["joint 5 (A5)", "parameters.ZZ", "missing"]),
    "missing limit": (2, "tau_max", None, ["joint 2 (A2)", "limits.tau_max", "missing"]),
    "unknown field": (4, None, "mdh|beta = 1.0", ["joint 4 (A4)", "mdh.beta", "unknown field"]),
    "unknown parameter": (1, None, "parameters|Ixx = 1.0", ["joint 1 (A1)", "parameters.Ixx", "unknown field"]),
    "wrong type": (6, "M", 'M = "heavy"', ["joint 6 (A6)", "parameters.M", "expected a number", "str"]),
    "boolean for a number": (6, "d", "d = true", ["joint 6 (A6)", "mdh.d", "expected a number"]),
    "bad sigma": (2, "sigma", "sigma = 2", ["joint 2 (A2)", "mdh.sigma", "0 (revolute) or 1 (prismatic)"]),
    "nan": (2, "MX", "MX = nan", ["joint 2 (A2)", "parameters.MX", "finite"]),
    "inf": (7, "Fvl", "Fvl = inf", ["joint 7 (A7)", "parameters.Fvl", "finite"]),
    "inf limit": (7, "tau_max", "tau_max = -inf", ["joint 7 (A7)", "limits.tau_max", "finite"]),
    "zero mass": (4, "M", "M = 0.0", ["joint 4 (A4)", "parameters.M", "mass must be > 0"]),
    "negative mass": (4, "M", "M = -2.0", ["joint 4 (A4)", "parameters.M", "mass must be > 0"]),
    "inertia not positive definite": (3, "XX", "XX = -0.1", ["joint 3 (A3)", "parameters", "not positive definite"]),
    "triangle inequality": (3, "ZZ", "ZZ = 1.0", ["joint 3 (A3)", "parameters", "triangle inequality"]),
    "negative viscous friction": (5, "Fvm", "Fvm = -1.0", ["joint 5 (A5)", "parameters.Fvm", ">= 0"]),
    "negative Coulomb friction": (5, "Fcl", "Fcl = -0.1", ["joint 5 (A5)", "parameters.Fcl", ">= 0"]),
    "negative drive inertia": (1, "Ia", "Ia = -3.0", ["joint 1 (A1)", "parameters.Ia", ">= 0"]),
    "zero torque limit": (2, "tau_max", "tau_max = 0", ["joint 2 (A2)", "limits.tau_max", "> 0"]),
    "negative velocity limit": (
        2,
        "qd_max_deg_s",
        "qd_max_deg_s = -110",
        ["joint 2 (A2)", "limits.qd_max_deg_s", "> 0, got -110"],
    ),
    "negative acceleration limit": (2, None, "limits|qdd_max = -1.0", ["joint 2 (A2)", "limits.qdd_max", "> 0"]),
    "inverted position limits": (
        1,
        "q_min_deg",
        "q_min_deg = 175",
        ["joint 1 (A1)", "limits.q_min", "inverted", "q_min_deg = 175"],
    ),
    "empty position range": (
        1,
        "q_min_deg",
        "q_min_deg = 170",
        ["joint 1 (A1)", "limits.q_min", "inverted", "q_min_deg = 170 >= q_max_deg = 170"],
    ),
    "both alpha and alpha_deg": (3, None, "mdh|alpha = -1.5707963", ["joint 3 (A3)", "mdh.alpha", "not both"]),
    "both q_max and q_max_deg": (3, None, "limits|q_max = 2.9", ["joint 3 (A3)", "limits.q_max", "not both"]),
}


@pytest.mark.parametrize("case", CASES)
def test_bad_field_is_refused_naming_file_joint_field(tmp_path, default_text, case):
    joint, key, line, fragments = CASES[case]
    refused(tmp_path, edit_joint(default_text, joint, key, line), *fragments)


def test_deg_field_on_prismatic_joint(tmp_path, default_text):
    # A prismatic joint's limits are in m: degrees make no sense there.
    text = edit_joint(default_text, 7, "sigma", "sigma = 1")
    refused(tmp_path, text, "joint 7 (A7)", "limits.q_min_deg", "unknown field")


def test_bad_toml_syntax(tmp_path, default_text):
    refused(tmp_path, default_text.replace("M = ", "M == ", 1), "not valid TOML")


def test_top_level_problems(tmp_path, default_text):
    refused(tmp_path, default_text.replace('name = "kuka_lwr4"', 'nom = "kuka_lwr4"'), "field 'nom'", "unknown field")
    refused(
        tmp_path,
        default_text.replace("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, -9.81]"),
        "field 'gravity'",
        "3 numbers",
    )
    refused(tmp_path, default_text.split("[[joints]]")[0], "field 'joints'", "missing")
    refused(
        tmp_path, default_text.replace("[base]\n", "[base]\nbryant = [0.0, 0.0, 0.0]\n", 1), "base.bryant", "not both"
    )
    refused(tmp_path, default_text.replace('name = "A5"', 'name = "A4"'), "joint names must be unique")


def test_unknown_robot_name_and_missing_file(tmp_path):
    with pytest.raises(RobotFileError, match="unknown robot 'no_such_arm'.*kuka_lwr4"):
        lwrsim.Robot.load("no_such_arm")
    missing = tmp_path / "missing.toml"
    with pytest.raises(RobotFileError, match=re.escape(str(missing))):
        lwrsim.Robot.load(missing)


def test_with_parameters_refuses_inconsistent_sets(lwr4):
    chi = lwr4.parameters()
    bad = chi.copy()
    bad[17 * 2 + 13] = 0.0  # M3
    with pytest.raises(ValueError, match=r"joint 3 \(A3\).*mass must be > 0"):
        lwr4.with_parameters(bad)
    lwr4.with_parameters(bad, check_consistency=False)  # allowed on request (regressor columns)
    nan = chi.copy()
    nan[5] = np.nan
    with pytest.raises(ValueError, match="XY1"):
        lwr4.with_parameters(nan, check_consistency=False)
    with pytest.raises(ValueError, match="119"):
        lwr4.with_parameters(chi[:-1])


LWR_MDH = np.array(
    [  # docs/model.md §2: sigma, alpha, d, theta_offset, r
        [0, 0, 0, 0, 0],
        [0, np.pi / 2, 0, 0, 0],
        [0, -np.pi / 2, 0, 0, 0.40],
        [0, -np.pi / 2, 0, 0, 0],
        [0, np.pi / 2, 0, 0, 0.39],
        [0, np.pi / 2, 0, 0, 0],
        [0, -np.pi / 2, 0, 0, 0],
    ]
)


@pytest.mark.parametrize("name", ["kuka_lwr4", "kuka_lwr4_cad"])
def test_builtin_robots_load_and_are_consistent(name):
    assert name in lwrsim.builtin_robots()
    robot = lwrsim.Robot.load(name)
    assert robot.name == name and robot.dof == 7
    assert robot.joint_names == [f"A{j}" for j in range(1, 8)]
    np.testing.assert_allclose(robot.mdh, LWR_MDH, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(robot.gravity_vector, [0, 0, -9.81])
    for j, c in enumerate(robot.consistency()):
        assert c.consistent, f"{name} link {j + 1}: {c.problem()}"
    # The LWR4+ datasheet limits.
    np.testing.assert_allclose(np.degrees(robot.q_max), [170, 120, 170, 120, 170, 120, 170])
    np.testing.assert_allclose(robot.tau_max, [176, 176, 100, 100, 100, 38, 38])
    assert np.all(robot.q_min == -robot.q_max) and np.all(robot.qd_max > 0)
    a = robot.inertia(np.zeros(7))
    assert np.linalg.eigvalsh(a)[0] > 0


def test_radian_and_degree_fields_agree(tmp_path, default_text):
    # alpha_deg = -90 and alpha = -π/2 (and theta_offset_deg vs theta_offset) are
    # the same robot; a theta offset turns the DGM as q would.
    text = edit_joint(default_text, 3, "alpha_deg", f"alpha = {-np.pi / 2!r}")
    text = edit_joint(text, 4, "theta_offset", "theta_offset_deg = 30")
    path = tmp_path / "arm.toml"
    path.write_text(text)
    robot, ref = lwrsim.Robot.load(path), lwrsim.Robot.load()
    q = ref.random_configurations(20, np.random.default_rng(0))
    for qk in q:
        shifted = qk.copy()
        shifted[3] += np.radians(30)
        np.testing.assert_allclose(robot.dgm(qk), ref.dgm(shifted), rtol=0, atol=1e-15)
