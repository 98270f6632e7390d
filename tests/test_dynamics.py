"""The dynamic model against Pinocchio (an independent implementation of RNEA,
CRBA, ABA) and against closed forms and finite differences.

Agreement with Pinocchio is asked to 1e-10 relative (infinity norm): both sides
are exact algorithms in double precision whose rounding is about 1e-15 relative,
so 1e-10 only leaves room for the different order of operations, while any
modelling difference (a frame, a sign, a parallel-axis term) shows at 1e-3 or more.
"""

from __future__ import annotations

import zlib

import numpy as np
import pinocchio as pin
import pytest
from conftest import IDX, friction_and_offsets, random_states, without_friction

from lwrsim.interop.pinocchio import TOOL_FRAME

RTOL = 1e-10
STATES = 100


def close(got, expect, rtol=RTOL, floor=1.0):
    """|got - expect|_inf <= rtol · max(|expect|_inf, floor) (floor: the scale of
    torques that are all near zero, in N·m or the quantity's unit)."""
    got, expect = np.asarray(got), np.asarray(expect)
    err = np.max(np.abs(got - expect))
    scale = max(np.max(np.abs(expect)), floor)
    assert err <= rtol * scale, f"error {err:.3e} vs scale {scale:.3e}"


@pytest.fixture
def setup(robot_name, robots, pin_models):
    robot, model = robots[robot_name], pin_models[robot_name]
    rng = np.random.default_rng(zlib.crc32(robot_name.encode()))
    return robot, model, model.createData(), rng


def test_idm_matches_pinocchio_rnea(setup):
    # Motor side = rigid body + Ia q̈ (Pinocchio's armature) + closed-form friction.
    robot, model, data, rng = setup
    for q, qd, qdd in zip(*random_states(rng, robot, STATES)):
        expect = pin.rnea(model, data, q, qd, qdd)
        close(robot.idm(q, qd, qdd) - friction_and_offsets(robot, qd, "motor"), expect)
        ia = robot.parameters()[IDX["Ia"] :: 17]
        close(robot.idm(q, qd, qdd, side="link") - friction_and_offsets(robot, qd, "link"), expect - ia * qdd)


def test_inertia_matches_pinocchio_crba(setup):
    robot, model, data, rng = setup
    for q in robot.random_configurations(STATES, rng):
        m = pin.crba(model, data, q)
        m = np.triu(m) + np.triu(m, 1).T  # some Pinocchio versions fill the upper triangle only
        a = robot.inertia(q)
        close(a, m)
        np.testing.assert_array_equal(a, a.T)
        assert np.linalg.eigvalsh(a)[0] > 0


def test_gravity_and_h_match_pinocchio(setup):
    robot, model, data, rng = setup
    for q, qd, _ in zip(*random_states(rng, robot, STATES)):
        close(robot.gravity(q), pin.computeGeneralizedGravity(model, data, q))
        nle = pin.nonLinearEffects(model, data, q, qd)
        close(robot.h(q, qd) - friction_and_offsets(robot, qd, "motor"), nle)
        close(robot.h(q, qd, side="link") - friction_and_offsets(robot, qd, "link"), nle)


def test_forward_dynamics_matches_pinocchio_aba(setup):
    # The plant's motor torque τ drives A q̈ + H = τ with friction in H; ABA has no
    # friction, so it gets τ minus the closed-form friction. A's condition number
    # (drive inertias vs light distal links) can reach ~1e4, hence 1e-9 here.
    robot, model, data, rng = setup
    for q, qd, qdd in zip(*random_states(rng, robot, STATES)):
        tau = robot.idm(q, qd, qdd) + rng.normal(0.0, 5.0, robot.dof)
        expect = pin.aba(model, data, q, qd, tau - friction_and_offsets(robot, qd, "motor"))
        close(robot.forward(q, qd, tau), expect, rtol=1e-9)


def test_forward_dynamics_with_wrench_matches_pinocchio_aba(setup):
    robot, model, data, rng = setup
    for q, qd, qdd in zip(*random_states(rng, robot, STATES // 4)):
        w = np.concatenate([rng.normal(0, 30, 3), rng.normal(0, 3, 3)])
        tau = robot.idm(q, qd, qdd) + rng.normal(0.0, 5.0, robot.dof)
        fext = _wrench_as_pinocchio_fext(model, data, q, w)
        expect = pin.aba(model, data, q, qd, tau - friction_and_offsets(robot, qd, "motor"), fext)
        close(robot.forward(q, qd, tau, wrench=w), expect, rtol=1e-9)


def test_forward_dynamics_refuses_non_physical_inertia(lwr4):
    p = lwr4.parameters().reshape(7, 17).copy()
    p[:, IDX["Ia"]] = 0.0
    p[:, IDX["ZZ"]] = -10.0
    bad = lwr4.with_parameters(p.ravel(), check_consistency=False)
    with pytest.raises(ArithmeticError, match="not positive definite"):
        bad.forward(np.zeros(7), np.zeros(7), np.zeros(7))


def test_forward_inverts_idm(setup):
    robot, _, _, rng = setup
    for q, qd, qdd in zip(*random_states(rng, robot, STATES)):
        close(robot.forward(q, qd, robot.idm(q, qd, qdd)), qdd, rtol=1e-9)


def _wrench_as_pinocchio_fext(model, data, q, wrench):
    """The environment's reaction -w on the tool, as a force on the last joint in
    its local frame (what Pinocchio's rnea takes)."""
    pin.forwardKinematics(model, data, q)
    last = model.njoints - 1
    r = data.oMi[last].rotation
    p_ne = model.frames[model.getFrameId(TOOL_FRAME)].placement.translation
    f = r.T @ -wrench[:3]
    m = r.T @ -wrench[3:] + np.cross(p_ne, f)
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    fext[last] = pin.Force(f, m)
    return fext


def test_end_effector_wrench_matches_pinocchio_and_jacobian_transpose(setup):
    # wrench = (f, m) exerted by the tool on the environment at the tool point,
    # world frame: τ(w) = τ(0) + Jᵀ w, and Pinocchio's rnea with the reaction as fext.
    robot, model, data, rng = setup
    for q, qd, qdd in zip(*random_states(rng, robot, STATES // 2)):
        w = np.concatenate([rng.normal(0, 30, 3), rng.normal(0, 3, 3)])
        tau = robot.idm(q, qd, qdd, wrench=w)
        expect = pin.rnea(model, data, q, qd, qdd, _wrench_as_pinocchio_fext(model, data, q, w))
        close(tau - friction_and_offsets(robot, qd, "motor"), expect)
        close(tau, robot.idm(q, qd, qdd) + robot.jacobian(q).T @ w)
        close(robot.h(q, qd, wrench=w), robot.h(q, qd) + robot.jacobian(q).T @ w)


def test_friction_and_offsets_closed_form(robots):
    # Motor minus link = Ia q̈ + Fvm q̇ + Fcm sign q̇ + offm - offl; link minus rigid
    # body = Fvl q̇ + Fcl sign q̇ + offl; a joint at rest has no Coulomb term.
    # A handful of products on top of the same rigid-body torque: 1e-12 relative.
    rng = np.random.default_rng(5)
    for robot in robots.values():
        rigid = without_friction(robot)
        p = robot.parameters().reshape(robot.dof, 17)
        for k, (q, qd, qdd) in enumerate(zip(*random_states(rng, robot, 50))):
            if k % 3 == 0:
                qd[k % robot.dof] = 0.0
            motor, link = robot.idm(q, qd, qdd), robot.idm(q, qd, qdd, side="link")
            base = rigid.idm(q, qd, qdd, side="link")
            s = np.sign(qd)
            dm = (
                p[:, IDX["Ia"]] * qdd
                + p[:, IDX["Fvm"]] * qd
                + p[:, IDX["Fcm"]] * s
                + p[:, IDX["offm"]]
                - p[:, IDX["offl"]]
            )
            dl = p[:, IDX["Fvl"]] * qd + p[:, IDX["Fcl"]] * s + p[:, IDX["offl"]]
            close(motor - link, dm, rtol=1e-12, floor=np.abs(motor).max())
            close(link - base, dl, rtol=1e-12, floor=np.abs(link).max())
            close(rigid.idm(q, qd, qdd) - base, p[:, IDX["Ia"]] * qdd, rtol=1e-12, floor=np.abs(base).max())


def _inertia_derivatives(robot, q, eps=1e-5):
    """∂A/∂q_k by central differences: truncation ~eps²·|A'''|, rounding
    ~1e-16·|A|/eps, both near 1e-10 relative."""
    n = robot.dof
    out = np.empty((n, n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = eps
        out[k] = (robot.inertia(q + e) - robot.inertia(q - e)) / (2 * eps)
    return out


def test_coriolis_christoffel_and_skew_symmetry(setup):
    # C from the Christoffel symbols of A (finite differences of A): C q̇ must be
    # H - G (friction removed); Ȧ - 2C must be skew-symmetric, with Pinocchio's
    # computeCoriolisMatrix as an oracle for C itself. Finite differences limit
    # this to about 1e-9 relative; 1e-7 is asked.
    robot, model, data, rng = setup
    rigid = without_friction(robot)
    for q, qd, _ in zip(*random_states(rng, robot, 10)):
        da = _inertia_derivatives(rigid, q)  # da[k, i, j] = ∂A_ij/∂q_k
        c = 0.5 * (np.einsum("kij,k->ij", da, qd) + np.einsum("jik,k->ij", da, qd) - np.einsum("ijk,k->ij", da, qd))
        a_dot = np.einsum("kij,k->ij", da, qd)
        c_pin = pin.computeCoriolisMatrix(model, data, q, qd)
        scale = max(np.abs(c_pin).max(), 1e-3)
        assert np.abs(c @ qd - (rigid.h(q, qd) - rigid.gravity(q))).max() <= 1e-7 * max(np.abs(c @ qd).max(), 1e-3)
        np.testing.assert_allclose(c_pin @ qd, rigid.h(q, qd) - rigid.gravity(q), rtol=0, atol=RTOL * scale)
        skew = a_dot - 2 * c_pin
        assert np.abs(skew + skew.T).max() <= 1e-7 * scale
        assert abs(qd @ (a_dot - 2 * c) @ qd) <= 1e-7 * scale * (qd @ qd)


def test_regressor_times_parameters_is_idm(setup):
    # W χ = IDM for any χ (linearity; consistency not needed), motor and link side.
    robot, _, _, rng = setup
    for k, (q, qd, qdd) in enumerate(zip(*random_states(rng, robot, 15))):
        chi = rng.normal(0.0, 1.0, 17 * robot.dof)
        other = robot.with_parameters(chi, check_consistency=False)
        if k % 5 == 0:
            qd[0] = 0.0
        for side in ("motor", "link"):
            w = robot.regressor(q, qd, qdd, side=side)
            tau = other.idm(q, qd, qdd, side=side)
            close(w @ chi, tau, rtol=1e-12 * 17 * robot.dof, floor=np.abs(w).max())


def test_regressor_columns_are_unit_parameter_robots(robots):
    # Column k is the IDM of a robot whose only parameter is χ_k = 1 (a massless
    # link with a unit inertia element, say: not physical, hence no check).
    rng = np.random.default_rng(9)
    for name in ("lwr4", "random6", "random3"):
        robot = robots[name]
        p = 17 * robot.dof
        q, qd, qdd = (x[0] for x in random_states(rng, robot, 1))
        for side in ("motor", "link"):
            w = robot.regressor(q, qd, qdd, side=side)
            assert w.shape == (robot.dof, p)
            for k in range(p):
                unit = robot.with_parameters(np.eye(p)[k], check_consistency=False)
                close(w[:, k], unit.idm(q, qd, qdd, side=side), rtol=1e-12)
            if side == "link":
                for key in ("Ia", "Fvm", "Fcm", "offm"):
                    assert not w[:, IDX[key] :: 17].any(), f"link-side column {key} not zero"


def test_batch_calls_equal_per_state_calls(setup):
    robot, _, _, rng = setup
    q, qd, qdd = random_states(rng, robot, 10)
    for side in ("motor", "link"):
        tau = robot.idm_batch(q, qd, qdd, side=side)
        w = robot.regressor_batch(q, qd, qdd, side=side)
        assert tau.shape == (10, robot.dof) and w.shape == (10, robot.dof, 17 * robot.dof)
        for k in range(10):
            np.testing.assert_array_equal(tau[k], robot.idm(q[k], qd[k], qdd[k], side=side))
            np.testing.assert_array_equal(w[k], robot.regressor(q[k], qd[k], qdd[k], side=side))
