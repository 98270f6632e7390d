"""Geometry against an independent numpy product of the MDH matrices of docs/model.md §2,
Pinocchio's frame kinematics, and finite differences of the DGM."""

from __future__ import annotations

import zlib

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

import lwrsim
from lwrsim.interop.pinocchio import TOOL_FRAME


def mdh_matrix(alpha, d, theta, r):
    """j-1Tj exactly as written in docs/model.md §2."""
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array(
        [
            [ct, -st, 0.0, d],
            [ca * st, ca * ct, -sa, -r * sa],
            [sa * st, sa * ct, ca, r * ca],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def frames_reference(robot, q):
    """World transforms of frame 0 (base), frames 1..n and the tool: the plain MDH product."""
    t = [robot.base]
    for (sigma, alpha, d, theta0, r0), qj in zip(robot.mdh, q):
        theta, r = (theta0 + qj, r0) if sigma == 0 else (theta0, r0 + qj)
        t.append(t[-1] @ mdh_matrix(alpha, d, theta, r))
    return t + [t[-1] @ robot.tool]


def dgm_reference(robot, q):
    return frames_reference(robot, q)[-1]


def log3(r):
    return Rotation.from_matrix(r).as_rotvec()


@pytest.fixture
def setup(robot_name, robots):
    return robots[robot_name], np.random.default_rng(zlib.crc32(robot_name.encode()))


def test_lwr4_at_zero_is_upright(lwr4):
    # docs/model.md §2: arm straight up, wrist centre at z = 0.40 + 0.39 m, frame 7 = frame 0.
    t = lwr4.dgm(np.zeros(7))
    expect = np.eye(4)
    expect[2, 3] = 0.79
    np.testing.assert_allclose(t, expect, rtol=0, atol=1e-15)
    np.testing.assert_allclose(lwr4.pose(np.zeros(7)), [0, 0, 0.79, 0, 0, 0], rtol=0, atol=1e-15)


@pytest.mark.parametrize("joint, expect", [(1, [-0.79, 0.0, 0.0]), (3, [0.39, 0.0, 0.40])])
def test_lwr4_shoulder_and_elbow_at_right_angle(lwr4, joint, expect):
    # At q = 0 axis 2 is Rx(90°) z = -y0 and axis 4 is Rx(90°) Rx(-90°) Rx(-90°) z
    # = +y0. +90° about -y0 at the shoulder lays the whole arm along -x0; +90°
    # about +y0 at the elbow (0.40 m up) turns the forearm along +x0.
    q = np.zeros(7)
    q[joint] = np.pi / 2
    np.testing.assert_allclose(lwr4.dgm(q)[:3, 3], expect, rtol=0, atol=1e-15)


def test_dgm_is_the_product_of_mdh_matrices(setup):
    # Same arithmetic in another order: 1e-13 (m and rotation entries).
    robot, rng = setup
    for q in robot.random_configurations(100, rng):
        t = robot.dgm(q)
        np.testing.assert_allclose(t, dgm_reference(robot, q), rtol=0, atol=1e-13)
        x = robot.pose(q)
        np.testing.assert_array_equal(x[:3], t[:3, 3])
        np.testing.assert_allclose(lwrsim.bryant_to_rotation(x[3:]), t[:3, :3], rtol=0, atol=1e-13)


def test_frame_origins_are_the_mdh_chain(setup):
    # The points the arm is drawn through (figures, replay, report): base, every
    # frame origin of the MDH product, the tool point; same 1e-13 as the DGM.
    robot, rng = setup
    qs = robot.random_configurations(40, rng)
    pts = robot.frame_origins(qs)
    assert pts.shape == (40, robot.dof + 2, 3)
    for q, p in zip(qs, pts):
        expect = np.array([t[:3, 3] for t in frames_reference(robot, q)])
        np.testing.assert_allclose(p, expect, rtol=0, atol=1e-13)
    with pytest.raises(ValueError, match=rf"q must be an array of shape \(N, {robot.dof}\)"):
        robot.frame_origins(np.zeros((3, robot.dof + 1)))


def test_kinematics_match_pinocchio_frames(robot_name, robots, pin_models):
    # Tool placement, world-aligned Jacobian and classical acceleration at q̈ = 0
    # (= J̇q̇) from Pinocchio's frame algorithms: 1e-12 absolute.
    robot, model = robots[robot_name], pin_models[robot_name]
    data = model.createData()
    fid = model.getFrameId(TOOL_FRAME)
    rng = np.random.default_rng(1)
    for q in robot.random_configurations(50, rng):
        qd = rng.normal(0, 1, robot.dof)
        pin.forwardKinematics(model, data, q, qd, np.zeros(robot.dof))
        pin.updateFramePlacements(model, data)
        np.testing.assert_allclose(robot.dgm(q), data.oMf[fid].homogeneous, rtol=0, atol=1e-12)
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED).reshape(6, -1)
        np.testing.assert_allclose(robot.jacobian(q), jac, rtol=0, atol=1e-12)
        pin.forwardKinematics(model, data, q, qd, np.zeros(robot.dof))
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(robot.jdot_qd(q, qd), acc.vector, rtol=0, atol=1e-11)


def test_jacobian_matches_finite_differences(setup):
    # Central differences, step 1e-6: truncation ~1e-12, rounding ~1e-10, so 1e-8
    # (m/rad, rad/rad; the chains are about 1 m long). Angular part from the log of
    # R(q + h) R(q - h)ᵀ.
    robot, rng = setup
    h = 1e-6
    for q in robot.random_configurations(30, rng):
        jac = robot.jacobian(q)
        assert jac.shape == (6, robot.dof)
        for k in range(robot.dof):
            e = np.zeros(robot.dof)
            e[k] = h
            tp, tm = robot.dgm(q + e), robot.dgm(q - e)
            v = (tp[:3, 3] - tm[:3, 3]) / (2 * h)
            w = log3(tp[:3, :3] @ tm[:3, :3].T) / (2 * h)
            np.testing.assert_allclose(jac[:, k], np.concatenate([v, w]), rtol=0, atol=1e-8)


def test_jdot_qd_matches_finite_differences(setup):
    # d/dt J(q + q̇ t) q̇ at t = 0, central step 1e-6: 1e-7 (accelerations ~10).
    robot, rng = setup
    dt = 1e-6
    for q in robot.random_configurations(30, rng):
        qd = rng.normal(0, 1, robot.dof)
        fd = (robot.jacobian(q + qd * dt) @ qd - robot.jacobian(q - qd * dt) @ qd) / (2 * dt)
        np.testing.assert_allclose(robot.jdot_qd(q, qd), fd, rtol=0, atol=1e-7)


def test_bryant_round_trip():
    rng = np.random.default_rng(3)
    for r in Rotation.random(500, random_state=4).as_matrix():
        th = lwrsim.rotation_to_bryant(r)
        assert abs(th[1]) <= np.pi / 2
        np.testing.assert_allclose(lwrsim.bryant_to_rotation(th), r, rtol=0, atol=1e-14)
        # Independent: Bryant = intrinsic x-y-z (scipy's "XYZ").
        np.testing.assert_allclose(Rotation.from_euler("XYZ", th).as_matrix(), r, rtol=0, atol=1e-14)
    for _ in range(500):
        t = rng.uniform([-3.1, -1.5, -3.1], [3.1, 1.5, 3.1])
        np.testing.assert_allclose(lwrsim.rotation_to_bryant(lwrsim.bryant_to_rotation(t)), t, rtol=0, atol=1e-12)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_bryant_singularity(sign):
    # θ2 = ±π/2: only θ1 ± θ3 is defined; docs/model.md §3 sets θ1 = 0, and the rotation
    # must still be reproduced.
    rng = np.random.default_rng(5)
    for _ in range(100):
        t = np.array([rng.uniform(-3, 3), sign * np.pi / 2, rng.uniform(-3, 3)])
        r = lwrsim.bryant_to_rotation(t)
        back = lwrsim.rotation_to_bryant(r)
        assert back[0] == 0.0
        assert abs(back[1] - t[1]) < 1e-7
        np.testing.assert_allclose(lwrsim.bryant_to_rotation(back), r, rtol=0, atol=1e-14)


def test_bryant_rate_matrix_matches_finite_differences():
    # ω = log(R(θ + θ̇ dt) R(θ - θ̇ dt)ᵀ) / (2 dt), dt = 1e-6: 1e-8.
    rng = np.random.default_rng(6)
    dt = 1e-6
    for _ in range(200):
        t = rng.uniform([-3, -1.5, -3], [3, 1.5, 3])
        td = rng.normal(0, 1, 3)
        w = log3(lwrsim.bryant_to_rotation(t + td * dt) @ lwrsim.bryant_to_rotation(t - td * dt).T) / (2 * dt)
        np.testing.assert_allclose(lwrsim.bryant_rate_matrix(t) @ td, w, rtol=0, atol=1e-8)


@pytest.mark.parametrize("gap", [1e-14, 1e-13, 1e-11, 1e-9, 1e-6])
def test_bryant_near_the_singularity(gap):
    # Within BRYANT_SINGULAR_COS (1e-12) of cos θ2 = 0, θ1 is set to 0 and the
    # rotation comes back to about cos θ2; farther away to rounding. Either way
    # within 2e-12.
    rng = np.random.default_rng(7)
    for sign in (1.0, -1.0):
        for _ in range(100):
            t = np.array([rng.uniform(-3, 3), sign * (np.pi / 2 - gap), rng.uniform(-3, 3)])
            r = lwrsim.bryant_to_rotation(t)
            back = lwrsim.rotation_to_bryant(r)
            np.testing.assert_allclose(lwrsim.bryant_to_rotation(back), r, rtol=0, atol=2e-12)
