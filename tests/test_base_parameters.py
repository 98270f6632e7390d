"""Base parameters (Gautier 1990): the regrouped model reproduces the torques on
states it was not computed from, its regressor has full column rank there, and
the count for a planar 2R arm is the textbook one."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_link, random_states

import lwrsim


def stacked(robot, states, side):
    q, qd, qdd = states
    return robot.regressor_batch(q, qd, qdd, side=side).reshape(-1, 17 * robot.dof)


@pytest.mark.parametrize("side", ["motor", "link"])
@pytest.mark.parametrize("name", ["lwr4", "random6"])
def test_base_model_reproduces_torques_on_fresh_states(robots, name, side):
    robot = robots[name]
    bp = robot.base_parameters(side=side, seed=0)
    chi = robot.parameters()
    chi_base = bp.K @ chi
    assert len(bp) == len(bp.names) == len(bp.regrouping) == bp.K.shape[0]
    fresh = random_states(np.random.default_rng(12345), robot, 60)
    w = stacked(robot, fresh, side)
    tau = robot.idm_batch(*fresh, side=side).ravel()
    # K holds products of lengths and ratios (1e-10 is where QR drops a dependent
    # column, and near-zero entries of beta are cut at 1e-10): 1e-9 relative.
    err = np.abs(w[:, bp.columns] @ chi_base - tau).max()
    assert err <= 1e-9 * np.abs(tau).max(), err
    # Full column rank on these states: smallest singular value of the column-
    # normalised base regressor well above rounding.
    wb = w[:, bp.columns]
    # No base column is zero to rounding (normalising such a column would make
    # noise look independent): each is a real fraction of the largest.
    norms = np.linalg.norm(wb, axis=0)
    assert norms.min() > 1e-6 * norms.max(), bp.names[int(np.argmin(norms))]
    s = np.linalg.svd(wb / norms, compute_uv=False)
    assert s[-1] > 1e-6 * s[0], (s[-1], s[0])
    # And the base set is maximal: any dropped column is a combination of the base.
    rest = np.setdiff1d(np.arange(17 * robot.dof), bp.columns)
    coef, *_ = np.linalg.lstsq(wb, w[:, rest], rcond=None)
    assert np.abs(wb @ coef - w[:, rest]).max() <= 1e-8 * max(np.abs(w).max(), 1.0)


def planar_2r(gravity):
    rng = np.random.default_rng(3)
    joint = lambda name, d: {  # noqa: E731 - a table builder, read as data
        "name": name,
        "mdh": {"sigma": 0, "alpha": 0.0, "d": d, "r": 0.0},
        "parameters": random_link(rng),
        "limits": {"q_min": -3.0, "q_max": 3.0, "qd_max": 3.0, "tau_max": 100.0},
    }
    return lwrsim.Robot.from_dict(
        {"name": "planar", "gravity": gravity, "joints": [joint("q1", 0.0), joint("q2", 0.5)]}
    )


@pytest.mark.parametrize(
    "gravity, motor, link",
    [
        # Gravity in the plane of motion: ZZ1R (with Ia1, M2 d2²), MX1R (with d2 M2),
        # MY1, ZZ2, MX2, MY2; plus Ia2 on the motor side; plus per joint one
        # viscous, one Coulomb and one offset parameter (motor and link terms share
        # a column on the motor side): 6 + 1 + 6 = 13 motor, 6 + 6 = 12 link.
        ([0.0, -9.81, 0.0], 13, 12),
        # Gravity along the axes: MX1, MY1 are lost: 4 + 1 + 6 = 11 motor, 10 link.
        ([0.0, 0.0, -9.81], 11, 10),
    ],
)
def test_planar_2r_count(gravity, motor, link):
    robot = planar_2r(gravity)
    assert len(robot.base_parameters(side="motor")) == motor
    assert len(robot.base_parameters(side="link")) == link
    names = robot.base_parameters(side="motor").names
    rigid = {n.rstrip("R") for n in names if n.rstrip("R")[:-1] in ("ZZ", "MX", "MY", "Ia")}
    expect = {"ZZ2", "MX2", "MY2", "Ia2"} | ({"MX1", "MY1"} if motor == 13 else set())
    assert expect <= rigid, names
