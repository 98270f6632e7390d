"""Cartesian trajectories and the Cartesian reference from Python. Orientation is
checked with scipy's Rotation (independent of the project's log map) and every
q_d through the DGM."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import lwrsim

KV = np.array([0.3, 0.2, 0.25, 0.8, 0.6, 0.7])
KA = np.array([1.0, 0.8, 0.9, 2.0, 1.5, 1.8])
Q_A = np.array([0.3, 0.6, 0.2, -1.2, 0.4, 0.25, 0.1])
Q_B = np.array([0.5, 0.7, 0.1, -1.0, 0.3, -0.25, 0.2])


@pytest.fixture(scope="module")
def robot():
    return lwrsim.Robot.load()


def test_law_boundaries_and_limit_touched():
    x0 = np.array([0.4, -0.2, 0.5, 0.3, -0.4, 1.0])
    x1 = np.array([0.1, 0.3, 0.6, -0.5, 0.2, 2.0])
    traj = lwrsim.blocks.CartesianTrajectory([x0, x1], KV, KA)
    tf = traj.duration
    d = np.abs(x1 - x0)
    expected = np.max(np.maximum(15 * d / (8 * KV), np.sqrt(10 * d / (np.sqrt(3) * KA))))
    assert tf == pytest.approx(expected, rel=1e-14)
    s = traj.sample(np.linspace(0, tf, 20001))
    assert np.allclose(s["x"][0], x0, atol=1e-15) and np.allclose(s["x"][-1], x1, atol=1e-14)
    for key in ("v", "a", "w", "wd"):
        assert np.abs(s[key][[0, -1]]).max() < 1e-12
    # Position peaks from the dense sample: every coordinate within its limits;
    # the limiting coordinate (here a position or Bryant rate) reaches it.
    vmax = np.abs(s["v"]).max(axis=0)
    amax = np.abs(s["a"]).max(axis=0)
    assert np.all(vmax <= KV[:3] * (1 + 1e-9)) and np.all(amax <= KA[:3] * (1 + 1e-9))
    thd = np.gradient(s["x"][:, 3:], s["t"], axis=0)
    ratio = max(
        (np.abs(s["v"]).max(axis=0) / KV[:3]).max(), (np.abs(thd).max(axis=0) / KV[3:]).max(), (amax / KA[:3]).max()
    )
    assert ratio == pytest.approx(1.0, abs=1e-4)  # dense sampling resolution


def test_geodesic_rotates_about_a_fixed_axis():
    x0 = np.array([0.4, -0.2, 0.5, 0.3, -0.4, 1.0])
    x1 = np.array([0.1, 0.3, 0.6, -0.5, 0.2, 2.0])
    traj = lwrsim.blocks.CartesianTrajectory([x0, x1], KV[:4], KA[:4], orientation="geodesic")
    s = traj.sample(np.linspace(0, traj.duration, 101))
    r0 = Rotation.from_matrix(s["rotation"][0])
    total = (Rotation.from_matrix(s["rotation"][-1]) * r0.inv()).as_rotvec()
    axis = total / np.linalg.norm(total)
    for r in s["rotation"][1:-1]:
        rv = (Rotation.from_matrix(r) * r0.inv()).as_rotvec()
        assert np.linalg.norm(np.cross(rv, axis)) < 1e-12
    assert np.abs(np.cross(s["w"], axis)).max() < 1e-12
    # The angle's own limits: peak |ω| = 15 angle / (8 tf) <= kv_angle.
    assert np.abs(s["w"]).max() <= KV[3] * (1 + 1e-9)


def test_reference_on_a_1khz_path_near_the_wrist_singularity(robot):
    xa, xb = robot.pose(Q_A), robot.pose(Q_B)
    traj = lwrsim.blocks.CartesianTrajectory([xa, xb], KV, KA, orientation="geodesic")
    ref = lwrsim.blocks.CartesianReference(robot, traj, Q_A)
    ts = np.arange(0.0, ref.duration + 1e-3, 1e-3)
    out = ref.sample(ts)
    q, qd = out["q"], out["qd"]
    assert np.isfinite(q).all() and np.isfinite(qd).all() and np.isfinite(out["qdd"]).all()
    assert np.abs(q[:, 5]).min() < 0.02  # passes by q6 = 0 (axes 5 and 7 aligned)
    for k in range(0, len(ts), 25):
        t = robot.dgm(q[k])
        r_d = lwrsim.bryant_to_rotation(out["x"][k, 3:])
        assert np.linalg.norm(t[:3, 3] - out["x"][k, :3]) < 1e-10
        assert Rotation.from_matrix(r_d @ t[:3, :3].T).magnitude() < 1e-10
    # No jump: per-sample change bounded by the path step through J.
    dq = np.linalg.norm(np.diff(q, axis=0), axis=1)
    dx = np.linalg.norm(np.diff(out["x"][:, :3], axis=0), axis=1)
    sig = np.array([np.linalg.svd(robot.jacobian(qk), compute_uv=False).min() for qk in q[1:]])
    assert np.all(dq <= 2.0 * (dx + np.linalg.norm(np.diff(out["x"][:, 3:], axis=0), axis=1)) / sig + 1e-12)
    # q̇_d is the derivative of q_d (no hidden self-motion).
    assert np.abs(np.gradient(q, ts, axis=0)[1:-1] - qd[1:-1]).max() < 5e-5


def test_reference_from_the_upright_singularity_with_a_joint_approach(robot):
    q_out = np.array([0.0, 0.4, 0.0, -0.8, 0.0, 0.6, 0.0])
    x0 = robot.pose(q_out)
    x1 = x0 + np.array([0.15, -0.1, -0.05, 0.0, 0.0, 0.4])
    traj = lwrsim.blocks.CartesianTrajectory([x0, x1], KV, KA)
    ref = lwrsim.blocks.CartesianReference(
        robot, traj, q_out, q_from=np.zeros(7), ka_joint=np.full(7, 5.0), approach_dwell=0.2
    )
    assert np.allclose(ref.q_start, q_out, atol=1e-8)
    ts = np.arange(0.0, ref.duration + 1e-3, 1e-3)
    out = ref.sample(ts)
    q = out["q"]
    assert np.allclose(q[0], 0.0) and np.isfinite(q).all()
    assert np.abs(np.diff(q, axis=0)).max() < 5e-3  # no jump anywhere, junction included
    k = np.searchsorted(ts, ref.cartesian_start)
    assert np.abs(q[k] - q_out).max() < 1e-8
    # evaluate(t) in increasing time gives the same as sample (duck-typed reference).
    ref2 = lwrsim.blocks.CartesianReference(
        robot, traj, q_out, q_from=np.zeros(7), ka_joint=np.full(7, 5.0), approach_dwell=0.2
    )
    for i in range(0, len(ts)):
        qi, qdi, qddi = ref2.evaluate(ts[i])
    assert np.allclose(qi, q[-1], atol=1e-12) and np.allclose(qdi, out["qd"][-1], atol=1e-12)


def test_unreachable_pose_refused_before_anything_runs(robot):
    traj = lwrsim.blocks.CartesianTrajectory([robot.pose(Q_A), [2, 2, 2, 2, 2, 2]], KV, KA)
    with pytest.raises(lwrsim.IgmError) as info:
        lwrsim.blocks.CartesianReference(robot, traj, Q_A)
    e = info.value
    assert e.reason == "out of reach" and e.reach == pytest.approx(0.79)
    assert "pose 1" in str(e) and "3.4641 m" in str(e) and "[2.000000, 2.000000, 2.000000] rad" in str(e)


def test_bad_trajectory_inputs():
    with pytest.raises(ValueError, match="kv must have 6"):
        lwrsim.blocks.CartesianTrajectory(np.zeros((2, 6)), KV[:4], KA)
    with pytest.raises(ValueError, match="shape"):
        lwrsim.blocks.CartesianTrajectory(np.zeros((2, 5)), KV, KA)
    with pytest.raises(ValueError, match="orientation"):
        lwrsim.blocks.CartesianTrajectory(np.zeros((2, 6)), KV, KA, orientation="euler")
    with pytest.raises(ValueError, match="ka for x"):
        lwrsim.blocks.CartesianTrajectory(np.zeros((2, 6)), KV, np.r_[0.0, KA[1:]])


def test_closed_loop_runs_the_reference_and_reports_failures(robot):
    from lwrsim import _core

    q_out = np.array([0.0, 0.4, 0.0, -0.8, 0.0, 0.6, 0.0])
    x0 = robot.pose(q_out)
    x1 = x0 + np.array([0.1, -0.05, 0.0, 0.0, 0.0, 0.3])
    traj = lwrsim.blocks.CartesianTrajectory([x0, x1], KV, KA, orientation="geodesic")
    ref = lwrsim.blocks.CartesianReference(
        robot,
        traj,
        q_out,
        q_from=np.zeros(7),
        kv_joint=0.5 * robot.qd_max,
        ka_joint=np.full(7, 2.0),
        approach_dwell=0.1,
    )
    ctc = _core.ComputedTorque.from_omega(robot, 2 * np.pi * 10, zeta=1.0, friction="desired")
    out = _core.simulate(ref, ctc, _core.AnalyticPlant(robot), 1e-3, ref.duration + 0.1)
    np.testing.assert_allclose(out["q_d"], ref.sample(out["t"])["q"], atol=1e-12)
    cart = out["t"] >= ref.cartesian_start
    x_d = ref.sample(out["t"])["x"]
    ep = max(np.linalg.norm(robot.dgm(q)[:3, 3] - x[:3]) for q, x in zip(out["q"][cart], x_d[cart]))
    assert ep < 1e-4  # docs/model.md §22 scenario 3: far below a millimetre (measured ~2e-5 m)
    assert np.abs(np.diff(out["q_d"], axis=0)).max() < 0.5 * robot.qd_max.max() * 1e-3 * 1.5
    # A path leaving the joint range stops the run with the time and the reason.
    narrow = lwrsim.Robot.from_dict(_narrowed(robot))
    far = robot.pose(np.array([0.0, 0.9, 0.0, -1.5, 0.0, 0.5, 0.0]))
    start = np.array([0.0, 0.2, 0.0, -0.2, 0.0, 0.2, 0.0])
    bad = lwrsim.blocks.CartesianReference(
        narrow, lwrsim.blocks.CartesianTrajectory([narrow.pose(start), far], KV, KA), start
    )
    ctc = _core.ComputedTorque.from_omega(narrow, 2 * np.pi * 10, zeta=1.0, friction="desired")
    with pytest.raises(_core.SimulationError, match=r"t = [0-9.]+ s.*IGM failed for pose"):
        _core.simulate(bad, ctc, _core.AnalyticPlant(narrow), 1e-3, bad.duration)


def _narrowed(robot):
    """The LWR file with q2 and q4 limited to ±0.3 rad (17 deg)."""
    import tomllib

    doc = tomllib.loads(open(robot.source).read())
    for j in (1, 3):
        doc["joints"][j]["limits"]["q_min_deg"] = -17.0
        doc["joints"][j]["limits"]["q_max_deg"] = 17.0
    return doc
