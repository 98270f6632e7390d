"""The default identification extrapolates by construction (docs/identification.md,
"The default: the a-priori robot as a prior"): proved on simulated recordings
with a known truth (a slow motion identified, the same path twice as fast
predicted within 1.5 times the noise floor on every joint) and measured on
slow→fast splits of the real LWR4+ recording whose tested speeds are at least
1.5 times the trained ones; its uncertainty (covariance, prediction bands) and
the warning for a prediction outside the identified range."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import DATA
from sim_recordings import NOISE, recordings

import lwrsim
from lwrsim.identification import validation
from lwrsim.identification.procedure import (
    ExtrapolationWarning,
    IdentificationError,
    Measurements,
    correlation_time,
    identify,
)

REAL = DATA / "lwr4plus_hw_measurements_1.npz"


def fit(robot, data, train=None, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return identify(
            robot,
            data.q,
            data.qd,
            data.qdd,
            data.tau,
            train=np.ones(len(data), dtype=bool) if train is None else train,
            **{**validation.DEFAULT, **kw},
        )


@pytest.fixture(scope="module")
def sim(lwr4):
    return recordings(lwr4)


@pytest.fixture(scope="module")
def sim_fit(lwr4, sim):
    _, slow, _, _ = sim
    return fit(lwr4, slow)


def test_simulated_recordings_are_slow_and_twice_as_fast(sim):
    truth, slow, fast, noise = sim
    assert np.allclose(np.abs(slow.qd).max(axis=0), 0.5, rtol=0.02)
    assert np.allclose(np.abs(fast.qd).max(axis=0), 1.0, rtol=0.02)
    np.testing.assert_allclose(np.abs(fast.qdd).max(axis=0), 4 * np.abs(slow.qdd).max(axis=0), rtol=0.02)
    np.testing.assert_allclose(np.sqrt(np.mean(noise**2, axis=0)), NOISE, rtol=0.02)
    # The same path: the fast recording's positions are the slow one's at twice the time.
    np.testing.assert_allclose(fast.q[::1], slow.q[::2][: len(fast)], atol=1e-9)


def test_default_predicts_a_twice_faster_motion_within_the_noise(lwr4, sim, sim_fit):
    """Identified on the slow motion alone, the default robot predicts the
    measured torques of the fast one within 1.5 times the noise floor on every
    joint (measured: 1.00-1.06), where the a-priori robot is 2.7-23 times off."""
    truth, slow, fast, noise = sim
    floor = np.sqrt(np.mean(noise**2, axis=0))
    # The rich simulated data leave Clarabel just short of its dual tolerance
    # ("AlmostSolved", a named SolverWarning): the near-solution is a valid
    # robot and, as below, accurate.
    assert sim_fit.robot is not None and sim_fit.solver["status"] in ("optimal", "optimal_inaccurate")
    with pytest.warns(ExtrapolationWarning):
        pred = sim_fit.predict(lwr4, fast.q, fast.qd, fast.qdd)
    ratio = np.sqrt(np.mean((fast.tau - pred) ** 2, axis=0)) / floor
    assert np.all(ratio < 1.5), ratio
    apriori = np.sqrt(np.mean((fast.tau - lwr4.idm_batch(fast.q, fast.qd, fast.qdd, side="link")) ** 2, axis=0))
    assert np.all(apriori / floor > 2.5), apriori / floor
    # The robot itself, not only the regressor product, gives it.
    np.testing.assert_allclose(sim_fit.robot.idm_batch(fast.q, fast.qd, fast.qdd, side="link"), pred, atol=1e-9)


def test_simulated_residual_is_white_enough_that_the_data_dominate(sim_fit):
    """The weights are the fit's residual σ_j times √τ_j: on the simulated
    recording (noise filtered at 8 Hz, 100 Hz samples) τ_j is a few samples, so
    the data outweigh the prior; on the real one it is tens (below)."""
    tau = np.array(sim_fit.solver["correlation_time_samples"])
    assert np.all((1.0 <= tau) & (tau < 6.0)), tau
    np.testing.assert_allclose(sim_fit.solver["weights_sigma"], NOISE, rtol=0.15)


def test_prediction_band_covers_the_fast_motion(lwr4, sim, sim_fit):
    """The 95 % band (estimates' covariance through the regressor plus the
    residual's variance) holds 90-99.9 % of the fast recording's samples per joint
    (measured: 96-99.5 %: slightly wide, the inertial prior is left out of the
    covariance)."""
    _, _, fast, _ = sim
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        pred, sd = sim_fit.predict(lwr4, fast.q, fast.qd, fast.qdd, band=True)
    inside = np.mean(np.abs(fast.tau - pred) <= 1.96 * sd, axis=0)
    assert np.all((inside > 0.90) & (inside <= 0.999)), inside
    assert sim_fit.covariance.shape == (len(sim_fit.names),) * 2
    np.testing.assert_allclose(np.sqrt(np.diag(sim_fit.covariance)), sim_fit.std)


def test_extrapolation_warning_names_the_joint_and_the_range(lwr4, sim, sim_fit):
    _, slow, fast, _ = sim
    with warnings.catch_warnings():
        warnings.simplefilter("error", ExtrapolationWarning)
        sim_fit.predict(lwr4, slow.q, slow.qd, slow.qdd)  # inside: silent
    messages = sim_fit.outside_range(fast.qd, fast.qdd)
    assert len(messages) == 14  # every joint, velocity and acceleration
    lo, hi = sim_fit.range["qd_min"][0], sim_fit.range["qd_max"][0]
    assert (
        messages[0].startswith("joint 1 (A1): velocity ")
        and f"identified range {lo:.3g}..{hi:.3g} rad/s" in messages[0]
    )
    assert any(m.startswith("joint 7 (A7): acceleration") for m in messages)


def test_correlation_time():
    rng = np.random.default_rng(0)
    white = rng.normal(size=20000)
    assert 0.9 < correlation_time(white) < 1.2
    # AR(1) with coefficient a: τ = (1 + a) / (1 - a) = 19 for a = 0.9.
    a, x = 0.9, np.zeros(20000)
    e = rng.normal(size=20000)
    for k in range(1, len(x)):
        x[k] = a * x[k - 1] + e[k]
    assert 15 < correlation_time(x) < 23
    assert correlation_time(np.zeros(10)) == 1.0


# --- the real robot ------------------------------------------------------------------
@pytest.fixture(scope="module")
def real():
    return Measurements.load(REAL).select(start=500, step=2)


@pytest.fixture(scope="module")
def real_validation(lwr4, real):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return validation.validate(lwr4, real, method="consistent", **validation.DEFAULT)


def test_real_slow_to_fast_splits_test_at_least_one_and_a_half_times_the_trained(real):
    for x in (real.qd, real.qdd):
        train, test = validation.ratio_split(x)
        a = np.abs(x)
        for j in range(7):
            assert a[test[:, j], j].min() >= 1.5 * a[train[:, j], j].max() - 1e-12
            assert train[:, j].sum() > 500 and test[:, j].sum() > 500
    with pytest.raises(IdentificationError, match="fraction"):
        validation.ratio_split(real.qd, fraction=0.8)


def test_real_default_on_slow_to_fast(real_validation):
    """On the real LWR4+, tested at speeds (accelerations) at least 1.5 times
    those trained on: Σ RMS² 0.62 (|q̇|) and 0.89 (|q̈|) against 2.95 and 2.85 a
    priori (the weight chosen on in-range data, the earlier default, gives 0.73
    and 1.29 on the same splits: docs/identification.md). Every joint under
    0.5 N·m; worse than a priori nowhere by more than 0.015 N·m (A3 and A7, where
    the a-priori model is already close and the prior holds the fit to it)."""
    for name, total, worst in (("slow_fast", 0.65, 0.45), ("slow_fast_acceleration", 0.95, 0.5)):
        v = real_validation[name]
        held, apriori = np.array(v["identified"]), np.array(v["apriori"])
        assert v["total_identified"] < total and np.all(held < worst), (name, held)
        assert v["total_apriori"] > 2.5
        assert np.all(held < apriori + 0.015), (name, held, apriori)


def test_real_residual_is_correlated_so_the_prior_counts(lwr4, real):
    """On the real recording the fit's residual is correlated over tens of
    samples (a model error along the motion, not noise): the data count for
    fewer independent samples and the prior holds what they cannot see; A1's
    viscous coefficient stays near the a-priori 0.2 N·m·s/rad (0.34 here; the
    weight chosen on in-range data gave 1.2)."""
    ident = fit(lwr4, real)
    tau = np.array(ident.solver["correlation_time_samples"])
    assert np.all(tau > 8.0), tau
    fv1 = ident.robot.parameters()[lwrsim.PARAM_NAMES.index("Fvl")]
    assert 0.2 <= fv1 < 0.5, fv1
    assert all(c.consistent for c in ident.robot.consistency())
