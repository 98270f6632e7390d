"""Degree-5 joint trajectories through the binding (docs/model.md §11): the durations of §11,
limits touched by the limiting joint and respected by all, derivatives,
clear refusals."""

import numpy as np
import pytest

import lwrsim
from lwrsim import _core

KV = np.array([1.0, 2.0, 0.5])
KA = np.array([4.0, 1.0, 10.0])
POINTS = np.array([[0.0, 0.0, 0.0], [3.0, 0.5, 0.1], [3.0, 2.5, 0.3]])


def spec_tf(d, kv, ka):
    d = np.abs(d)
    return np.maximum(15 * d / (8 * kv), np.sqrt(10 * d / (np.sqrt(3) * ka)))


def test_durations_limiting_joints_and_kinds():
    tr = _core.JointTrajectory(POINTS, KV, KA, dwell=0.25)
    want = [spec_tf(POINTS[i + 1] - POINTS[i], KV, KA).max() for i in range(2)]
    np.testing.assert_allclose(tr.segment_durations, want, rtol=1e-14)
    assert tr.duration == pytest.approx(sum(want) + 0.25, rel=1e-14)
    assert tr.limiting_joints == [0, 1]
    assert tr.limiting_kinds == ["velocity", "acceleration"]
    assert tr.dof == 3
    np.testing.assert_array_equal(tr.points, POINTS)


def test_samples_respect_limits_and_pass_through_points_at_rest():
    tr = _core.JointTrajectory(POINTS, KV, KA, dwell=0.25)
    t, q, qd, qdd = tr.sample(1e-4)
    assert t.shape == (len(t),) and q.shape == qd.shape == qdd.shape == (len(t), 3)
    assert t[-1] <= tr.duration < t[-1] + 1e-4
    # Never above a limit; the limiting joints reach theirs to the grid's
    # resolution (flat maxima: relative error <= ~1e-7 at a 1e-4 s grid).
    assert np.all(np.abs(qd) <= KV * (1 + 1e-12)) and np.all(np.abs(qdd) <= KA * (1 + 1e-12))
    assert np.abs(qd[:, 0]).max() == pytest.approx(KV[0], rel=1e-6)
    assert np.abs(qdd[:, 1]).max() == pytest.approx(KA[1], rel=1e-6)
    ends = [s + d for s, d in zip(tr.segment_starts, tr.segment_durations)]
    for i, te in enumerate(ends):
        q_i, qd_i, qdd_i = tr.evaluate(te)
        np.testing.assert_allclose(q_i, POINTS[i + 1], atol=1e-15)
        np.testing.assert_allclose(qd_i, 0.0, atol=1e-12)
        np.testing.assert_allclose(qdd_i, 0.0, atol=1e-12)
    # Synchronised: every moving joint of a segment is halfway at half time.
    q_half, _, _ = tr.evaluate(tr.segment_durations[0] / 2)
    np.testing.assert_allclose(q_half, (POINTS[0] + POINTS[1]) / 2, atol=1e-14)


def test_derivatives_by_finite_differences():
    # Central differences on a 1e-4 s grid: error ~ h² q⁽⁴⁾ / 6 < 1e-7 inside a
    # segment. The jerk jumps at the rest points (the law matches q, q̇, q̈ only),
    # so the difference of q̇ straddling a junction is off by ~ h |Δq⃛| / 2 ≈ 5e-5.
    tr = _core.JointTrajectory(POINTS, KV, KA)
    t, q, qd, qdd = tr.sample(1e-4)
    np.testing.assert_allclose(np.gradient(q, t, axis=0)[1:-1], qd[1:-1], atol=1e-6)
    np.testing.assert_allclose(np.gradient(qd, t, axis=0)[1:-1], qdd[1:-1], atol=2e-4)
    inner = np.abs(t - tr.segment_starts[1]) > 2e-4
    np.testing.assert_allclose(np.gradient(qd, t, axis=0)[1:-1][inner[1:-1]], qdd[1:-1][inner[1:-1]], atol=1e-6)


def test_evaluate_clamps_and_sample_t_end():
    tr = _core.JointTrajectory(POINTS[:2], KV, KA)
    np.testing.assert_array_equal(tr.evaluate(-1.0)[0], POINTS[0])
    np.testing.assert_array_equal(tr.evaluate(tr.duration + 5)[0], POINTS[1])
    t, q, _, _ = tr.sample(0.01, t_end=tr.duration + 1.0)
    np.testing.assert_array_equal(q[-1], POINTS[1])
    assert len(t) == int(np.floor((tr.duration + 1.0) / 0.01 + 1e-9)) + 1


def test_no_motion_segment():
    tr = _core.JointTrajectory(np.ones((2, 3)), KV, KA)
    assert tr.duration == 0.0 and tr.limiting_joints == [-1] and tr.limiting_kinds == ["none"]


@pytest.mark.parametrize(
    "args, match",
    [
        ((POINTS[:1], KV, KA), "at least 2 rows"),
        ((POINTS, KV[:2], KA), "kv must have 3"),
        ((POINTS, KV, np.array([1.0, -1.0, 1.0])), r"ka\[1\] \(joint 2\) must be positive"),
        ((POINTS, np.array([1.0, np.nan, 1.0]), KA), r"kv\[1\]"),
        ((np.array([[0.0, 0.0, 0.0], [0.0, np.nan, 0.0]]), KV, KA), "point 2, joint 2"),
    ],
)
def test_refusals(args, match):
    with pytest.raises(ValueError, match=match):
        _core.JointTrajectory(*args)


def test_dwell_refused_when_negative():
    with pytest.raises(ValueError, match="dwell"):
        _core.JointTrajectory(POINTS, KV, KA, dwell=-0.1)


def test_joint_limit_check_against_the_robot():
    robot = lwrsim.Robot.load()
    pts = np.zeros((2, 7))
    pts[1, 3] = 2.2  # A4: ±120°
    tr = _core.JointTrajectory(pts, robot.qd_max, np.full(7, 2.0))
    with pytest.raises(ValueError, match=r"point 2, joint 4 \(A4\)"):
        tr.check_joint_limits(robot)
