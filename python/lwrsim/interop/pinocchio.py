"""The same serial chain as a Pinocchio model.

Used by the tests as an independent reference (RNEA, CRBA, ABA) and by the
benchmarks as a peer. Pinocchio is optional: it is imported only when a model
is built.
"""

from __future__ import annotations

import numpy as np

from ..errors import UsageError
from ..model.robot import PARAM_NAMES, PARAMS_PER_JOINT

TOOL_FRAME = "tool"
"""Name of the operational frame added at the tool point (nTE on the last joint)."""


def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def mdh_placement(alpha: float, d: float, theta_offset: float, r: float) -> np.ndarray:
    """Rot(x, alpha) Trans(x, d) Rot(z, theta_offset) Trans(z, r) as a 4x4 matrix:
    frame j relative to frame j-1 at q_j = 0 (docs/model.md §2). The joint motion
    (Rot(z, q) or Trans(z, q)) commutes with Rot(z, .) Trans(z, .), so this is the
    placement of a Pinocchio RZ or PZ joint."""
    t = np.eye(4)
    t[:3, :3] = _rot_x(alpha) @ _rot_z(theta_offset)
    t[:3, 3] = [d, -r * np.sin(alpha), r * np.cos(alpha)]
    return t


def link_inertia(chi_j: np.ndarray):
    """Mass, centre of mass and inertia about the centre of mass of one link
    from its standard parameters (J about O_j, tensor elements)."""
    p = dict(zip(PARAM_NAMES, np.asarray(chi_j, dtype=float)))
    m = p["M"]
    ms = np.array([p["MX"], p["MY"], p["MZ"]])
    j_o = np.array([[p["XX"], p["XY"], p["XZ"]], [p["XY"], p["YY"], p["YZ"]], [p["XZ"], p["YZ"], p["ZZ"]]])
    c = ms / m
    i_c = j_o - m * (c @ c * np.eye(3) - np.outer(c, c))
    return m, c, i_c


def to_pinocchio(robot):
    """A ``pinocchio.Model`` of `robot`: one RZ (revolute) or PZ (prismatic) joint
    per MDH row, the base transform folded into the first joint's placement,
    inertias about the centres of mass, armature = Ia, the robot's gravity, and a
    frame named ``"tool"`` at the tool point. Friction and offsets have no
    counterpart in Pinocchio and are left out. Every link mass must be > 0."""
    import pinocchio as pin

    model = pin.Model()
    model.name = robot.name
    chi = robot.parameters()
    parent = 0
    for j, (row, name) in enumerate(zip(robot.mdh, robot.joint_names)):
        sigma, alpha, d, theta_offset, r = row
        placement = mdh_placement(alpha, d, theta_offset, r)
        if j == 0:
            placement = robot.base @ placement
        joint = pin.JointModelRZ() if sigma == 0 else pin.JointModelPZ()
        parent = model.addJoint(parent, joint, pin.SE3(placement[:3, :3], placement[:3, 3]), name)
        m, c, i_c = link_inertia(chi[PARAMS_PER_JOINT * j : PARAMS_PER_JOINT * (j + 1)])
        if not m > 0:
            raise UsageError(f"joint {j + 1} ({name}): Pinocchio needs a mass > 0, got {m}")
        model.appendBodyToJoint(parent, pin.Inertia(m, c, i_c), pin.SE3.Identity())
    tool = robot.tool
    model.addFrame(pin.Frame(TOOL_FRAME, parent, 0, pin.SE3(tool[:3, :3], tool[:3, 3]), pin.FrameType.OP_FRAME))
    model.armature = np.array([chi[PARAMS_PER_JOINT * j + PARAM_NAMES.index("Ia")] for j in range(robot.dof)])
    model.gravity.linear = np.asarray(robot.gravity_vector, dtype=float)
    return model
