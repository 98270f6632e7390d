"""The MJCF writer: any :class:`lwrsim.Robot` as a self-contained MuJoCo model
(docs/model.md §21, docs/mujoco.md).

:func:`to_mjcf` writes one body per joint at the MDH frame, the link inertia
about its centre of mass, hinge (revolute) or slide (prismatic) joints along
the frame's z axis, armature = Ia, damping = Fvm + Fvl, frictionloss = Fcm +
Fcl, torque motors limited to ±tau_max, the robot's gravity, contacts off.
Geometry is for display only and carries no mass. :func:`load_model` compiles
it, :func:`write_mjcf` writes it to a file. The plant that simulates it is
:class:`lwrsim.plants.mujoco.MujocoPlant`.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

from ..errors import LwrsimError
from ..viz.gl import choose_gl

choose_gl()  # MuJoCo fixes its OpenGL backend on import: headless where there is no display
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from .. import _core
from ..model.robot import PARAM_NAMES, PARAMS_PER_JOINT, Robot
from ..viz import model as visual
from .integrators import DEFAULT_INTEGRATOR, INTEGRATORS

__all__ = ["MjcfError", "INTEGRATORS", "to_mjcf", "load_model", "write_mjcf"]

_P = {name: k for k, name in enumerate(PARAM_NAMES)}


class MjcfError(LwrsimError, ValueError):
    """A robot (or option) that cannot be written as a MuJoCo model, and why."""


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


def _check_robot(robot, timestep: float, integrator: str) -> str:
    if not isinstance(robot, Robot):
        raise TypeError(f"expected an lwrsim.Robot, got {type(robot).__name__}")
    if not (isinstance(timestep, (int, float)) and math.isfinite(timestep) and timestep > 0):
        raise MjcfError(f"timestep: expected a finite number > 0 (s), got {timestep!r}")
    key = str(integrator).lower()
    if key not in INTEGRATORS:
        raise MjcfError(f"integrator: expected one of {', '.join(INTEGRATORS.values())}, got {integrator!r}")
    # The base and tool transforms are rigid: the core refuses any other Robot.
    if not np.all(np.isfinite(robot.gravity_vector)):
        raise MjcfError("gravity: expected a finite vector")
    chi = robot.parameters().reshape(robot.dof, PARAMS_PER_JOINT)
    for j, name in enumerate(robot.joint_names):
        where = f"joint {j + 1} ({name})"
        if not np.all(np.isfinite(chi[j])) or not np.all(np.isfinite(robot.mdh[j])):
            raise MjcfError(f"{where}: parameters and MDH row must be finite")
        # The core's one rule of a physical link and drive (mass, consistency, Ia and
        # friction >= 0, magnitudes): MuJoCo can represent nothing else.
        problem = _core.physical_problem(chi[j])
        if problem:
            key_, why = problem
            raise MjcfError(
                f"{where}: MuJoCo cannot represent this link ({key_}: {why}); armature, damping and "
                "frictionloss must be >= 0, the mass positive and the inertia about the centre of mass "
                "positive definite, within the triangle inequality"
            )
        lo, hi, tau = robot.q_min[j], robot.q_max[j], robot.tau_max[j]
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise MjcfError(f"{where}: position limits must be finite with q_min < q_max, got [{lo}, {hi}]")
        if not (math.isfinite(tau) and tau > 0):
            raise MjcfError(f"{where}: tau_max must be finite and > 0, got {tau}")
    return INTEGRATORS[key]


def to_mjcf(
    robot: Robot,
    timestep: float = 1e-3,
    integrator: str = DEFAULT_INTEGRATOR,
    friction: bool = True,
    name: str | None = None,
    friction_solref: tuple[float, ...] | None = None,
    friction_solimp: tuple[float, ...] | None = None,
    payload: dict | None = None,
) -> str:
    """The robot as an MJCF document (a string that MuJoCo loads by itself).

    friction=False sets every damping and frictionloss to zero (the rigid model
    with drive inertias). The offsets offm and offl are measurement offsets
    (docs/model.md §7), not physical torques: they are not in the model.
    friction_solref, friction_solimp: MuJoCo's solreffriction / solimpfriction of
    every joint (how stiff the soft Coulomb constraint is; None: MuJoCo's defaults).
    payload: a scenario's payload (mass, com, inertia in the tool frame), added as
    a body "payload" welded to the last link (python/lwrsim/model/loads.py).
    """
    mj_integrator = _check_robot(robot, timestep, integrator)
    n = robot.dof
    mdh = robot.mdh
    chi = robot.parameters().reshape(n, PARAMS_PER_JOINT)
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
    fixed = [_core.mdh_transform(a, d, th, r) for _, a, d, th, r in mdh]
    ends = [fixed[j + 1][:3, 3] for j in range(n - 1)] + [tool[:3, 3]]
    reach = sum(float(np.linalg.norm(e)) for e in ends) + float(np.linalg.norm(robot.base[:3, 3]))
    radius = visual.link_radius(reach)

    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", rgba="0.85 0.55 0.15 1")
    vis = ET.SubElement(root, "visual")
    ET.SubElement(vis, "global", offwidth="1920", offheight="1080")
    ET.SubElement(vis, "headlight", ambient="0.25 0.25 0.25", diffuse="0.6 0.6 0.6", specular="0.2 0.2 0.2")
    visual.add_assets(root, robot)

    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", pos=_vec([0, 0, 3 * max(reach, 0.5)]), dir="0 0 -1", directional="true")
    visual.add_base(world, robot, radius, reach)

    parent = world
    for j in range(n):
        sigma = int(mdh[j, 0])
        t = robot.base @ fixed[j] if j == 0 else fixed[j]
        body = ET.SubElement(parent, "body", name=f"link{j + 1}", pos=_vec(t[:3, 3]), quat=_vec(_quat(t[:3, :3])))
        c = checks[j]
        ic = c.inertia_com
        # Principal moments and axes in double precision: MuJoCo's own
        # decomposition of a fullinertia is accurate to only ~1e-9 in some
        # versions (3.1). The tensor itself is kept in a comment.
        moments, axes = np.linalg.eigh(ic)
        if np.linalg.det(axes) < 0:
            axes[:, 0] = -axes[:, 0]
        body.append(
            ET.Comment(
                f" link {j + 1}: inertia about the centre of mass, frame {j + 1} (Ixx Iyy Izz Ixy Ixz Iyz): "
                + _vec([ic[0, 0], ic[1, 1], ic[2, 2], ic[0, 1], ic[0, 2], ic[1, 2]])
                + " "
            )
        )
        ET.SubElement(
            body,
            "inertial",
            pos=_vec(c.com),
            quat=_vec(_quat(axes)),
            mass=_f(c.mass),
            diaginertia=_vec(moments),
        )
        p = chi[j]
        damping = p[_P["Fvm"]] + p[_P["Fvl"]] if friction else 0.0
        frictionloss = p[_P["Fcm"]] + p[_P["Fcl"]] if friction else 0.0
        friction_constraint: dict[str, str] = {}
        if friction_solref is not None:
            friction_constraint["solreffriction"] = _vec(friction_solref)
        if friction_solimp is not None:
            friction_constraint["solimpfriction"] = _vec(friction_solimp)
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
            attrib=friction_constraint,
        )
        # Display only: massless, contact-free geoms (lwrsim.viz.model).
        visual.add_link(body, robot, j, ends[j] if j < n - 1 else np.zeros(3), radius)
        parent = body
    visual.add_flange(parent, tool[:3, 3], radius)
    if payload:
        _payload_body(parent, robot, payload, radius)
    ET.SubElement(
        parent,
        "site",
        name="tool",
        pos=_vec(tool[:3, 3]),
        quat=_vec(_quat(tool[:3, :3])),
        size=_f(radius / 2),
        rgba="0.2 0.6 0.9 1",
    )

    actuator = ET.SubElement(root, "actuator")
    offm = robot.parameters().reshape(n, PARAMS_PER_JOINT)[:, _P["offm"]]
    for j in range(n):
        # One rule on both plants: the loop clips the motor command to ±tau_max, and
        # the plant applies tau - offm as it is. The motor range leaves room for the
        # offset so that MuJoCo does not clip a second time (it used to clip tau - offm).
        tau = _f(robot.tau_max[j] + abs(offm[j]))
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


def _payload_body(parent, robot: Robot, payload: dict, radius: float) -> None:
    from ..model.loads import payload_in_last_frame

    m, c, i_c = payload_in_last_frame(robot, payload)
    moments, axes = np.linalg.eigh(i_c)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    body = ET.SubElement(parent, "body", name="payload", pos="0 0 0")
    ET.SubElement(
        body, "inertial", pos=_vec(c), quat=_vec(_quat(axes)), mass=_f(m), diaginertia=_vec(np.maximum(moments, 0.0))
    )
    ET.SubElement(body, "geom", name="payload", type="sphere", pos=_vec(c), size=_f(radius), rgba="0.3 0.7 0.3 1")


def load_model(robot: Robot, **options) -> mujoco.MjModel:
    """The compiled MuJoCo model of the robot (options as for :func:`to_mjcf`)."""
    xml = to_mjcf(robot, **options)
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as e:  # MuJoCo's compiler error, with the element it refers to
        raise MjcfError(f"MuJoCo refused the model of {robot.name!r}: {e}") from None


def write_mjcf(robot: Robot, path: str | os.PathLike, force: bool = False, **options) -> Path:
    """Writes the robot's MJCF to `path` (whole or not at all: lwrsim.output.writer; an
    existing file is replaced only with force=True) and returns the path."""
    from ..output.writer import output_files

    xml = to_mjcf(robot, **options)
    path = Path(path)
    with output_files([path], force) as (tmp,):
        tmp.write_text(xml, encoding="utf-8")
    return path
