"""URDF in and out, against Pinocchio's own URDF reader (buildModelFromUrdf) on
the same files: IDM, inertia matrix and tool pose to 1e-10 relative on random
states. The files are the LWR written by lwrsim and chains built here with random
xyz/rpy origins and axes, fixed joints (merged), fixed side branches, prismatic and
continuous joints, and the special cases of the MDH construction (parallel,
intersecting and coincident axes).

1e-10: both sides are exact algorithms in double precision on values of order 1;
what separates them is rounding (about 1e-15) amplified by the conversion of
placements into MDH rows and of inertias between frames, well under 1e-12 here.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import lwrsim
from lwrsim.model.urdf import UrdfError, UrdfWarning

RTOL = 1e-10


# --- building URDF files -----------------------------------------------------------------


def _f(x) -> str:
    return " ".join(repr(float(v)) for v in np.atleast_1d(x))


def _origin(xyz, rpy) -> str:
    return f'<origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/>'


def _inertial(rng) -> str:
    """A physically consistent inertial at a random place and orientation."""
    m = rng.uniform(0.5, 3.0)
    x, y, z = rng.uniform(0.002, 0.05, 3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q if np.linalg.det(q) > 0 else -q
    i = q @ np.diag([y + z, x + z, x + y]) @ q.T
    return (
        f'<inertial>{_origin(rng.uniform(-0.2, 0.2, 3), rng.uniform(-3, 3, 3))}<mass value="{_f(m)}"/>'
        f'<inertia ixx="{_f(i[0, 0])}" ixy="{_f(i[0, 1])}" ixz="{_f(i[0, 2])}" iyy="{_f(i[1, 1])}" '
        f'iyz="{_f(i[1, 2])}" izz="{_f(i[2, 2])}"/></inertial>'
    )


def _axis(rng) -> np.ndarray:
    a = rng.normal(size=3)
    return a / np.linalg.norm(a)


class Chain:
    """A URDF document built joint by joint."""

    def __init__(self, name="arm"):
        self.name = name
        self.links: list[str] = []
        self.joints: list[str] = []

    def link(self, name, body=""):
        self.links.append(f'<link name="{name}">{body}</link>')
        return name

    def joint(self, name, kind, parent, child, xyz, rpy, axis=None, limit=None, dynamics=None):
        parts = [
            f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>',
            _origin(xyz, rpy),
        ]
        if axis is not None:
            parts.append(f'<axis xyz="{_f(axis)}"/>')
        if limit is not None:
            parts.append(limit)
        if dynamics is not None:
            parts.append(dynamics)
        self.joints.append("".join(parts) + "</joint>")

    def text(self) -> str:
        return (
            f'<?xml version="1.0"?>\n<robot name="{self.name}">\n'
            + "\n".join(self.links + self.joints)
            + "\n</robot>\n"
        )

    def write(self, path):
        path.write_text(self.text())
        return path


def _moving(c: Chain, rng, k, kind, parent, child, xyz, rpy, axis):
    lim = (
        '<limit lower="-2.5" upper="2.5" effort="100" velocity="3"/>'
        if kind != "continuous"
        else '<limit effort="100" velocity="3"/>'
    )
    dyn = f'<dynamics damping="{_f(rng.uniform(0, 2))}" friction="{_f(rng.uniform(0, 2))}"/>'
    c.joint(f"j{k}", kind, parent, child, xyz, rpy, axis, lim, dyn)


def random_chain(rng, kinds, fixed_mid=True, sensors=True, name="random_arm") -> Chain:
    """root -> [fixed -> mid] -> moving -> link ... -> fixed -> tool, with fixed side
    branches (sensor links) off the moving links."""
    c = Chain(name)
    parent = c.link("root", _inertial(rng))  # fixed to the world: no part of the dynamics
    for k, kind in enumerate(kinds, start=1):
        if fixed_mid and k % 2 == 0:
            mid = c.link(f"mid{k}", _inertial(rng))
            c.joint(f"fix{k}", "fixed", parent, mid, rng.uniform(-0.3, 0.3, 3), rng.uniform(-3, 3, 3))
            parent = mid
        child = c.link(f"link{k}", _inertial(rng))
        _moving(c, rng, k, kind, parent, child, rng.uniform(-0.3, 0.3, 3), rng.uniform(-3, 3, 3), _axis(rng))
        if sensors and k % 3 == 1:
            s = c.link(f"sensor{k}", _inertial(rng))
            c.joint(f"sensor_fix{k}", "fixed", child, s, rng.uniform(-0.3, 0.3, 3), rng.uniform(-3, 3, 3))
        parent = child
    c.link("tool")  # a frame only: no inertial
    c.joint("tool_fix", "fixed", parent, "tool", rng.uniform(-0.2, 0.2, 3), rng.uniform(-3, 3, 3))
    return c


def special_chain(rng) -> Chain:
    """Parallel, intersecting, coincident and anti-parallel axes, axes along the
    frame axes, a prismatic joint parallel to a revolute one."""
    c = Chain("special_arm")
    parent = c.link("root")
    z = np.array([0.0, 0.0, 1.0])
    steps = [
        ("revolute", [0.1, 0.2, 0.3], [0, 0, 0], z),
        ("revolute", [0.4, 0.0, 0.0], [0, 0, 0], z),  # parallel to j1
        ("revolute", [0.0, 0.0, 0.2], [0, 0, 0], z),  # coincident with j2
        ("prismatic", [0.0, 0.0, 0.0], [math.pi / 2, 0, 0], z),  # intersecting j3 at right angles
        ("revolute", [0.0, 0.0, 0.3], [math.pi, 0, 0], z),  # anti-parallel... along j4's line
        ("revolute", [0.2, 0.1, 0.0], [0, 0, 0], [0.0, 1.0, 0.0]),
        ("revolute", [0.0, 0.0, 0.0], [0.3, -0.2, 0.1], _axis(rng)),  # intersecting, skew
    ]
    for k, (kind, xyz, rpy, axis) in enumerate(steps, start=1):
        child = c.link(f"link{k}", _inertial(rng))
        _moving(c, rng, k, kind, parent, child, xyz, rpy, axis)
        parent = child
    c.link("tool")
    c.joint("tool_fix", "fixed", parent, "tool", [0.0, 0.0, 0.1], [0.0, 0.0, 0.0])
    return c


# --- the reference -------------------------------------------------------------------


class PinReference:
    """Pinocchio's model of a URDF, called in lwrsim's joint order."""

    def __init__(self, path, tip, joint_names, model=None):
        self.model = model if model is not None else pin.buildModelFromUrdf(str(path))
        self.data = self.model.createData()
        self.frame = self.model.getFrameId(tip)
        ids = [self.model.getJointId(nm) for nm in joint_names]
        self.iq = [self.model.joints[i].idx_q for i in ids]
        self.nq = [self.model.joints[i].nq for i in ids]
        self.iv = np.array([self.model.joints[i].idx_v for i in ids])
        assert self.model.nv == len(joint_names)

    def q(self, q):
        out = pin.neutral(self.model)
        for i, n, x in zip(self.iq, self.nq, q):
            out[i : i + n] = [math.cos(x), math.sin(x)] if n == 2 else [x]  # continuous: (cos, sin)
        return out

    def _v(self, x):
        v = np.zeros(self.model.nv)
        v[self.iv] = x
        return v

    def idm(self, q, qd, qdd):
        m = self.model
        v = self._v(qd)
        tau = pin.rnea(m, self.data, self.q(q), v, self._v(qdd)) + m.damping * v + m.friction * np.sign(v)
        return tau[self.iv]

    def inertia(self, q):
        a = pin.crba(self.model, self.data, self.q(q))
        a = np.triu(a) + np.triu(a, 1).T
        return a[np.ix_(self.iv, self.iv)]

    def tool(self, q):
        pin.framesForwardKinematics(self.model, self.data, self.q(q))
        return self.data.oMf[self.frame].homogeneous


def _rel(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(np.linalg.norm(b), 1e-300)


def assert_matches(robot, ref, rng, count=20, ia=None):
    """IDM, inertia and tool pose of `robot` against `ref` at random states.
    `ia`: drive inertias the reference does not have (taken off lwrsim's side)."""
    n = robot.dof
    ia = np.zeros(n) if ia is None else ia
    worst = 0.0
    for q in robot.random_configurations(count, rng):
        qd = rng.uniform(-2, 2, n)
        qdd = rng.uniform(-5, 5, n)
        off = robot.parameters().reshape(n, 17)[:, 16]  # offl: no counterpart in URDF readers
        errs = (
            _rel(robot.idm(q, qd, qdd, side="link") - off, ref.idm(q, qd, qdd)),
            _rel(robot.inertia(q) - np.diag(ia), ref.inertia(q)),
            _rel(robot.dgm(q), ref.tool(q)),
        )
        assert max(errs) <= RTOL, (errs, q)
        worst = max(worst, *errs)
    return worst


# --- import ----------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_chain_matches_pinocchio(tmp_path, seed):
    rng = np.random.default_rng(seed)
    kinds = ["revolute", "prismatic", "revolute", "revolute", "prismatic", "revolute"]
    path = random_chain(rng, kinds).write(tmp_path / "arm.urdf")
    robot = lwrsim.Robot.from_urdf(path)
    assert robot.dof == 6 and robot.joint_names == [f"j{k}" for k in range(1, 7)]
    assert list(robot.revolute) == [k != "prismatic" for k in kinds]
    assert_matches(robot, PinReference(path, "tool", robot.joint_names), rng)


def test_special_axes_match_pinocchio(tmp_path):
    rng = np.random.default_rng(7)
    path = special_chain(rng).write(tmp_path / "special.urdf")
    robot = lwrsim.Robot.from_urdf(path)
    assert robot.dof == 7
    assert_matches(robot, PinReference(path, "tool", robot.joint_names), rng)


@pytest.mark.parametrize("tilt, snapped", [(1e-7, True), (1e-4, False)])
def test_nearly_parallel_axes_are_named(tmp_path, tilt, snapped):
    # MDH rows cannot place nearly parallel axes to rounding: the reader says so,
    # and the model is still as close as the docs promise (about the angle when
    # taken as parallel, about 2e-16/angle² otherwise).
    rng = np.random.default_rng(13)
    c = Chain("near")
    parent = c.link("root")
    for k, (xyz, rpy) in enumerate(
        [([0, 0, 0.1], [math.pi / 2, 0, 0]), ([0.4, 0, 0], [tilt, 0, 0]), ([0, 0, 0.1], [-math.pi / 2, 0, 0])], start=1
    ):
        child = c.link(f"link{k}", _inertial(rng))
        _moving(c, rng, k, "revolute", parent, child, xyz, rpy, [0.0, 0.0, 1.0])
        parent = child
    path = c.write(tmp_path / "near.urdf")
    with pytest.warns(UrdfWarning, match="joints 'j1' and 'j2' are 1.0e-0[47] rad from parallel") as record:
        robot = lwrsim.Robot.from_urdf(path, check_consistency=False)
    assert ("taken as parallel" in str(record[0].message)) == snapped
    ref = PinReference(path, "link3", robot.joint_names)
    q = robot.random_configurations(5, rng)
    err = max(_rel(robot.inertia(x), ref.inertia(x)) for x in q)
    assert err < (3 * tilt if snapped else 3e-16 / tilt**2), err


def test_continuous_joint_has_no_position_limits_and_matches(tmp_path):
    rng = np.random.default_rng(3)
    path = random_chain(rng, ["continuous", "revolute", "continuous"]).write(tmp_path / "c.urdf")
    robot = lwrsim.Robot.from_urdf(path)
    assert np.isinf(robot.q_min[0]) and np.isinf(robot.q_max[2]) and robot.q_max[1] == 2.5
    assert_matches(robot, PinReference(path, "tool", robot.joint_names), rng)


def test_limits_and_friction_carried_over(tmp_path):
    rng = np.random.default_rng(4)
    path = random_chain(rng, ["revolute", "prismatic"]).write(tmp_path / "arm.urdf")
    robot = lwrsim.Robot.from_urdf(path)
    model = pin.buildModelFromUrdf(str(path))
    chi = robot.parameters().reshape(2, 17)
    np.testing.assert_array_equal(chi[:, 14], model.damping)  # Fvl
    np.testing.assert_array_equal(chi[:, 15], model.friction)  # Fcl
    np.testing.assert_array_equal(chi[:, [0, 1, 2, 3, 16]], 0.0)  # no drive terms in a plain URDF
    np.testing.assert_array_equal(robot.q_min, [-2.5, -2.5])
    np.testing.assert_array_equal(robot.q_max, [2.5, 2.5])
    np.testing.assert_array_equal(robot.qd_max, [3.0, 3.0])
    np.testing.assert_array_equal(robot.tau_max, [100.0, 100.0])
    assert np.all(np.isinf(robot.qdd_max))
    # Total moving mass: every link below the first joint, fixed ones merged; root's excluded.
    total = sum(model.inertias[i].mass for i in range(1, model.njoints))
    assert robot.parameters().reshape(2, 17)[:, 13].sum() == pytest.approx(total, rel=1e-14)


def test_base_and_tip_choose_a_sub_chain(tmp_path):
    # base = a moving link: the joints above it are the world; tip = a middle link:
    # the joints below it are held at 0 (a warning names them).
    rng = np.random.default_rng(5)
    path = random_chain(rng, ["revolute"] * 5, fixed_mid=False, sensors=False).write(tmp_path / "arm.urdf")
    with pytest.warns(UrdfWarning, match="j5"):
        robot = lwrsim.Robot.from_urdf(path, base="link1", tip="link4")
    assert robot.joint_names == ["j2", "j3", "j4"]
    full = pin.buildModelFromUrdf(str(path))
    # Pinocchio: j1 and j5 locked at 0; its world is the root, lwrsim's is link1 (= root at q1 = 0).
    reduced = pin.buildReducedModel(full, [full.getJointId("j1"), full.getJointId("j5")], pin.neutral(full))
    ref = PinReference(path, "link4", robot.joint_names, model=reduced)
    d = full.createData()
    pin.framesForwardKinematics(full, d, pin.neutral(full))
    link1 = d.oMf[full.getFrameId("link1")].homogeneous
    # Gravity as lwrsim sees it: in the base link's frame.
    with pytest.warns(UrdfWarning, match="j5"):
        robot = lwrsim.Robot.from_urdf(path, base="link1", tip="link4", gravity=link1[:3, :3].T @ [0, 0, -9.81])

    class InBase(PinReference):
        def tool(self, q):
            return np.linalg.inv(link1) @ super().tool(q)

    ref.__class__ = InBase
    assert_matches(robot, ref, rng)


def test_lwr_file_matches_pinocchio_and_reads_back_exactly(tmp_path):
    # lwrsim -> URDF -> Pinocchio (the rigid body, friction) and -> lwrsim (everything).
    rng = np.random.default_rng(6)
    lwr = lwrsim.Robot.load()
    path = lwr.save_urdf(tmp_path / "lwr.urdf")
    ia = lwr.parameters().reshape(7, 17)[:, 0]
    worst = assert_matches(lwr, PinReference(path, "tool", lwr.joint_names), rng, ia=ia)
    assert worst < 1e-12
    back = lwrsim.Robot.from_urdf(path)
    np.testing.assert_allclose(back.mdh, lwr.mdh, rtol=0, atol=1e-15)  # the same MDH table
    np.testing.assert_allclose(back.parameters(), lwr.parameters(), rtol=1e-13, atol=1e-16)
    for key in ("q_min", "q_max", "qd_max", "qdd_max", "tau_max", "gravity_vector", "base", "tool"):
        np.testing.assert_allclose(getattr(back, key), getattr(lwr, key), rtol=1e-15, atol=1e-15, err_msg=key)
    assert back.description == lwr.description and back.name == lwr.name
    for q in lwr.random_configurations(10, rng):
        qd, qdd = rng.uniform(-2, 2, 7), rng.uniform(-5, 5, 7)
        assert _rel(back.idm(q, qd, qdd), lwr.idm(q, qd, qdd)) <= RTOL


def test_random_chain_round_trips_through_export(tmp_path):
    # URDF -> lwrsim -> URDF: Pinocchio on the written file agrees with Pinocchio on
    # the original, and lwrsim reads its own file back to the same model.
    rng = np.random.default_rng(8)
    path = random_chain(rng, ["revolute", "prismatic", "revolute", "continuous"]).write(tmp_path / "in.urdf")
    # link4 carries a sensor and the tool: the default tip would stop at link4.
    assert lwrsim.Robot.from_urdf(path).info.urdf["tip"] == "link4"
    robot = lwrsim.Robot.from_urdf(path, tip="tool")
    out = robot.save_urdf(tmp_path / "out.urdf")
    assert_matches(robot, PinReference(out, "tool", robot.joint_names), rng)
    back = lwrsim.Robot.from_urdf(out)
    np.testing.assert_allclose(back.parameters(), robot.parameters(), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(back.mdh, robot.mdh, rtol=0, atol=1e-12)
    assert_matches(back, PinReference(path, "tool", robot.joint_names), rng)


def test_robot_load_and_scenarios_take_a_urdf(tmp_path):
    lwr = lwrsim.Robot.load()
    path = lwr.save_urdf(tmp_path / "lwr.urdf")
    assert lwrsim.Robot.load(path).dof == 7
    # A run on the URDF robot is the run on the TOML robot.
    base = lwrsim.run("validate", plant="analytic")
    res = lwrsim.run("validate", plant="analytic", out=tmp_path / "run", **{"robot.name": str(path)})
    assert res.robot.source == str(path)
    np.testing.assert_allclose(res.q, base.q, rtol=0, atol=1e-12)
    assert (tmp_path / "run" / "robot.urdf").is_file()


# --- public robot files ------------------------------------------------------------------

PUBLIC = Path(__file__).parent / "data" / "urdf"


@pytest.mark.parametrize(
    "name, base, tip, dof",
    [
        ("panda.urdf", None, None, 7),  # the chain ends where it splits into the fingers, held at 0
        ("panda.urdf", None, "panda_link8", 7),
        ("ur5_robot.urdf", None, None, 6),
        ("baxter.urdf", "torso", "left_gripper", 7),  # a tree: the head and the right arm hang off the static torso
    ],
)
def test_public_urdf_matches_pinocchio(name, base, tip, dof):
    path = PUBLIC / name
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UrdfWarning)  # no meshes are shipped
        robot = lwrsim.Robot.from_urdf(path, base=base, tip=tip)
    assert robot.dof == dof
    if name == "panda.urdf" and tip is None:
        assert robot.info.urdf["tip"] == "panda_hand"
    base, tip = robot.info.urdf["base"], robot.info.urdf["tip"]
    # Pinocchio reads the whole tree: the joints outside the chain are held at 0,
    # and its world is the root link, lwrsim's the base link.
    full = pin.buildModelFromUrdf(str(path))
    lock = [i for i in range(1, full.njoints) if full.names[i] not in robot.joint_names]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    world_base = data.oMf[model.getFrameId(base)].homogeneous
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UrdfWarning)
        robot = lwrsim.Robot.from_urdf(path, base=base, tip=tip, gravity=world_base[:3, :3].T @ model.gravity.linear)

    class InBase(PinReference):
        def tool(self, q):
            return np.linalg.inv(world_base) @ super().tool(q)

    assert_matches(robot, InBase(path, tip, robot.joint_names, model=model), np.random.default_rng(12))


# --- meshes ----------------------------------------------------------------------------


def test_meshes_are_kept_and_a_missing_package_is_a_warning(tmp_path):
    rng = np.random.default_rng(9)
    c = random_chain(rng, ["revolute", "revolute"], fixed_mid=False, sensors=False)
    (tmp_path / "pkg" / "meshes").mkdir(parents=True)
    (tmp_path / "pkg" / "meshes" / "l1.stl").write_text("solid l1\nendsolid l1\n")
    c.links[1] = c.links[1].replace(
        "</link>",
        '<visual><origin xyz="0 0 0.1"/><geometry>'
        '<mesh filename="package://pkg/meshes/l1.stl"/></geometry></visual></link>',
    )
    c.links[2] = c.links[2].replace(
        "</link>",
        '<visual><geometry><mesh filename="package://nowhere/l2.dae" scale="2 2 2"/></geometry></visual></link>',
    )
    (tmp_path / "urdf").mkdir()
    path = c.write(tmp_path / "urdf" / "arm.urdf")
    with pytest.warns(
        UrdfWarning, match="meshes of 'link2' are not found .link 'link2': 'package://nowhere/l2.dae'"
    ) as record:
        robot = lwrsim.Robot.from_urdf(path)
    assert "link1" not in str(record[0].message)
    vis = {v["link"]: v for v in robot.info.urdf_visuals}
    assert vis["link1"]["file"] == str(tmp_path / "pkg" / "meshes" / "l1.stl")
    assert vis["link2"]["file"] is None and list(vis["link2"]["scale"]) == [2, 2, 2]
    # The dynamics are there all the same, and the references survive an export.
    assert_matches(robot, PinReference(path, "tool", robot.joint_names), rng, count=3)
    text = robot.save_urdf(tmp_path / "out.urdf").read_text()
    assert "package://pkg/meshes/l1.stl" in text and "package://nowhere/l2.dae" in text


# --- bad input -----------------------------------------------------------------------


def _bad(tmp_path, edit) -> str:
    rng = np.random.default_rng(10)
    c = random_chain(rng, ["revolute", "revolute", "revolute"], fixed_mid=False, sensors=False)
    edit(c)
    path = c.write(tmp_path / "bad.urdf")
    with pytest.raises(UrdfError) as e:
        lwrsim.Robot.from_urdf(path)
    assert str(path) in str(e.value)
    return str(e.value)


@pytest.mark.parametrize("kind", ["planar", "floating"])
def test_unsupported_joint_type_is_named(tmp_path, kind):
    def edit(c):
        c.joints[1] = c.joints[1].replace('type="revolute"', f'type="{kind}"')

    msg = _bad(tmp_path, edit)
    assert "'j2'" in msg and kind in msg


def test_branch_in_the_way_is_named(tmp_path):
    def edit(c):
        c.link(
            "extra", '<inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>'
        )
        c.joint(
            "side",
            "revolute",
            "link1",
            "extra",
            [0, 0, 0.1],
            [0, 0, 0],
            [1, 0, 0],
            '<limit lower="-1" upper="1" effort="1" velocity="1"/>',
        )

    msg = _bad(tmp_path, edit)
    assert "the chain branches at link 'link1'" in msg and "side" in msg
    # With a tip chosen, the branch is in the way of the chain.
    rng = np.random.default_rng(10)
    c = random_chain(rng, ["revolute", "revolute", "revolute"], fixed_mid=False, sensors=False)
    edit(c)
    path = c.write(tmp_path / "tree.urdf")
    with pytest.raises(UrdfError, match="joint 'side' .*branches off the chain at link 'link1'"):
        lwrsim.Robot.from_urdf(path, tip="tool")


def test_loop_is_named(tmp_path):
    def edit(c):
        c.joint(
            "closing",
            "revolute",
            "link3",
            "link1",
            [0, 0, 0.1],
            [0, 0, 0],
            [1, 0, 0],
            '<limit lower="-1" upper="1" effort="1" velocity="1"/>',
        )

    msg = _bad(tmp_path, edit)
    assert "link 'link1'" in msg and "'closing'" in msg and "loop" in msg


def test_mimic_joint_in_the_chain_is_named(tmp_path):
    def edit(c):
        c.joints[2] = c.joints[2].replace("</joint>", '<mimic joint="j2" multiplier="1"/></joint>')

    msg = _bad(tmp_path, edit)
    assert "joint 'j3' mimics joint 'j2'" in msg


def test_missing_inertial_is_named(tmp_path):
    def edit(c):
        c.links[2] = '<link name="link2"/>'

    msg = _bad(tmp_path, edit)
    assert "link 'link2'" in msg and "j2" in msg and "<inertial>" in msg


def test_missing_limit_and_unknown_links_are_named(tmp_path):
    def no_limit(c):
        c.joints[0] = c.joints[0].replace('<limit lower="-2.5" upper="2.5" effort="100" velocity="3"/>', "")

    assert "joint 'j1'" in _bad(tmp_path, no_limit) and "<limit>" in _bad(tmp_path, no_limit)
    rng = np.random.default_rng(11)
    path = random_chain(rng, ["revolute"]).write(tmp_path / "one.urdf")
    with pytest.raises(UrdfError, match="tip link 'hand' is not a <link>"):
        lwrsim.Robot.from_urdf(path, tip="hand")
    with pytest.raises(UrdfError, match="tip link 'root' is not below base link 'link1'"):
        lwrsim.Robot.from_urdf(path, base="link1", tip="root")
    (tmp_path / "junk.urdf").write_text("<robot name='x'><link name='a'>")
    with pytest.raises(UrdfError, match="not a readable URDF"):
        lwrsim.Robot.from_urdf(tmp_path / "junk.urdf")


# --- hardened reading: nothing expanded, nothing fetched --------------------------------


def _refused(tmp_path, prolog: str, body: str = "", name: str = "evil.urdf") -> str:
    """The message of reading a valid one-joint URDF with `prolog` before its root
    element (and `body` inside <robot>); the file must be named in it."""
    rng = np.random.default_rng(14)
    text = random_chain(rng, ["revolute"]).text().replace('<?xml version="1.0"?>\n', "")
    path = tmp_path / name
    path.write_text('<?xml version="1.0"?>\n' + prolog + "\n" + text.replace("</robot>", body + "</robot>"))
    with pytest.raises(UrdfError) as e:
        lwrsim.Robot.from_urdf(path)
    assert str(path) in str(e.value)
    return str(e.value)


def test_billion_laughs_is_refused(tmp_path):
    # Ten levels of ten references: 10^9 "lol" if expanded. Refused at the first declaration.
    decls = '<!ENTITY lol0 "lol">' + "".join(f'<!ENTITY lol{k} "{f"&lol{k - 1};" * 10}">' for k in range(1, 10))
    msg = _refused(
        tmp_path,
        f"<!DOCTYPE robot [{decls}]>",
        '<lwrsim:description xmlns:lwrsim="https://lwrsim.invalid/urdf">&lol9;</lwrsim:description>',
    )
    assert "entity declaration (<!ENTITY lol0 ...>) is refused" in msg


def test_external_entity_is_refused(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("not for a robot file")
    msg = _refused(
        tmp_path,
        f'<!DOCTYPE robot [<!ENTITY ext SYSTEM "{secret.as_uri()}">]>',
        '<lwrsim:description xmlns:lwrsim="https://lwrsim.invalid/urdf">&ext;</lwrsim:description>',
    )
    assert f"an external entity declaration (<!ENTITY ext SYSTEM '{secret.as_uri()}'>) is refused" in msg
    # A parameter entity (read while the DOCTYPE is parsed) and an external DTD: refused too.
    msg = _refused(tmp_path, f'<!DOCTYPE robot [<!ENTITY % p SYSTEM "{secret.as_uri()}"> %p;]>')
    assert "external entity declaration (<!ENTITY % p SYSTEM" in msg and "refused" in msg
    msg = _refused(tmp_path, '<!DOCTYPE robot SYSTEM "http://example.invalid/robot.dtd">')
    assert "external document ('http://example.invalid/robot.dtd')" in msg and "refused" in msg


def test_doctype_is_refused(tmp_path):
    msg = _refused(tmp_path, "<!DOCTYPE robot>")
    assert "a DOCTYPE (<!DOCTYPE robot ...>) is refused" in msg
    # An entity that no DOCTYPE declares is an error of the XML itself.
    msg = _refused(
        tmp_path, "", '<lwrsim:description xmlns:lwrsim="https://lwrsim.invalid/urdf">&nowhere;</lwrsim:description>'
    )
    assert "not a readable URDF: undefined entity" in msg


def test_bad_numbers_and_elements_are_named(tmp_path):
    def origin(c):
        c.joints[1] = c.joints[1].replace('<origin xyz="', '<origin xyz="1 ', 1)

    assert "joint 'j2': <origin xyz>" in _bad(tmp_path, origin) and "expected 3 numbers, got 4" in _bad(
        tmp_path, origin
    )

    def inertia(c):
        c.links[1] = re.sub(r' ixy="[^"]*"', "", c.links[1])

    assert "link 'link1': <inertia> has no 'ixy' attribute" in _bad(tmp_path, inertia)

    def damping(c):
        c.joints[0] = re.sub(r'damping="[^"]*"', 'damping="soft"', c.joints[0])

    assert "joint 'j1': <dynamics damping> = 'soft' is not a number" in _bad(tmp_path, damping)


# --- the command -----------------------------------------------------------------------


def _lwrsim(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "lwrsim.cli", *args], capture_output=True, text=True, cwd=cwd, check=False
    )


@pytest.mark.slow
def test_cli_robot_export_and_errors(tmp_path):
    p = _lwrsim("export", "kuka_lwr4", "--urdf", "lwr.urdf", "--mjcf", "lwr.xml", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    lwr = lwrsim.Robot.load()
    back = lwrsim.Robot.load(tmp_path / "lwr.urdf")
    np.testing.assert_allclose(back.parameters(), lwr.parameters(), rtol=1e-13, atol=1e-16)
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(tmp_path / "lwr.xml"))
    data = mujoco.MjData(model)
    q = np.array([0.3, -0.5, 0.8, 1.2, -0.4, 0.9, 0.2])
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    m = np.zeros((7, 7))
    if hasattr(data, "qM"):  # MuJoCo 3.x signature
        mujoco.mj_fullM(model, m, data.qM)
    else:
        mujoco.mj_fullM(model, data, m)
    assert _rel(m, lwr.inertia(q)) <= RTOL

    p = _lwrsim("robot", "lwr.urdf", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "Modified DH table" in p.stdout and "A7" in p.stdout
    p = _lwrsim("robot", "lwr.urdf", "--tip", "link_A4", cwd=tmp_path)
    assert p.returncode == 0 and "A5" not in p.stdout.split("Standard parameters")[0], p.stdout

    (tmp_path / "bad.urdf").write_text(
        (tmp_path / "lwr.urdf").read_text().replace('name="A3" type="revolute"', 'name="A3" type="planar"')
    )
    p = _lwrsim("robot", "bad.urdf", cwd=tmp_path)
    assert p.returncode == 2
    assert p.stderr.startswith("lwrsim: error: ") and "joint 'A3'" in p.stderr and "planar" in p.stderr
