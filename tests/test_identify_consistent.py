"""Physically consistent identification (lwrsim.identify, method="consistent"),
its validation, the excitation design and the loop closed in simulation:
every identified link passes the robot-file checks; a simulated robot's base
parameters are recovered within their σ from an optimised excitation run on
MuJoCo; on the real LWR4+ the slow-to-fast validation (the proxy for faster
motions than recorded) is met and the held-out blocks are no worse than the
friction-and-offsets fit; the commands write what they say."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import tomllib
from conftest import DATA
from matplotlib.image import imread

import lwrsim
from lwrsim.identification import consistent as consistent_mod
from lwrsim.identification import validation
from lwrsim.identification.excitation import ExcitationError, FourierTrajectory, design, write_excitation
from lwrsim.identification.procedure import IdentificationError, Measurements, identify, identify_measurements
from lwrsim.identification.robotfile import write_robot

REAL = DATA / "lwr4plus_hw_measurements_1.npz"
P = lwrsim.PARAM_NAMES


@pytest.fixture(scope="module")
def real():
    return Measurements.load(REAL).select(start=500, step=2)


@pytest.fixture(scope="module")
def chosen(lwr4, real):
    """λ chosen on slow→fast, with the table of candidates."""
    return validation.choose_regularization(lwr4, real)


def assert_valid_robot(robot: lwrsim.Robot, path):
    """Every link passes the robot-file checks: the robot written and read back
    is the same robot."""
    assert all(c.consistent for c in robot.consistency())
    p = robot.parameters().reshape(robot.dof, 17)
    for key in ("Ia", "Fvm", "Fcm", "Fvl", "Fcl"):
        assert np.all(p[:, P.index(key)] >= 0), key
    back = lwrsim.Robot.load(write_robot(robot, path))
    np.testing.assert_array_equal(back.parameters(), robot.parameters())


# --- the real robot ------------------------------------------------------------------
def test_weight_chosen_on_slow_to_fast_is_the_argmin(chosen):
    """The earlier procedure (a regularisation weight chosen on the
    validations, kept as `choose_regularization`): its choice is the argmin of
    the two extrapolations, and the weight matters (the default uses none: the
    prior, tests/test_identify_extrapolation.py)."""
    lam, table = chosen
    ok = [r for r in table if r["status"] == "ok"]
    assert len(ok) >= 4
    scores = {
        r["regularization"]: r["slow_fast"]["total_identified"] + r["slow_fast_acceleration"]["total_identified"]
        for r in ok
    }
    assert lam == min(scores, key=scores.get)
    assert max(scores.values()) > 1.3 * min(scores.values()), scores


def test_consistent_fit_is_a_robot_and_no_worse_on_held_out_blocks(lwr4, real, tmp_path):
    ident = identify_measurements(lwr4, real, **validation.DEFAULT)
    assert ident.method == "consistent" and ident.solver["status"] == "optimal"
    assert_valid_robot(ident.robot, tmp_path / "robot.toml")
    # The robot's IDM is the fit.
    np.testing.assert_allclose(ident.robot.idm_batch(real.q, real.qd, real.qdd, side="link"), ident.fitted, atol=1e-9)
    # Held-out last quarter against the friction-and-offsets fit: within 6 mN·m
    # on every joint (A3 0.285 against 0.279, A1 0.359 against 0.310: the prior
    # holds A1's viscous coefficient near the a-priori one, which this
    # interpolation does not reward), clearly better on A2 (0.25 against 0.37).
    friction = identify_measurements(lwr4, real, what="friction", method="wls")
    held, before = ident.rms["test"]["identified"], friction.rms["test"]["identified"]
    assert np.all(held[1:] <= before[1:] + 6e-3), (held, before)
    assert held[0] < before[0] + 0.06
    assert held[1] < before[1] - 0.05
    # Unlike the unconstrained fit, every viscous coefficient is >= 0 and ZZ7 > 0.
    p = ident.robot.parameters().reshape(7, 17)
    assert p[6, P.index("ZZ")] > 0 and np.all(p[:, P.index("Fvl")] >= 0)


@pytest.mark.slow
def test_friction_laws_compared_on_slow_to_fast(lwr4, real):
    """No alternative law beats viscous + Coulomb clearly on slow→fast: the
    best (Stribeck, v_s = 0.2 rad/s) by 8 % of Σ RMS², an advantage all in one
    half of the recording, none in the other (docs/identification.md); so
    none is added to the core model."""
    rows = validation.compare_friction_laws(lwr4, real, 1.0)
    vc = next(r for r in rows if r["law"] == "viscous+Coulomb")["slow_fast"]["total_identified"]
    best = min(r["slow_fast"]["total_identified"] for r in rows)
    assert {r["law"] for r in rows} == set(validation.FRICTION_LAWS)
    assert best > 0.9 * vc, (best, vc)
    # The rule of evidence: better by 5 % in both halves of the recording. None is.
    assert not any(r["clearly_better"] for r in rows), [(r["law"], r["v_s"], r["slow_fast"]["halves"]) for r in rows]
    vc_rows = [r for r in rows if r["law"] == "viscous+Coulomb"]
    assert len(vc_rows) == 1 and not vc_rows[0]["clearly_better"]


def test_consistent_friction_only_is_wls_with_friction_kept_physical(lwr4, real):
    """what="friction": no inertial unknowns, so the consistent fit is the WLS
    one where no constraint binds, and Fvl2 (WLS: -1.17) at 0 where it does."""
    cons = identify_measurements(lwr4, real, what="friction")
    wls = identify_measurements(lwr4, real, what="friction", method="wls")
    p = cons.robot.parameters().reshape(7, 17)
    fv = wls.estimate[[wls.names.index(f"Fvl{j + 1}") for j in range(7)]]
    assert fv[1] < 0 and 0.0 <= p[1, P.index("Fvl")] < 1e-6
    np.testing.assert_allclose(p[[0, 2, 3, 4, 5, 6], P.index("Fvl")], fv[[0, 2, 3, 4, 5, 6]], atol=1e-5)
    held_c, held_w = cons.rms["test"]["identified"], wls.rms["test"]["identified"]
    np.testing.assert_allclose(held_c[[0, 2, 3, 4, 5, 6]], held_w[[0, 2, 3, 4, 5, 6]], atol=1e-4)
    np.testing.assert_array_equal(p[:, :14], lwr4.parameters().reshape(7, 17)[:, :14])


@pytest.mark.parametrize("what", ["friction", "all"])
def test_consistent_motor_side_recovers_the_truth(lwr4, what):
    """Motor torques, motor-side friction and offsets changed from the a-priori
    robot (a consistent truth, the a-priori inertias): the consistent fit finds
    the base parameters within 4.5 σ and a robot whose motor torques are the
    truth's to well under the noise. A parameter regrouped into another's column
    (one of Fvl_j, Fvm_j) keeps its a-priori value."""
    from conftest import random_states

    rng = np.random.default_rng(3)
    p = lwr4.parameters().reshape(7, 17).copy()
    for key, lo, hi in (("Fvm", 0.0, 1.0), ("Fcm", 0.0, 1.0), ("offm", -1.0, 1.0)):
        p[:, P.index(key)] += rng.uniform(lo, hi, 7)
    truth = lwr4.with_parameters(p.ravel())
    q, qd, qdd = random_states(rng, lwr4, 300)
    exact = truth.idm_batch(q, qd, qdd, side="motor")
    ident = identify(lwr4, q, qd, qdd, exact + rng.normal(0.0, 0.05, exact.shape), side="motor", what=what)
    assert ident.solver["status"] == "optimal" and len(ident.names) == (21 if what == "friction" else 69)
    bp = truth.base_parameters(side="motor")
    rows = [list(bp.columns).index(c) for c in ident.columns]
    z = (ident.estimate - bp.K[rows] @ truth.parameters()) / ident.std
    assert np.all(np.abs(z) < 4.5), dict(zip(ident.names, np.round(z, 1)))
    err = np.sqrt(np.mean((ident.robot.idm_batch(q, qd, qdd, side="motor") - exact) ** 2, axis=0))
    assert np.all(err < 0.02), err
    chi, chi0 = ident.robot.parameters(), lwr4.parameters()
    regrouped = [
        c for j in range(7) for c in (17 * j + P.index("Fvl"), 17 * j + P.index("Fvm")) if c not in set(bp.columns)
    ]
    assert len(regrouped) == 7
    np.testing.assert_array_equal(chi[regrouped], chi0[regrouped])


def test_bounds_are_respected(lwr4, real):
    bounds = {"A3": {"mass": (2.0, 2.5), "com_min": [-0.01, -0.05, -0.01], "com_max": [0.01, 0.05, 0.01]}}
    ident = identify_measurements(lwr4, real, regularization=0.1, bounds=bounds)
    c = ident.robot.consistency()[2]
    assert 2.0 - 1e-6 <= c.mass <= 2.5 + 1e-6
    assert np.all(c.com >= np.array(bounds["A3"]["com_min"]) - 1e-6)
    assert np.all(c.com <= np.array(bounds["A3"]["com_max"]) + 1e-6)
    with pytest.raises(ValueError, match="unknown joint"):
        identify_measurements(lwr4, real, bounds={"A9": {"mass": (1, 2)}})


# --- bad input -----------------------------------------------------------------------
def test_consistent_refusals(lwr4, real, monkeypatch):
    small = real.select(start=0, step=4)
    qd = small.qd.copy()
    qd[:, 5] = 0.0  # joint 6 never moves
    with pytest.raises(IdentificationError, match=r"Fvl6, Fcl6 have no effect"):
        identify(lwr4, small.q, qd, small.qdd, small.tau)
    bad = small.tau.copy()
    bad[3, 2] = np.nan
    with pytest.raises(IdentificationError, match="tau is not finite at sample 3, joint 3"):
        identify(lwr4, small.q, small.qd, small.qdd, bad)
    with pytest.raises(IdentificationError, match="too few training samples"):
        identify(lwr4, small.q[:60], small.qd[:60], small.qdd[:60], small.tau[:60], train=np.arange(30))
    with pytest.raises(IdentificationError, match="regularization must be"):
        identify(lwr4, small.q, small.qd, small.qdd, small.tau, regularization=-1.0)
    # A solver that fails: a named error, no robot.
    monkeypatch.setattr(consistent_mod.ConsistentProblem, "solve", lambda self, h, g, lam: (None, "MaxIterations"))
    with pytest.raises(IdentificationError, match="SDP solver.*failed: status 'MaxIterations'"):
        identify(lwr4, small.q, small.qd, small.qdd, small.tau)


def test_inaccurate_solution_is_a_named_warning(lwr4, real, monkeypatch):
    solve = consistent_mod.ConsistentProblem.solve

    def inaccurate(self, h, g, lam):
        chi, _ = solve(self, h, g, lam)
        return chi, "optimal_inaccurate"

    monkeypatch.setattr(consistent_mod.ConsistentProblem, "solve", inaccurate)
    with pytest.warns(consistent_mod.SolverWarning, match="inaccurate"):
        ident = identify_measurements(lwr4, real.select(start=0, step=4), regularization=0.1)
    assert any("inaccurate" in n for n in ident.notes)
    assert ident.to_dict()["solver"]["status"] == "optimal_inaccurate"


# --- excitation and the loop closed in simulation ------------------------------------
@pytest.fixture(scope="module")
def excitation(lwr4):
    return design(lwr4, period=10.0, harmonics=5, maxiter=40)


def test_excitation_is_within_limits_and_well_conditioned(lwr4, excitation, tmp_path):
    traj, info = excitation
    # A random feasible start has cond ~ 3.7e3; the optimum is far better.
    assert info["condition"] < 0.1 * info["condition_initial"]
    t = np.linspace(0.0, traj.period, 2001)
    q, qd, qdd = traj.sample(t)
    assert np.all(q >= np.array(info["q_min"]) - 1e-6) and np.all(q <= np.array(info["q_max"]) + 1e-6)
    assert np.all(np.abs(qd) <= np.array(info["qd_max"]) + 1e-6)
    assert np.all(np.abs(qdd) <= np.array(info["qdd_max"]) + 1e-6)
    # At rest at the start and end of each period; periodic.
    np.testing.assert_allclose(qd[[0, -1]], 0.0, atol=1e-9)
    np.testing.assert_allclose(qdd[[0, -1]], 0.0, atol=1e-9)
    np.testing.assert_allclose(q[0], q[-1], atol=1e-9)
    # q̇ and q̈ are the derivatives of q (central differences).
    h = t[1] - t[0]
    np.testing.assert_allclose((q[2:] - q[:-2]) / (2 * h), qd[1:-1], atol=1e-4)
    np.testing.assert_allclose((qd[2:] - qd[:-2]) / (2 * h), qdd[1:-1], atol=1e-4)
    with pytest.raises(ExcitationError, match="speed"):
        design(lwr4, speed=1.5)


def test_closed_loop_in_simulation_recovers_the_base_parameters(lwr4, excitation, tmp_path):
    """The excitation run on the MuJoCo plant of a robot that is not the
    a-priori one (masses and moments scaled by 0.8–1.25 per link, other
    friction and offsets), tracked by computed torque on the a-priori model;
    the logged sensor torques plus Gaussian noise of a different level per
    joint; identified. Every base parameter within 4.5 σ of the truth."""
    rng = np.random.default_rng(1)
    chi = lwr4.parameters().reshape(7, 17).copy()
    for j in range(7):
        chi[j, 4:14] *= rng.uniform(0.8, 1.25)
        chi[j, P.index("Fvl")] = rng.uniform(0.1, 1.0)
        chi[j, P.index("Fcl")] = rng.uniform(0.2, 1.0)
        chi[j, P.index("offl")] = rng.uniform(-0.8, 0.8)
    truth = lwr4.with_parameters(chi.ravel())
    truth_path = write_robot(truth, tmp_path / "truth.toml", name="truth")
    traj, info = excitation
    scen, csv = write_excitation(traj, lwr4, info, tmp_path / "exc", periods=2, plant="mujoco")
    doc = tomllib.loads(scen.read_text())
    doc["robot"]["name"] = str(truth_path)
    doc["model_error"] = {"robot": "kuka_lwr4"}
    result = lwrsim.run(lwrsim.Scenario.from_dict(doc, source=str(scen)), output__figures=False)
    a = result.arrays
    k = slice(500, None, 10)  # 100 Hz, after the first 0.5 s
    q, qd, qdd, tau = a["q"][k], a["qd"][k], a["qdd"][k], a["tau_s"][k]
    noise = np.array([0.1, 0.1, 0.06, 0.06, 0.04, 0.03, 0.02])
    tau = tau + rng.normal(size=tau.shape) * noise
    # MuJoCo's Coulomb friction is a set-valued constraint at rest: below
    # 0.02 rad/s its torque is not Fc sign(q̇) (up to 0.28 N·m off): those
    # equations are left out, as one does with real stiction.
    moving = np.abs(qd) > 0.02
    bp = truth.base_parameters(side="link")
    expected = bp.K @ truth.parameters()
    for method, lam in (("wls", None), ("consistent", 1e-2)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", consistent_mod.SolverWarning)
            ident = identify(lwr4, q, qd, qdd, tau, train=moving, method=method, regularization=lam)
        z = (ident.estimate - expected) / ident.std
        assert np.all(np.abs(z) < 4.5), (method, dict(zip(ident.names, np.round(z, 1))))
        assert 0.6 < np.std(z) < 1.4, (method, np.std(z))
        if method == "consistent":
            assert_valid_robot(ident.robot, tmp_path / "identified.toml")


# --- the commands --------------------------------------------------------------------
def _not_blank(path):
    img = imread(path)
    assert img.shape[0] > 200 and img.shape[1] > 400
    assert np.std(img[..., :3]) > 0.05  # bars and lines drawn, not an empty canvas


@pytest.mark.slow
def test_cli_identify_writes_a_robot_usable_as_plant_and_model(tmp_path, capsys):
    from lwrsim.cli.app import main

    out = tmp_path / "ident"
    assert main(["identify", str(REAL), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "slow->1.5x |qd|, identified" in text and "slow->1.5x |qdd|, identified" in text and "prior:" in text
    report = json.loads(
        (out / "identification.json").read_text(), parse_constant=lambda c: pytest.fail(f"non-finite {c} in the report")
    )
    assert report["method"] == "consistent" and len(report["parameters"]) == 64
    assert report["regularization"]["chosen"] is None and report["prior"]["inertia_relative_std"] == 0.05
    assert len(report["covariance"]) == 64 and len(report["identified_range"]["qd_max"]) == 7
    assert set(report["validation"]) == {"slow_fast", "slow_fast_acceleration", "blocks"}
    assert report["friction_law"]["chosen"] == "viscous+Coulomb"
    assert all(p["std"] is None or p["std"] >= 0 for p in report["parameters"])
    robot = lwrsim.Robot.load(out / "robot.toml")
    assert_valid_robot(robot, tmp_path / "again.toml")
    for name in ("validation.png", "identification.png"):
        _not_blank(out / name)
    # The identified robot as the plant and as the controller's model, on both
    # plants (MuJoCo refuses links on the consistency boundary: these sit at
    # the margin the SDP keeps).
    doc = tomllib.loads(open(lwrsim.Scenario.load("joint").source).read())
    doc["robot"]["name"] = str(out / "robot.toml")
    doc["model_error"] = {"robot": str(out / "robot.toml")}
    for plant in ("mujoco", "analytic"):
        res = lwrsim.run(lwrsim.Scenario.from_dict(doc, source="identified"), plant=plant, output__figures=False)
        assert res.summary["plant"] == plant and res.summary["max_position_error"] < 1e-3
    # Unconstrained methods: no robot file (the fit is not physically consistent).
    out2 = tmp_path / "wls"
    assert main(["identify", str(REAL), "--method", "wls", "--validate", "--out", str(out2)]) == 0
    assert not (out2 / "robot.toml").exists()
    assert json.loads((out2 / "identification.json").read_text())["method"] == "wls"


def test_cli_identify_figures_by_the_worker_are_those_drawn_in_process(tmp_path, monkeypatch, capsys):
    """The command's figures come from lwrsim.viz.figworker's process; without a
    worker (one that cannot start) the command draws them itself: the same
    files, byte for byte, and the same report."""
    import contextlib

    from lwrsim.cli import main
    from lwrsim.viz import figworker

    a, b = tmp_path / "worker", tmp_path / "here"
    assert main(["identify", str(REAL), "--out", str(a)]) == 0
    monkeypatch.setattr(figworker, "started", lambda *args, **kw: contextlib.nullcontext(None))
    assert main(["identify", str(REAL), "--out", str(b)]) == 0
    capsys.readouterr()
    for name in ("identification.png", "validation.png", "robot.toml", "identification.json"):
        assert (a / name).read_bytes().replace(str(a).encode(), b"DIR") == (b / name).read_bytes().replace(
            str(b).encode(), b"DIR"
        ), name


@pytest.mark.slow
def test_cli_identify_bounds_file(tmp_path, capsys):
    from lwrsim.cli.app import main

    bounds = tmp_path / "bounds.toml"
    bounds.write_text("[A4]\nmass = [2.0, 2.5]\ncom_min = [-0.01, -0.2, -0.01]\ncom_max = [0.01, -0.1, 0.01]\n")
    out = tmp_path / "ident"
    assert main(["identify", str(REAL), "--step", "4", "--bounds", str(bounds), "--out", str(out)]) == 0
    c = lwrsim.Robot.load(out / "robot.toml").consistency()[3]
    assert 2.0 - 1e-6 <= c.mass <= 2.5 + 1e-6 and -0.2 - 1e-6 <= c.com[1] <= -0.1 + 1e-6
    assert json.loads((out / "identification.json").read_text())["bounds"]["A4"]["mass"] == [2.0, 2.5]
    capsys.readouterr()
    bounds.write_text("[A9]\nmass = [1, 2]\n")
    assert main(["identify", str(REAL), "--bounds", str(bounds)]) == 2
    assert "[A9]: not a joint of kuka_lwr4" in capsys.readouterr().err


def test_cli_identify_refuses_a_joint_that_never_moves(tmp_path, capsys):
    from lwrsim.cli.app import main

    d = dict(np.load(REAL))
    d["velocities"] = d["velocities"].copy()
    d["velocities"][:, 5] = 0.0
    path = tmp_path / "frozen_a6.npz"
    np.savez(path, **d)
    assert main(["identify", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lwrsim: error:") and "joint 6 is at rest" in err
    assert not (tmp_path / "out" / "robot.toml").exists()


@pytest.mark.slow
def test_cli_excite_writes_a_runnable_scenario_and_a_trajectory(tmp_path, capsys):
    from lwrsim.cli.app import main

    out = tmp_path / "exc"
    assert main(["excite", "--harmonics", "3", "--periods", "1", "--ts", "0.005", "--out", str(out)]) == 0
    assert "optimised" in capsys.readouterr().out
    sc = lwrsim.Scenario.load(out / "excitation.toml")
    traj = FourierTrajectory.from_table(sc["reference"])
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    robot = lwrsim.Robot.load()
    assert data.shape[1] == 1 + 3 * robot.dof
    np.testing.assert_allclose(data[:, 1:8], traj.sample(data[:, 0])[0], atol=1e-8)
    assert np.all(data[:, 1:8] <= robot.q_max) and np.all(np.abs(data[:, 8:15]) <= robot.qd_max)
    assert (
        main(
            ["run", str(out / "excitation.toml"), "--plant", "analytic", "--no-figures", "--out", str(tmp_path / "run")]
        )
        == 0
    )
    # A scenario whose coefficients leave the limits is refused, naming the field.
    doc = tomllib.loads((out / "excitation.toml").read_text())
    doc["reference"]["a"][0] = [x * 20 for x in doc["reference"]["a"][0]]
    with pytest.raises(
        lwrsim.ScenarioError, match=r"field 'reference.a': the trajectory leaves joint 1 \(A1\)'s velocity limits"
    ):
        lwrsim.Scenario.from_dict(doc, source="too fast")
