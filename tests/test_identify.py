"""Dynamic identification (lwrsim.identify): on data the model itself generates
from a known parameter set the least squares find it to within their own
standard deviations, and those deviations are the spread of the estimate over
noise draws; on the real LWR4+ measurements (tests/data/README.md) the
identified models predict held-out samples better than the a-priori one."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from conftest import DATA, random_link, random_states

import lwrsim
from lwrsim.identification.procedure import (
    IdentificationError,
    Measurements,
    identify,
    identify_measurements,
    time_blocks,
)

REAL = DATA / "lwr4plus_hw_measurements_1.npz"
# Residual means per joint of the default model on the same samples, mostly
# sensor offset (tests/data/README.md).
SOURCES_OFFSETS = np.array([0.9, 0.7, -0.1, -0.4, -0.6, 0.6, -0.1])


def rms(x):
    return np.sqrt(np.mean(x**2, axis=0))


# --- synthetic data: the truth is known --------------------------------------------
NOISE = np.array([0.08, 0.12, 0.05, 0.06, 0.03, 0.02, 0.01])  # N·m, per joint


@pytest.fixture(scope="module")
def synthetic(lwr4, default_doc):
    rng = np.random.default_rng(7)
    doc = copy.deepcopy(default_doc)
    for jd in doc["joints"]:
        jd["parameters"] = random_link(rng)
    truth = lwrsim.Robot.from_dict(doc, source="random consistent parameters")
    q, qd, qdd = random_states(rng, truth, 400)
    exact = truth.idm_batch(q, qd, qdd, side="link")
    tau = exact + rng.normal(0.0, 1.0, exact.shape) * NOISE
    # The a-priori robot is the default LWR: a different parameter set.
    ident = identify(lwr4, q, qd, qdd, tau, side="link", what="all", method="wls")
    return truth, (q, qd, qdd, tau, exact), ident


def test_synthetic_estimates_match_the_truth_within_their_std(synthetic):
    truth, _, ident = synthetic
    bp = truth.base_parameters(side="link")
    rows = [list(bp.columns).index(c) for c in ident.columns]
    expected = bp.K[rows] @ truth.parameters()
    z = (ident.estimate - expected) / ident.std
    # 64 estimates, Gaussian noise: |z| > 4.5 has probability 7e-6 each.
    assert np.all(np.abs(z) < 4.5), dict(zip(ident.names, np.round(z, 2)))
    # And not all trivially inside: the deviations look like unit Gaussians.
    assert 0.6 < np.std(z) < 1.4, np.std(z)


def test_synthetic_per_joint_sigma_and_prediction(synthetic, lwr4):
    truth, (q, qd, qdd, tau, exact), ident = synthetic
    # σ_j estimated from 300 training samples: relative error about 1/sqrt(600) = 4 %.
    np.testing.assert_allclose(ident.sigma_joint, NOISE, rtol=0.15)
    # On held-out samples the identified model leaves the noise, and only that.
    np.testing.assert_allclose(ident.rms["test"]["identified"], NOISE, rtol=0.2)
    test = ~ident.train
    pred = ident.predict(lwr4, q[test], qd[test], qdd[test])
    np.testing.assert_allclose(pred, ident.fitted[test], atol=1e-9)
    # The model fitted from 300 noisy samples is off the exact torques by far less
    # than the noise (about sqrt(64 / (7 · 300)) = 0.17 of it on average).
    assert np.all(rms(pred - exact[test]) < 0.5 * NOISE), rms(pred - exact[test]) / NOISE
    # The identified standard parameters (others a priori) give the same torques
    # as the base estimates, on any state: W chi = W_base K chi.
    fresh = random_states(np.random.default_rng(99), lwr4, 50)
    w = lwr4.regressor_batch(*fresh, side="link")
    np.testing.assert_allclose(w @ ident.chi, w[:, :, ident.columns] @ ident.estimate, atol=1e-9)


def test_synthetic_std_is_the_spread_over_noise_draws(synthetic, lwr4):
    """σ_X from σ²(WᵀW)⁻¹ against the spread of the WLS estimate over 150
    independent noise draws on the same samples (Monte Carlo)."""
    _, (q, qd, qdd, _, exact), ident = synthetic
    g = lwr4.regressor_batch(q, qd, qdd, side="link")[:, :, ident.columns][ident.train]
    sigma = ident.sigma_joint
    a = (g / sigma[None, :, None]).reshape(-1, len(ident.columns))
    rng = np.random.default_rng(11)
    draws = []
    for _ in range(150):
        y = exact[ident.train] + rng.normal(0.0, 1.0, exact[ident.train].shape) * NOISE
        x, *_ = np.linalg.lstsq(a, (y / sigma).ravel(), rcond=None)
        draws.append(x)
    ratio = np.std(draws, axis=0, ddof=1) / ident.std
    # The sample std of 150 draws is within ±6 % (one sd) of the truth; ±30 %
    # per parameter is 5 sd, and the median ratio within ±10 %.
    assert np.all((ratio > 0.7) & (ratio < 1.3)), dict(zip(ident.names, np.round(ratio, 2)))
    assert 0.9 < np.median(ratio) < 1.1, np.median(ratio)


def test_synthetic_motor_side_friction(lwr4):
    """Motor torques: friction and offsets of the motor side changed from the
    a-priori robot; on this side each link friction shares its column with the
    motor one, so their sums are identified (e.g. "Fvl1 + 1 Fvm1")."""
    rng = np.random.default_rng(3)
    p = lwr4.parameters().reshape(7, 17).copy()
    for key, lo, hi in (("Fvm", 0.0, 1.0), ("Fcm", 0.0, 1.0), ("offm", -1.0, 1.0)):
        p[:, lwrsim.PARAM_NAMES.index(key)] += rng.uniform(lo, hi, 7)
    truth = lwr4.with_parameters(p.ravel())
    q, qd, qdd = random_states(rng, lwr4, 300)
    exact = truth.idm_batch(q, qd, qdd, side="motor")
    tau = exact + rng.normal(0.0, 0.05, exact.shape)
    ident = identify(lwr4, q, qd, qdd, tau, side="motor", what="friction", method="wls")
    assert len(ident.names) == 21 and "Fvl1 + 1 Fvm1" in ident.regrouping
    bp = truth.base_parameters(side="motor")
    rows = [list(bp.columns).index(c) for c in ident.columns]
    z = (ident.estimate - bp.K[rows] @ truth.parameters()) / ident.std
    assert np.all(np.abs(z) < 4.5), z
    # The identified robot's motor torques are the truth's, to the estimate's precision.
    err = rms(ident.robot.idm_batch(q, qd, qdd, side="motor") - exact)
    assert np.all(err < 0.02), err


# --- the real robot ------------------------------------------------------------------
@pytest.fixture(scope="module")
def real():
    return Measurements.load(REAL).select(start=500, step=2)


@pytest.fixture(scope="module")
def friction(lwr4, real):
    return identify_measurements(lwr4, real, what="friction", method="wls")


@pytest.fixture(scope="module")
def full(lwr4, real):
    return identify_measurements(lwr4, real, what="all", method="wls")


def test_real_friction_and_offsets_bring_every_joint_under_half_a_newton_metre(friction, lwr4, real):
    ident = friction
    assert ident.samples == {"train": 1698, "test": 566}
    assert len(ident.names) == 21
    held = ident.rms["test"]["identified"]
    # Every joint under 0.5 N·m (tests/data/README.md), on the last quarter, never used to fit.
    assert np.all(held < 0.5), held
    # Each joint's friction and offset act on that joint only, so each joint's
    # training fit can only improve on the a-priori values (a feasible point).
    assert np.all(ident.rms["train"]["identified"] <= ident.rms["train"]["apriori"] + 1e-12)
    # Held out: a clear gain where the a-priori model misses by more than
    # 0.3 N·m (A1 A2 A4 A5 A6, mostly the missing offsets). On A3 and A7 the
    # a-priori model is already at 0.24 and 0.16 N·m and the identified one is
    # a little worse (0.28, 0.21): what is left there is not friction
    # (docs/identification.md).
    apriori = ident.rms["test"]["apriori"]
    big = apriori > 0.3
    assert list(np.flatnonzero(big)) == [0, 1, 3, 4, 5]
    assert np.all(held[big] < 0.6 * apriori[big]), (held, apriori)
    assert np.sum(held**2) < 0.3 * np.sum(apriori**2)
    # The identified offsets are the residual means of the default model (tests/data/README.md).
    offl = ident.estimate[[ident.names.index(f"offl{j + 1}") for j in range(7)]]
    np.testing.assert_allclose(offl, SOURCES_OFFSETS, atol=0.1)
    # The identified robot carries them: its IDM is the least-squares fit.
    assert ident.robot is not None
    np.testing.assert_allclose(ident.robot.idm_batch(real.q, real.qd, real.qdd, side="link"), ident.fitted, atol=1e-9)
    p = ident.robot.parameters().reshape(7, 17)
    np.testing.assert_allclose(p[:, 16], offl)
    np.testing.assert_array_equal(p[:, :14], lwr4.parameters().reshape(7, 17)[:, :14])
    # A condition number of order 10: friction and offsets separate well.
    assert ident.condition < 100


@pytest.mark.parametrize("block", [0, 1, 2])
def test_real_friction_claim_holds_on_every_held_out_block(lwr4, real, block):
    # The other three quarters held out in turn (the last one is the test above):
    # the claim does not depend on which block is held out.
    ident = identify_measurements(lwr4, real, what="friction", method="wls", train=time_blocks(len(real), 4, (block,)))
    held = ident.rms["test"]["identified"]
    assert np.all(held < 0.5), held
    assert np.sum(held**2) < 0.5 * np.sum(ident.rms["test"]["apriori"] ** 2)


def test_real_full_identification(full, lwr4):
    ident = full
    assert len(ident.names) == 64  # the LWR's link-side base parameters
    held, apriori = ident.rms["test"]["identified"], ident.rms["test"]["apriori"]
    assert np.all(held < 0.5), held
    # Better than the a-priori model held out on every joint but A3 (0.27 against
    # 0.24 N·m, as with friction only).
    better = held < apriori
    assert list(np.flatnonzero(~better)) == [2], (held, apriori)
    # The 64 parameters fit the training block better than the 21 of friction
    # alone on every joint (nested models, the same samples).
    assert np.all(ident.rms["train"]["identified"] < ident.rms["train"]["apriori"])
    # Gravity parameters, the best identified ones (%σ under 1), agree with the
    # a-priori ones (Gaz et al. 2016, from KUKA's own controller model) within 5 %.
    rel = dict(zip(ident.names, ident.relative_std))
    for name in ("MY2R", "MY4R"):
        i = ident.names.index(name)
        assert rel[name] < 1.0
        assert abs(ident.estimate[i] - ident.apriori[i]) < 0.05 * abs(ident.apriori[i])
    # Some parameters are not seen by this excitation (%σ above 30 %); the report names them.
    poor = ident.poorly_identified()
    assert 0 < len(poor) < 15, poor
    assert set(poor) <= set(ident.names)
    # The full fit is not physically consistent (e.g. ZZ7 < 0): no robot, said so.
    assert ident.robot is None and any("no identified robot" in n for n in ident.notes)


def test_cli_identify_writes_report_and_figure(tmp_path, capsys):
    from lwrsim.cli.app import main

    out = tmp_path / "ident"
    assert main(["identify", str(REAL), "--what", "friction", "--method", "wls", "--step", "4", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "held-out, identified" in text and "held-out, a priori" in text
    report = json.loads(
        (out / "identification.json").read_text(), parse_constant=lambda c: pytest.fail(f"non-finite {c} in the report")
    )
    assert report["what"] == "friction" and len(report["parameters"]) == 21
    assert set(report["identified_robot"]["A1"]) == {"Fvl", "Fcl", "offl"}
    assert max(report["rms"]["test"]["identified"]) < 0.5
    from figure_pixels import colour_mask, image

    img = image(out / "identification.png")  # the identified model's torques (C0) and residuals (C3)
    half = img.shape[1] // 2
    assert colour_mask(img, "C0")[:, :half].sum() > 1000 and colour_mask(img, "C3")[:, half:].sum() > 1000
    assert main(["identify", str(tmp_path / "absent.npz")]) == 2
    assert "absent.npz: cannot be read" in capsys.readouterr().err


# --- bad input -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def small(real):
    return real.select(start=0, step=4)  # 566 samples


def test_bad_shapes_and_values(lwr4, small):
    q, qd, qdd, tau = small.q, small.qd, small.qdd, small.tau
    with pytest.raises(IdentificationError, match="tau has 6 columns, the robot has 7 joints"):
        identify(lwr4, q, qd, qdd, tau[:, :6])
    with pytest.raises(IdentificationError, match="same shape"):
        identify(lwr4, q, qd, qdd[:-1], tau)
    with pytest.raises(IdentificationError, match="must be N × n"):
        identify(lwr4, q[0], qd[0], qdd[0], tau[0])
    bad = qdd.copy()
    bad[17, 4] = np.nan
    with pytest.raises(IdentificationError, match=r"qdd is not finite at sample 17, joint 5"):
        identify(lwr4, q, qd, bad, tau)
    with pytest.raises(IdentificationError, match="too few training samples: 40 for 64 parameters"):
        identify(lwr4, q[:50], qd[:50], qdd[:50], tau[:50], train=np.arange(40))
    with pytest.raises(IdentificationError, match="what must be one of"):
        identify(lwr4, q, qd, qdd, tau, what="inertia")
    with pytest.raises(IdentificationError, match="side must be"):
        identify(lwr4, q, qd, qdd, tau, side="joint")
    with pytest.raises(IdentificationError, match="7 positive finite standard deviations"):
        identify(lwr4, q, qd, qdd, tau, weights=np.ones(3))
    with pytest.raises(IdentificationError, match="boolean mask must have 566 entries"):
        identify(lwr4, q, qd, qdd, tau, train=np.ones(10, dtype=bool))


def test_rank_deficient_data_names_the_combination(lwr4, small):
    q, qd, qdd, tau = small.q, small.qd.copy(), small.qdd, small.tau
    # Joint 3 turning one way only: its Coulomb friction is a constant, the offset's column.
    qd[:, 2] = np.abs(qd[:, 2]) + 0.01
    with pytest.raises(IdentificationError, match=r"rank-deficient.*Fcl3.*offl3|rank-deficient.*offl3.*Fcl3"):
        identify(lwr4, q, qd, qdd, tau, what="friction")
    # Joint 6 at rest: its friction has no effect at all.
    qd = small.qd.copy()
    qd[:, 5] = 0.0
    with pytest.raises(IdentificationError, match=r"Fvl6, Fcl6 have no effect on the training samples"):
        identify(lwr4, q, qd, qdd, tau, what="friction")


def test_measurement_files_are_checked(tmp_path):
    d = dict(np.load(REAL))
    path = tmp_path / "no_torques.npz"
    np.savez(path, **{k: v for k, v in d.items() if k != "torques"})
    with pytest.raises(IdentificationError, match="missing array.*torques"):
        Measurements.load(path)
    t = d["times"].copy()
    t[100] = t[99]
    path = tmp_path / "stalled_clock.npz"
    np.savez(path, **{**d, "times": t})
    with pytest.raises(IdentificationError, match="times must increase strictly; sample 100"):
        Measurements.load(path)
    with pytest.raises(IdentificationError, match="cannot be read"):
        Measurements.load(tmp_path / "absent.npz")


def test_time_blocks():
    mask = time_blocks(10, blocks=5, held_out=(1, -1))
    np.testing.assert_array_equal(mask, [1, 1, 0, 0, 1, 1, 1, 1, 0, 0])
    with pytest.raises(IdentificationError, match="at least one block"):
        time_blocks(10, blocks=2, held_out=(0, 1))
