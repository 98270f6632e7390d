"""The default model against a real KUKA LWR4+ (IIT Genova, FloBaRoID data set,
tests/data/README.md): link-side IDM on the measured motion vs the joint torque
sensors."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import DATA, IDX

# RMS of measured minus predicted torque per joint A1..A7 (N·m), every second
# sample from sample 500 on (the table of tests/data/README.md).
TABLE = {
    "measured": [1.35, 26.39, 3.11, 10.51, 1.05, 0.65, 0.26],
    "rigid body only": [1.36, 0.78, 0.58, 0.83, 1.32, 0.68, 0.26],
    "default link side": [0.95, 0.81, 0.25, 0.50, 0.69, 0.62, 0.24],
}


@pytest.fixture(scope="module")
def measured():
    d = np.load(DATA / "lwr4plus_hw_measurements_1.npz")
    s = slice(500, None, 2)
    return d["positions"][s], d["velocities"][s], d["accelerations"][s], d["torques"][s]


def rms(x):
    return np.sqrt(np.mean(x**2, axis=0))


@pytest.mark.parametrize("model", ["rigid body only", "default link side"])
def test_link_side_idm_predicts_measured_torques(lwr4, measured, model):
    # The table's figures to within 10 % per joint: the data and the parameters are
    # fixed, so a larger change means the model changed (a sign, a frame, an
    # inertia term), while 10 % leaves room for rounding in the published figures
    # (two decimals: 0.24 ± 0.005 is 2 %).
    q, qd, qdd, tau = measured
    robot = lwr4
    if model == "rigid body only":
        p = robot.parameters().reshape(7, 17).copy()
        for key in ("Fvl", "Fcl", "offl"):
            p[:, IDX[key]] = 0.0
        robot = robot.with_parameters(p.ravel())
    np.testing.assert_allclose(rms(tau), TABLE["measured"], rtol=0.01, atol=0.005)
    err = rms(tau - robot.idm_batch(q, qd, qdd, side="link"))
    np.testing.assert_allclose(err, TABLE[model], rtol=0.10)
    # And the model explains the torque: on the joints that carry load (A2, A4)
    # the residual is under a tenth of the signal.
    assert np.all(err[[1, 3]] < 0.1 * rms(tau)[[1, 3]])
