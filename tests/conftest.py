"""Shared fixtures: the default robot, random physically consistent robots and
states, and Pinocchio models of them (the independent reference)."""

from __future__ import annotations

import os

# The matrices here are small (at most a few thousand by 119): BLAS threads only
# contend with each other on a busy machine.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import copy  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import lwrsim  # noqa: E402
from lwrsim.model.robot import PARAM_NAMES  # noqa: E402
from lwrsim.tomlread import tomllib  # noqa: E402

DATA = Path(__file__).parent / "data"
IDX = {name: k for k, name in enumerate(PARAM_NAMES)}


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q


def random_link(rng: np.random.Generator) -> dict[str, float]:
    """17 physically consistent standard parameters: principal moments
    (y+z, x+z, x+y) of positive x, y, z meet the triangle inequality strictly; the
    tensor is turned at random and moved from the centre of mass to O_j."""
    m = rng.uniform(0.5, 5.0)
    c = rng.uniform(-0.2, 0.2, 3)
    x, y, z = rng.uniform(0.001, 0.05, 3)
    r = random_rotation(rng)
    i_c = r @ np.diag([y + z, x + z, x + y]) @ r.T
    j_o = i_c + m * (c @ c * np.eye(3) - np.outer(c, c))
    return {
        "Ia": rng.uniform(0.0, 3.0),
        "Fvm": rng.uniform(0.0, 10.0),
        "Fcm": rng.uniform(0.0, 10.0),
        "offm": rng.uniform(-1.0, 1.0),
        "XX": j_o[0, 0],
        "XY": j_o[0, 1],
        "XZ": j_o[0, 2],
        "YY": j_o[1, 1],
        "YZ": j_o[1, 2],
        "ZZ": j_o[2, 2],
        "MX": m * c[0],
        "MY": m * c[1],
        "MZ": m * c[2],
        "M": m,
        "Fvl": rng.uniform(0.0, 2.0),
        "Fcl": rng.uniform(0.0, 2.0),
        "offl": rng.uniform(-1.0, 1.0),
    }


def random_robot_doc(rng: np.random.Generator, n: int, prismatic: tuple[int, ...] = ()) -> dict:
    """A robot document (as a parsed robot file) with every MDH constant non-zero,
    the given joints prismatic, random base and tool and a tilted gravity."""
    joints = []
    for j in range(n):
        joints.append(
            {
                "name": f"j{j + 1}",
                "mdh": {
                    "sigma": int(j in prismatic),
                    "alpha": rng.uniform(-3, 3),
                    "d": rng.uniform(-0.3, 0.3),
                    "theta_offset": rng.uniform(-3, 3),
                    "r": rng.uniform(-0.3, 0.3),
                },
                "parameters": random_link(rng),
                "limits": {"q_min": -3.0, "q_max": 3.0, "qd_max": 3.0, "tau_max": 200.0},
            }
        )
    return {
        "name": f"random{n}",
        "gravity": [rng.uniform(-1, 1), rng.uniform(-1, 1), -9.81],
        "base": {"translation": rng.uniform(-0.5, 0.5, 3).tolist(), "bryant": rng.uniform(-3, 3, 3).tolist()},
        "tool": {"translation": rng.uniform(-0.3, 0.3, 3).tolist(), "bryant": rng.uniform(-3, 3, 3).tolist()},
        "joints": joints,
    }


def random_states(rng: np.random.Generator, robot, count: int):
    """q within the limits, q̇ and q̈ of the size an arm sees in motion."""
    q = robot.random_configurations(count, rng)
    qd = rng.normal(0.0, 1.0, (count, robot.dof))
    qdd = rng.normal(0.0, 3.0, (count, robot.dof))
    return q, qd, qdd


def friction_and_offsets(robot, qd, side: str = "motor", qdd=None) -> np.ndarray:
    """Closed form of everything the IDM adds to the rigid-body torque (docs/model.md §7):
    link side Fvl q̇ + Fcl sign q̇ + offl; motor side Fvl q̇ + Fcl sign q̇ + Ia q̈ +
    Fvm q̇ + Fcm sign q̇ + offm (without Ia q̈ when qdd is None)."""
    p = robot.parameters().reshape(robot.dof, 17)
    s = np.sign(qd)
    t = p[:, IDX["Fvl"]] * qd + p[:, IDX["Fcl"]] * s
    if side == "link":
        return t + p[:, IDX["offl"]]
    t = t + p[:, IDX["Fvm"]] * qd + p[:, IDX["Fcm"]] * s + p[:, IDX["offm"]]
    if qdd is not None:
        t = t + p[:, IDX["Ia"]] * qdd
    return t


def without_friction(robot):
    """The same robot with friction and offsets set to zero."""
    p = robot.parameters().reshape(robot.dof, 17).copy()
    for key in ("Fvm", "Fcm", "offm", "Fvl", "Fcl", "offl"):
        p[:, IDX[key]] = 0.0
    return robot.with_parameters(p.ravel())


@pytest.fixture(scope="session")
def lwr4():
    return lwrsim.Robot.load()


@pytest.fixture(scope="session")
def default_doc() -> dict:
    path = Path(lwrsim.model.robot._resolve(None))
    return tomllib.loads(path.read_text())


@pytest.fixture(scope="session")
def robots(lwr4, default_doc):
    """The LWR with its default parameters and three random consistent parameter
    sets; random chains with prismatic joints, non-trivial MDH constants and
    base/tool, and joint counts other than 7."""
    rng = np.random.default_rng(2024)
    out = {"lwr4": lwr4}
    for k in range(3):
        doc = copy.deepcopy(default_doc)
        for jd in doc["joints"]:
            jd["parameters"] = random_link(rng)
        out[f"lwr4_random{k}"] = lwrsim.Robot.from_dict(doc, source=f"lwr4_random{k}")
    for n, prismatic in ((6, (2,)), (3, (0, 2)), (9, (8,)), (1, ())):
        out[f"random{n}"] = lwrsim.Robot.from_dict(random_robot_doc(rng, n, prismatic), source=f"random{n}")
    return out


@pytest.fixture(scope="session")
def pin_models(robots):
    from lwrsim.interop.pinocchio import to_pinocchio

    return {name: to_pinocchio(r) for name, r in robots.items()}


ROBOT_NAMES = ("lwr4", "lwr4_random0", "lwr4_random1", "lwr4_random2", "random6", "random3", "random9", "random1")


def pytest_generate_tests(metafunc):
    if "robot_name" in metafunc.fixturenames:
        metafunc.parametrize("robot_name", ROBOT_NAMES)
