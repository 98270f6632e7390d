"""MuJoCo as an independent multibody engine for lwrsim robots (SPEC.md 7).

:func:`to_mjcf` writes any :class:`lwrsim.Robot` out as a self-contained MJCF
model: one body per joint at the MDH frame, the link inertia about its centre
of mass, hinge (revolute) or slide (prismatic) joints along the frame's z axis,
armature = Ia, damping = Fvm + Fvl, frictionloss = Fcm + Fcl, torque motors
limited to ±tau_max, the robot's gravity, contacts off. Geometry is for display
only and carries no mass. :class:`MujocoPlant` simulates that model behind the
common plant interface (``reset``, ``step``, ``measurement``).
"""

from __future__ import annotations

import math
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from ..robot import PARAM_NAMES, Robot

__all__ = ["MjcfError", "MujocoPlantError", "MujocoPlant", "to_mjcf", "load_model", "write_mjcf"]

# MuJoCo's spelling of each integrator, keyed by a case-insensitive name.
_INTEGRATORS = {"euler": "Euler", "rk4": "RK4", "implicit": "implicit", "implicitfast": "implicitfast"}

_P = {name: k for k, name in enumerate(PARAM_NAMES)}


class MjcfError(ValueError):
    """A robot (or option) that cannot be written as a MuJoCo model, and why."""


class MujocoPlantError(RuntimeError):
    """MuJoCo flagged the simulation as failed (diverged or bad input)."""


def _f(x: float) -> str:
    # repr is the shortest string that reads back as the same double: the model
    # MuJoCo compiles carries exactly the robot's numbers.
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def _quat(rot: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).ravel())
    return q


def _mdh_fixed(alpha: float, d: float, theta: float, r: float) -> np.ndarray:
    """Rot(x, alpha) Trans(x, d) Rot(z, theta) Trans(z, r) (SPEC.md 1)."""
    ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    return np.array(
        [
            [ct, -st, 0.0, d],
            [ca * st, ca * ct, -sa, -r * sa],
            [sa * st, sa * ct, ca, r * ca],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def _check_transform(label: str, t: np.ndarray) -> None:
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        raise MjcfError(f"{label} transform: expected a finite 4x4 matrix")
    rot = t[:3, :3]
    if np.abs(rot.T @ rot - np.eye(3)).max() > 1e-9 or np.linalg.det(rot) < 0:
        raise MjcfError(f"{label} transform: its 3x3 block is not a rotation (MuJoCo frames are rigid)")


def _check_robot(robot, timestep: float, integrator: str) -> str:
    if not isinstance(robot, Robot):
        raise TypeError(f"expected an lwrsim.Robot, got {type(robot).__name__}")
    if not (isinstance(timestep, (int, float)) and math.isfinite(timestep) and timestep > 0):
        raise MjcfError(f"timestep: expected a finite number > 0 (s), got {timestep!r}")
    key = str(integrator).lower()
    if key not in _INTEGRATORS:
        raise MjcfError(
            f"integrator: expected one of {', '.join(_INTEGRATORS.values())}, got {integrator!r}"
        )
    _check_transform("base", robot.base)
    _check_transform("tool", robot.tool)
    if not np.all(np.isfinite(robot.gravity_vector)):
        raise MjcfError("gravity: expected a finite vector")
    chi = robot.parameters().reshape(robot.dof, 17)
    for j, (name, check) in enumerate(zip(robot.joint_names, robot.consistency())):
        where = f"joint {j + 1} ({name})"
        if not np.all(np.isfinite(chi[j])) or not np.all(np.isfinite(robot.mdh[j])):
            raise MjcfError(f"{where}: parameters and MDH row must be finite")
        for key_ in ("Ia", "Fvm", "Fcm", "Fvl", "Fcl"):
            if chi[j, _P[key_]] < 0:
                raise MjcfError(
                    f"{where}: {key_} = {chi[j, _P[key_]]} is negative; MuJoCo's armature, damping "
                    "and frictionloss must be >= 0"
                )
        problem = check.problem()
        if problem:
            raise MjcfError(
                f"{where}: MuJoCo cannot represent this link ({problem}); it needs a positive mass "
                "and a positive definite inertia about the centre of mass that meets the triangle inequality"
            )
        lo, hi, tau = robot.q_min[j], robot.q_max[j], robot.tau_max[j]
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise MjcfError(f"{where}: position limits must be finite with q_min < q_max, got [{lo}, {hi}]")
        if not (math.isfinite(tau) and tau > 0):
            raise MjcfError(f"{where}: tau_max must be finite and > 0, got {tau}")
    return _INTEGRATORS[key]


def to_mjcf(
    robot: Robot,
    timestep: float = 1e-3,
    integrator: str = "implicitfast",
    friction: bool = True,
    name: str | None = None,
) -> str:
    """The robot as an MJCF document (a string that MuJoCo loads by itself).

    friction=False sets every damping and frictionloss to zero (the rigid model
    with drive inertias). The offsets offm and offl are measurement offsets
    (SPEC.md 2), not physical torques: they are not in the model.
    """
    mj_integrator = _check_robot(robot, timestep, integrator)
    n = robot.dof
    mdh = robot.mdh
    chi = robot.parameters().reshape(n, 17)
    checks = robot.consistency()
    names = robot.joint_names
    tool = robot.tool

    root = ET.Element("mujoco", model=name or robot.name)
    # Inertia only from the explicit <inertial> elements, exactly as given: no
    # geometry-derived mass, no rebalancing, no lower bounds.
    ET.SubElement(
        root,
        "compiler",
        angle="radian",
        inertiafromgeom="false",
        balanceinertia="false",
        boundmass="0",
        boundinertia="0",
        autolimits="false",
    )
    option = ET.SubElement(
        root, "option", timestep=_f(timestep), integrator=mj_integrator, gravity=_vec(robot.gravity_vector)
    )
    # The arm moves in free space: no contacts (the geoms are for display only).
    ET.SubElement(option, "flag", contact="disable")

    # Frame origins, to draw each link as a capsule from its origin to the next.
    fixed = [_mdh_fixed(a, d, th, r) for _, a, d, th, r in mdh]
    ends = [fixed[j + 1][:3, 3] for j in range(n - 1)] + [tool[:3, 3]]
    reach = sum(float(np.linalg.norm(e)) for e in ends) + float(np.linalg.norm(robot.base[:3, 3]))
    radius = min(max(reach / 40.0, 0.005), 0.06)

    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", rgba="0.85 0.55 0.15 1")
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", offwidth="1280", offheight="960")

    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", pos=_vec([0, 0, 3 * max(reach, 0.5)]), dir="0 0 -1", directional="true")
    base_p = robot.base[:3, 3]
    ET.SubElement(world, "geom", name="base", type="cylinder", pos=_vec(base_p - [0, 0, radius]),
                  size=_vec([1.5 * radius, radius]), rgba="0.3 0.3 0.3 1")

    parent = world
    for j in range(n):
        sigma = int(mdh[j, 0])
        t = robot.base @ fixed[j] if j == 0 else fixed[j]
        body = ET.SubElement(parent, "body", name=f"link{j + 1}", pos=_vec(t[:3, 3]), quat=_vec(_quat(t[:3, :3])))
        c = checks[j]
        ic = c.inertia_com
        ET.SubElement(
            body,
            "inertial",
            pos=_vec(c.com),
            mass=_f(c.mass),
            # MuJoCo's order: Ixx Iyy Izz Ixy Ixz Iyz, tensor elements like XY.
            fullinertia=_vec([ic[0, 0], ic[1, 1], ic[2, 2], ic[0, 1], ic[0, 2], ic[1, 2]]),
        )
        p = chi[j]
        damping = p[_P["Fvm"]] + p[_P["Fvl"]] if friction else 0.0
        frictionloss = p[_P["Fcm"]] + p[_P["Fcl"]] if friction else 0.0
        ET.SubElement(
            body,
            "joint",
            name=names[j],
            type="slide" if sigma == 1 else "hinge",
            pos="0 0 0",
            axis="0 0 1",
            limited="true",
            range=_vec([robot.q_min[j], robot.q_max[j]]),
            armature=_f(p[_P["Ia"]]),
            damping=_f(damping),
            frictionloss=_f(frictionloss),
        )
        end = ends[j]
        if np.linalg.norm(end) > 1e-6:
            ET.SubElement(body, "geom", name=f"link{j + 1}", type="capsule", fromto=_vec([0, 0, 0, *end]),
                          size=_f(radius))
        else:
            ET.SubElement(body, "geom", name=f"link{j + 1}", type="sphere", size=_f(radius))
        parent = body
    ET.SubElement(parent, "site", name="tool", pos=_vec(tool[:3, 3]), quat=_vec(_quat(tool[:3, :3])),
                  size=_f(radius / 2), rgba="0.2 0.6 0.9 1")

    actuator = ET.SubElement(root, "actuator")
    for j in range(n):
        tau = _f(robot.tau_max[j])
        ET.SubElement(
            actuator,
            "motor",
            name=f"motor_{names[j]}",
            joint=names[j],
            gear="1",
            ctrllimited="true",
            ctrlrange=f"-{tau} {tau}",
            forcelimited="true",
            forcerange=f"-{tau} {tau}",
        )
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def load_model(robot: Robot, **options) -> mujoco.MjModel:
    """The compiled MuJoCo model of the robot (options as for :func:`to_mjcf`)."""
    xml = to_mjcf(robot, **options)
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as e:  # MuJoCo's compiler error, with the element it refers to
        raise MjcfError(f"MuJoCo refused the model of {robot.name!r}: {e}") from None


def write_mjcf(robot: Robot, path: str | os.PathLike, **options) -> Path:
    """Writes the robot's MJCF to `path` (atomically: a temporary file in the
    same folder, then a rename) and returns the path."""
    xml = to_mjcf(robot, **options)
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(xml)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    return path
