"""The built-in identified LWR4+ (`kuka_lwr4_identified`): what the default
`lwrsim identify` gives on tests/data (re-identified here and compared with the
shipped file), loadable by name, shown by `lwrsim robot`, exported to URDF
(read back the same robot) and to MJCF (MuJoCo's inverse dynamics of the
exported model is the core's)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import DATA

import lwrsim
from lwrsim.identification import validation
from lwrsim.identification.procedure import Measurements, identify

NAME = "kuka_lwr4_identified"
REAL = DATA / "lwr4plus_hw_measurements_1.npz"


@pytest.fixture(scope="module")
def shipped():
    return lwrsim.Robot.load(NAME)


def test_builtin_identified_robot_loads_by_name(shipped):
    assert NAME in lwrsim.builtin_robots()
    assert shipped.name == NAME and shipped.dof == 7
    assert all(c.consistent for c in shipped.consistency())
    apriori = lwrsim.Robot.load()
    # Geometry, limits and gravity are the a-priori robot's: only the dynamic
    # parameters were identified.
    np.testing.assert_array_equal(shipped.mdh, apriori.mdh)
    for key in ("q_min", "q_max", "qd_max", "tau_max", "gravity_vector"):
        np.testing.assert_array_equal(getattr(shipped, key), getattr(apriori, key), err_msg=key)
    text = open(shipped.source).read()
    assert "Identified by `lwrsim identify`" in text and "slow->1.5x |qd|, identified" in text


def test_shipped_file_is_what_the_default_pipeline_gives(shipped):
    """Re-identified on every sample with the default: the shipped parameters
    within 5e-3 (relative, or absolute in SI units) and the torques on the
    recording, and on the same states twice as fast, within 1e-2 N·m. Not to
    rounding: parameters the data barely see (the prior holds them) move with
    the BLAS's kernel and thread count within the solver's tolerance. Measured
    on one machine across OpenBLAS's kernels (OPENBLAS_CORETYPE Haswell,
    SkylakeX, Sandybridge; 1 or 2 threads): Fcl of A2 0.2003-0.2015 and of A4
    1.0163-1.0178 (shipped 0.2000, 1.0183), the torques 0.9e-3-3.7e-3 N·m from
    the shipped model's. The file was written by `OPENBLAS_NUM_THREADS=1 lwrsim
    identify tests/data/lwr4plus_hw_measurements_1.npz --out DIR` (DIR/robot.toml)."""
    apriori = lwrsim.Robot.load()
    data = Measurements.load(REAL).select(start=500, step=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        ident = identify(
            apriori,
            data.q,
            data.qd,
            data.qdd,
            data.tau,
            train=np.ones(len(data), dtype=bool),
            method="consistent",
            **validation.DEFAULT,
        )
    np.testing.assert_allclose(ident.robot.parameters(), shipped.parameters(), rtol=5e-3, atol=5e-3)
    for speed in (1.0, 2.0):
        q, qd, qdd = data.q, speed * data.qd, speed**2 * data.qdd
        diff = shipped.idm_batch(q, qd, qdd, side="link") - ident.robot.idm_batch(q, qd, qdd, side="link")
        assert np.abs(diff).max() < 1e-2, (speed, np.abs(diff).max())


def test_lwrsim_robot_shows_it(capsys):
    from lwrsim.cli.app import main

    assert main(["robot", NAME]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{NAME}: kuka_lwr4 identified on lwr4plus_hw_measurements_1.npz")
    assert "Standard parameters" in out


def test_exported_to_urdf_and_read_back(shipped, tmp_path):
    path = shipped.save_urdf(tmp_path / "lwr_identified.urdf")
    back = lwrsim.Robot.from_urdf(path)
    np.testing.assert_allclose(back.parameters(), shipped.parameters(), rtol=1e-13, atol=1e-16)
    rng = np.random.default_rng(2)
    for q in shipped.random_configurations(5, rng):
        qd, qdd = rng.uniform(-1, 1, 7), rng.uniform(-2, 2, 7)
        np.testing.assert_allclose(
            back.idm(q, qd, qdd, side="link"), shipped.idm(q, qd, qdd, side="link"), rtol=1e-12, atol=1e-12
        )


def test_exported_to_mjcf_has_the_same_inverse_dynamics(shipped, tmp_path):
    mujoco = pytest.importorskip("mujoco", reason="MuJoCo is needed for the MJCF check")
    from lwrsim.plants.mujoco import load_model, write_mjcf

    assert write_mjcf(shipped, tmp_path / "lwr_identified.xml").is_file()
    rigid = shipped.without_friction()
    m = load_model(rigid, friction=False)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(4)
    for q in rigid.random_configurations(10, rng):
        qd, qdd = rng.uniform(-1, 1, 7), rng.uniform(-2, 2, 7)
        d.qpos[:], d.qvel[:], d.qacc[:] = q, qd, qdd
        mujoco.mj_inverse(m, d)
        tau = rigid.idm(q, qd, qdd)  # motor side: with the drive inertias, as MuJoCo's armature
        np.testing.assert_allclose(d.qfrc_inverse, tau, rtol=1e-9, atol=1e-9)
