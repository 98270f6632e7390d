"""The MJCF writer against MuJoCo itself: the compiled model must have the
robot's dynamics (docs/model.md §5–§8, §21).

MuJoCo computes the same quantities as the core by different means (bodies
with their inertia in principal axes, composite rigid body and recursive
Newton–Euler in world-aligned centre-of-mass frames), so agreement is a
check of the writer (frames, inertia transfer, axes, armature, gravity) and
of the core at once.

Tolerance: 1e-9 relative to the torque scale (the largest |torque| over the
sample). Both sides are double precision; the written numbers round-trip
exactly (repr), and the eigen-decomposition of each inertia and the
quaternions add rounding of order 1e-16 relative, amplified by a few levels
of the recursion (measured: 1e-15 with MuJoCo 4.0.1 and 3.1.6). A modelling
error (a wrong axis, a transfer term, a missing armature, gravity in the
wrong frame) shows up at 1e-3 or more.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import lwrsim
from lwrsim.plants.mujoco import MjcfError, load_model, to_mjcf, write_mjcf

RTOL = 1e-9
SAMPLES = 200
FRICTION = ("Fvm", "Fcm", "offm", "Fvl", "Fcl", "offl")


def full_inertia(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    out = np.zeros((m.nv, m.nv))
    if hasattr(d, "qM"):  # MuJoCo 3.x signature
        mujoco.mj_fullM(m, out, d.qM)
    else:
        mujoco.mj_fullM(m, d, out)
    return out


def without_friction(robot: lwrsim.Robot) -> lwrsim.Robot:
    chi = robot.parameters().reshape(robot.dof, 17).copy()
    for key in FRICTION:
        chi[:, lwrsim.PARAM_NAMES.index(key)] = 0.0
    return robot.with_parameters(chi.ravel())


def random_link(rng: np.random.Generator) -> dict:
    """Physically consistent parameters: principal moments meeting the triangle
    inequality, a random orientation and centre of mass, moved to O_j."""
    mass = rng.uniform(0.5, 5.0)
    a, b = rng.uniform(0.01, 0.1, size=2)
    moments = np.array([a, b, rng.uniform(abs(a - b) + 0.002, a + b - 0.002)])
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    i_c = rot @ np.diag(moments) @ rot.T
    c = rng.uniform(-0.15, 0.15, size=3)
    j_o = i_c + mass * (c @ c * np.eye(3) - np.outer(c, c))
    ms = mass * c
    return {
        "Ia": rng.uniform(0.0, 2.0), "Fvm": rng.uniform(0, 5), "Fcm": rng.uniform(0, 3), "offm": rng.normal(),
        "XX": j_o[0, 0], "XY": j_o[0, 1], "XZ": j_o[0, 2], "YY": j_o[1, 1], "YZ": j_o[1, 2], "ZZ": j_o[2, 2],
        "MX": ms[0], "MY": ms[1], "MZ": ms[2], "M": mass,
        "Fvl": rng.uniform(0, 1), "Fcl": rng.uniform(0, 1), "offl": rng.normal(),
    }  # fmt: skip


def random_robot(seed: int = 7) -> lwrsim.Robot:
    """Five joints, the third prismatic, non-zero offsets everywhere, a tilted
    gravity and non-identity base and tool."""
    rng = np.random.default_rng(seed)
    joints = []
    for j in range(5):
        sigma = 1 if j == 2 else 0
        joints.append(
            {
                "name": f"j{j + 1}",
                "mdh": {
                    "sigma": sigma,
                    "alpha": float(rng.uniform(-np.pi, np.pi)),
                    "d": float(rng.uniform(-0.3, 0.3)),
                    "theta_offset": float(rng.uniform(-np.pi, np.pi)),
                    "r": float(rng.uniform(-0.3, 0.3)),
                },
                "parameters": random_link(rng),
                "limits": {
                    "q_min": -0.4 if sigma else -2.5,
                    "q_max": 0.6 if sigma else 2.8,
                    "qd_max": 2.0,
                    "tau_max": 150.0,
                },
            }
        )
    doc = {
        "name": "random_prismatic",
        "gravity": [1.2, -0.7, -9.7],
        "base": {"translation": [0.1, -0.2, 0.35], "bryant": [0.3, -0.5, 1.1]},
        "tool": {"translation": [0.02, 0.05, 0.12], "bryant": [-0.4, 0.2, 0.9]},
        "joints": joints,
    }
    return lwrsim.Robot.from_dict(doc, source="<random>")


ROBOTS = {"lwr": lambda: lwrsim.Robot.load(), "random_prismatic": random_robot}


def states(robot: lwrsim.Robot, count: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    q = robot.random_configurations(count, rng)
    qd = rng.normal(0.0, 1.5, size=q.shape)
    qdd = rng.normal(0.0, 4.0, size=q.shape)
    return q, qd, qdd


@pytest.mark.parametrize("which", sorted(ROBOTS))
def test_rigid_dynamics_match_mujoco(which):
    robot = without_friction(ROBOTS[which]())
    m = load_model(robot, friction=False)
    d = mujoco.MjData(m)
    q, qd, qdd = states(robot, SAMPLES)
    err = {"idm": 0.0, "inertia": 0.0, "h": 0.0}
    scale = {"idm": 0.0, "inertia": 0.0, "h": 0.0}
    for k in range(SAMPLES):
        d.qpos[:], d.qvel[:], d.qacc[:] = q[k], qd[k], qdd[k]
        mujoco.mj_inverse(m, d)
        assert d.nefc == 0  # no limit or friction constraint takes part
        tau = robot.idm(q[k], qd[k], qdd[k])  # motor side: includes Ia q̈
        a = robot.inertia(q[k])
        h = robot.h(q[k], qd[k])
        for key, ours, theirs in (
            ("idm", tau, d.qfrc_inverse),
            ("inertia", a, full_inertia(m, d)),
            ("h", h, d.qfrc_bias),  # Coriolis, centrifugal, gravity; no damping
        ):
            err[key] = max(err[key], float(np.abs(ours - theirs).max()))
            scale[key] = max(scale[key], float(np.abs(ours).max()))
    for key in err:
        assert err[key] <= RTOL * scale[key], f"{which} {key}: max error {err[key]:.3e}, scale {scale[key]:.3e}"


@pytest.mark.parametrize("which", sorted(ROBOTS))
def test_tool_site_matches_dgm(which):
    """The body chain and tool site sit where the core's DGM puts the tool."""
    robot = ROBOTS[which]()
    m = load_model(robot)
    d = mujoco.MjData(m)
    site = m.site("tool").id
    q, _, _ = states(robot, 50, seed=3)
    for k in range(len(q)):
        d.qpos[:] = q[k]
        mujoco.mj_kinematics(m, d)
        t = robot.dgm(q[k])
        np.testing.assert_allclose(d.site_xpos[site], t[:3, 3], atol=1e-12)
        np.testing.assert_allclose(d.site_xmat[site].reshape(3, 3), t[:3, :3], atol=1e-12)


@pytest.mark.parametrize("which", sorted(ROBOTS))
def test_friction_and_limits_are_written(which):
    robot = ROBOTS[which]()
    m = load_model(robot, friction=True)
    d = mujoco.MjData(m)
    chi = {k: robot.parameters().reshape(robot.dof, 17)[:, i] for i, k in enumerate(lwrsim.PARAM_NAMES)}
    fv = chi["Fvm"] + chi["Fvl"]
    np.testing.assert_array_equal(m.dof_damping, fv)
    np.testing.assert_array_equal(m.dof_frictionloss, chi["Fcm"] + chi["Fcl"])
    np.testing.assert_array_equal(m.dof_armature, chi["Ia"])
    np.testing.assert_array_equal(m.jnt_range, np.column_stack([robot.q_min, robot.q_max]))
    # The loop clips the command to ±tau_max; the motor range leaves room for the offset (one rule on both plants).
    room = robot.tau_max + np.abs(chi["offm"])
    np.testing.assert_array_equal(m.actuator_ctrlrange, np.column_stack([-room, room]))
    np.testing.assert_array_equal(m.actuator_forcerange, np.column_stack([-room, room]))
    np.testing.assert_array_equal(m.opt.gravity, robot.gravity_vector)
    # Geometry carries no mass: the bodies hold exactly the links' masses.
    np.testing.assert_array_equal(m.body_mass[1:], chi["M"])
    q, qd, _ = states(robot, 50, seed=5)
    for k in range(len(q)):
        d.qpos[:], d.qvel[:] = q[k], qd[k]
        mujoco.mj_forward(m, d)
        # Viscous friction is MuJoCo's damper: qfrc_damper = -Fv q̇ (exact product).
        np.testing.assert_allclose(d.qfrc_damper, -fv * qd[k], rtol=1e-15, atol=0)
    off = load_model(robot, friction=False)
    assert not off.dof_damping.any() and not off.dof_frictionloss.any()


def test_options_are_written():
    robot = lwrsim.Robot.load()
    for name, code in (("RK4", mujoco.mjtIntegrator.mjINT_RK4), ("euler", mujoco.mjtIntegrator.mjINT_EULER),
                       ("implicit", mujoco.mjtIntegrator.mjINT_IMPLICIT),
                       ("implicitfast", mujoco.mjtIntegrator.mjINT_IMPLICITFAST)):  # fmt: skip
        m = load_model(robot, timestep=2.5e-4, integrator=name)
        assert m.opt.integrator == code and m.opt.timestep == 2.5e-4
        assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert '<mujoco model="arm"' in to_mjcf(robot, name="arm")


@pytest.mark.parametrize("which", sorted(ROBOTS))
def test_written_file_loads_by_itself(tmp_path, which):
    robot = ROBOTS[which]()
    path = write_mjcf(robot, tmp_path / "robot.xml", integrator="RK4")
    assert [p.name for p in tmp_path.iterdir()] == ["robot.xml"]  # no temporary left
    from_file = mujoco.MjModel.from_xml_path(str(path))
    direct = load_model(robot, integrator="RK4")
    for field in ("body_mass", "body_inertia", "body_ipos", "body_pos", "body_quat", "dof_armature",
                  "dof_damping", "dof_frictionloss", "jnt_type", "jnt_range", "actuator_ctrlrange"):  # fmt: skip
        np.testing.assert_array_equal(getattr(from_file, field), getattr(direct, field), err_msg=field)
    expected = [mujoco.mjtJoint.mjJNT_SLIDE if s else mujoco.mjtJoint.mjJNT_HINGE for s in robot.mdh[:, 0]]
    np.testing.assert_array_equal(from_file.jnt_type, expected)


# --- refusals -------------------------------------------------------------------------


def _lwr_with(**changes) -> lwrsim.Robot:
    robot = lwrsim.Robot.load()
    chi = robot.parameters().reshape(robot.dof, 17).copy()
    for key, (joint, value) in changes.items():
        chi[joint, lwrsim.PARAM_NAMES.index(key)] = value
    return robot.with_parameters(chi.ravel(), check_consistency=False)


def test_refuses_inconsistent_inertia():
    # ZZ far below XX + YY - ... : the inertia about the centre of mass breaks the triangle inequality.
    robot = _lwr_with(ZZ=(2, 1e-6))
    with pytest.raises(MjcfError, match=r"joint 3 \(A3\): MuJoCo cannot represent this link"):
        to_mjcf(robot)


def test_refuses_zero_mass():
    robot = _lwr_with(M=(4, 0.0))
    with pytest.raises(MjcfError, match=r"joint 5 \(A5\).*mass must be > 0"):
        to_mjcf(robot)


def test_refuses_negative_armature():
    with pytest.raises(
        MjcfError, match=r"joint 2 \(A2\): MuJoCo cannot represent this link \(Ia: Ia must be >= 0, got -1\)"
    ):
        to_mjcf(_lwr_with(Ia=(1, -1.0)))


@pytest.mark.parametrize(
    "options, message",
    [
        ({"timestep": 0.0}, "timestep: expected a finite number > 0"),
        ({"timestep": math.nan}, "timestep: expected a finite number > 0"),
        ({"integrator": "verlet"}, "integrator: expected one of Euler, RK4, implicit, implicitfast"),
    ],
)
def test_refuses_bad_options(options, message):
    with pytest.raises(MjcfError, match=message):
        to_mjcf(lwrsim.Robot.load(), **options)


def test_refuses_non_robot():
    with pytest.raises(TypeError, match="expected an lwrsim.Robot"):
        to_mjcf("kuka_lwr4")
