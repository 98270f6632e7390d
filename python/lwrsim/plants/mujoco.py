"""MuJoCo as an independent multibody engine for lwrsim robots (docs/model.md §21).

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

from ..viz.gl import choose_gl

choose_gl()  # MuJoCo fixes its OpenGL backend on import: headless where there is no display
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from .. import _core
from ..robot import PARAM_NAMES, Robot
from ..viz import model as visual

__all__ = ["MjcfError", "MujocoPlantError", "MujocoVersionError", "check_mujoco_version", "MujocoPlant", "to_mjcf", "load_model", "write_mjcf"]

# MuJoCo's spelling of each integrator, keyed by a case-insensitive name.
_INTEGRATORS = {"euler": "Euler", "rk4": "RK4", "implicit": "implicit", "implicitfast": "implicitfast"}

_P = {name: k for k, name in enumerate(PARAM_NAMES)}


class MjcfError(ValueError):
    """A robot (or option) that cannot be written as a MuJoCo model, and why."""


class MujocoPlantError(RuntimeError):
    """MuJoCo flagged the simulation as failed (diverged or bad input)."""


class MujocoVersionError(RuntimeError):
    """The installed MuJoCo is outside the range this plant was tested with: its
    native path calls MuJoCo's C functions in the loaded library directly."""


# The MuJoCo releases the plant (and its native path) was tested with; the same
# range as the `mujoco` requirement of pyproject.toml.
MUJOCO_TESTED = ((3, 1, 6), (4, 2))


def check_mujoco_version(version: str | None = None) -> None:
    """Raises MujocoVersionError unless `version` (default: the loaded mujoco's)
    is in MUJOCO_TESTED: at least the first, below the second."""
    version = mujoco.__version__ if version is None else version
    try:
        parts = tuple(int(x) for x in version.split(".")[:3])
    except ValueError:
        parts = None
    lo, hi = MUJOCO_TESTED
    if parts is None or not lo <= parts < hi:
        raise MujocoVersionError(
            f"MuJoCo {version} is installed; the MuJoCo plant is tested with {'.'.join(map(str, lo))} <= version < "
            f"{'.'.join(map(str, hi))}: pip install 'mujoco>={'.'.join(map(str, lo))},<{'.'.join(map(str, hi))}'"
        )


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
    """Rot(x, alpha) Trans(x, d) Rot(z, theta) Trans(z, r) (docs/model.md §2)."""
    return _core.mdh_transform(alpha, d, theta, r)


def _check_transform(label: str, t: np.ndarray) -> None:
    _core.check_rigid_transform(label, t)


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
    a body "payload" welded to the last link (python/lwrsim/loads.py).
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
            **({"solreffriction": _vec(friction_solref)} if friction_solref is not None else {}),
            **({"solimpfriction": _vec(friction_solimp)} if friction_solimp is not None else {}),
        )
        # Display only: massless, contact-free geoms (lwrsim.viz.model).
        visual.add_link(body, robot, j, ends[j] if j < n - 1 else np.zeros(3), radius)
        parent = body
    visual.add_flange(parent, tool[:3, 3], radius)
    if payload:
        _payload_body(parent, robot, payload, radius)
    ET.SubElement(parent, "site", name="tool", pos=_vec(tool[:3, 3]), quat=_vec(_quat(tool[:3, :3])),
                  size=_f(radius / 2), rgba="0.2 0.6 0.9 1")

    actuator = ET.SubElement(root, "actuator")
    offm = robot.parameters().reshape(n, 17)[:, _P["offm"]]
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
    from ..loads import payload_in_last_frame

    m, c, i_c = payload_in_last_frame(robot, payload)
    moments, axes = np.linalg.eigh(i_c)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    body = ET.SubElement(parent, "body", name="payload", pos="0 0 0")
    ET.SubElement(body, "inertial", pos=_vec(c), quat=_vec(_quat(axes)), mass=_f(m),
                  diaginertia=_vec(np.maximum(moments, 0.0)))
    ET.SubElement(body, "geom", name="payload", type="sphere", pos=_vec(c), size=_f(radius), rgba="0.3 0.7 0.3 1")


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


def mujoco_library() -> Path:
    """The MuJoCo shared library the `mujoco` package loaded."""
    folder = Path(mujoco.__file__).parent
    found = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib"))
    if not found:
        raise RuntimeError(f"no libmujoco shared library next to the mujoco package in {folder}")
    return found[-1]


# --- the plant ------------------------------------------------------------------------

_WARNINGS = {
    mujoco.mjtWarning.mjWARN_INERTIA: "inertia matrix too close to singular",
    mujoco.mjtWarning.mjWARN_CONTACTFULL: "too many contacts",
    mujoco.mjtWarning.mjWARN_CNSTRFULL: "too many constraints",
    mujoco.mjtWarning.mjWARN_BADQPOS: "bad position (non-finite or huge)",
    mujoco.mjtWarning.mjWARN_BADQVEL: "bad velocity (non-finite or huge)",
    mujoco.mjtWarning.mjWARN_BADQACC: "bad acceleration (the simulation diverged)",
    mujoco.mjtWarning.mjWARN_BADCTRL: "bad control (non-finite torque)",
}
_FRICTION_DOF = int(mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)
_STAGE_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)
# The warnings whose lastinfo is a degree of freedom.
_DOF_WARNINGS = {mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC}


class MujocoPlant:
    """The robot simulated by MuJoCo behind the common plant interface
    (docs/model.md §19, §21): ``reset(q0, qd0)``, ``step(tau, dt)``, ``measurement()``.

    Under the held motor command tau the model integrates
    A(q) q̈ + C q̇ + G + τ_fl + τ_fm = tau - offm, with MuJoCo's step of
    ``timestep`` seconds repeated ``substeps`` times per call of ``step``.
    Give either one (the other follows from dt), both (dt must equal
    timestep · substeps), or neither (one MuJoCo step per control period).

    ``measurement()`` returns q, q̇, q̈ and the sensor torque
    τ_s = τ_m - Ia q̈ - τ_fm + offl. With ``acceleration="state"`` (default)
    q̈ and the forces are evaluated at the measured state under the held
    command (one more acceleration stage per period for the Euler-type
    integrators); with ``acceleration="step"`` (Euler-type integrators only)
    they are MuJoCo's own from its last step, evaluated at that step's start,
    at no extra cost, like the analytic plant's time stepping reports its last
    step. After ``reset``, before any step: q̈ = 0 and the link-side torque of
    the arm held still. τ_m is the motor torque MuJoCo
    applied (tau - offm; the loop clips tau to ±tau_max, as for the analytic plant); τ_fm is
    Fvm q̇ plus the motor share Fcm / (Fcm + Fcl) of MuJoCo's joint friction
    force (its frictionloss constraint carries both sides at once;
    docs/mujoco.md). The returned arrays are reused by the next call: copy
    them to keep them.
    """

    def __init__(
        self,
        robot: Robot,
        timestep: float | None = None,
        integrator: str = "implicitfast",
        substeps: int | None = None,
        friction: bool = True,
        acceleration: str = "state",
        friction_solref: tuple[float, ...] | None = None,
        friction_solimp: tuple[float, ...] | None = None,
        payload: dict | None = None,
        external_wrench: list | None = None,
    ):
        check_mujoco_version()
        if acceleration not in ("state", "step"):
            raise ValueError(f"acceleration: expected 'state' or 'step', got {acceleration!r}")
        if substeps is not None and (isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1):
            raise ValueError(f"substeps: expected an integer >= 1, got {substeps!r}")
        self.robot = robot
        self.friction = bool(friction)
        self.integrator = _INTEGRATORS.get(str(integrator).lower(), integrator)
        self._timestep = None if timestep is None else float(timestep)
        self._substeps = substeps
        self._friction_constraint = {"friction_solref": friction_solref, "friction_solimp": friction_solimp,
                                     "payload": payload}
        self.model = load_model(robot, timestep=1e-3 if timestep is None else timestep, integrator=integrator,
                                friction=friction, **self._friction_constraint)  # fmt: skip
        self.data = mujoco.MjData(self.model)
        n = robot.dof
        self.dof = n
        chi = robot.parameters().reshape(n, 17)
        self._ia = chi[:, _P["Ia"]].copy()
        self._offm = chi[:, _P["offm"]].copy()
        self._offl = chi[:, _P["offl"]].copy()
        if self.friction:
            self._fvm = chi[:, _P["Fvm"]].copy()
            fc = chi[:, _P["Fcm"]] + chi[:, _P["Fcl"]]
            self._motor_share = np.divide(chi[:, _P["Fcm"]], fc, out=np.zeros(n), where=fc > 0)
        else:
            self._fvm = np.zeros(n)
            self._motor_share = np.zeros(n)
        self._rk4 = self.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
        if acceleration == "step" and self._rk4:
            raise ValueError(
                "acceleration='step' needs an Euler-type integrator (Euler, implicit, implicitfast): "
                "RK4 leaves MuJoCo's accelerations at an intermediate stage"
            )
        self.acceleration = acceleration
        # "state": split steps, then the acceleration stage at the new state.
        self._split = acceleration == "state" and not self._rk4
        self._warnings = self.data.warning.number  # aliases MuJoCo's counters
        self._dt = None  # control period the step count was resolved for
        self._n_steps = 1
        self._q, self._qd, self._qdd, self._tau_s = (np.zeros(n) for _ in range(4))
        self._fc = np.zeros(n)
        self._tmp = np.zeros(n)
        self._finite = np.zeros(n, dtype=bool)
        self._n_friction_rows = int(np.count_nonzero(self.model.dof_frictionloss > 0))
        self._loads(payload, external_wrench)
        self.reset(np.zeros(n), np.zeros(n))

    # --- model ---------------------------------------------------------------------
    @property
    def mjcf(self) -> str:
        """The MJCF of the model being simulated (with the MuJoCo step in use)."""
        return to_mjcf(self.robot, timestep=float(self.model.opt.timestep), integrator=self.integrator,
                       friction=self.friction, **self._friction_constraint)  # fmt: skip

    @property
    def time(self) -> float:
        """Simulated time since the last reset (s)."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        """MuJoCo's step (s)."""
        return float(self.model.opt.timestep)

    @property
    def substeps(self) -> int:
        """MuJoCo steps per control period (for the last dt)."""
        return self._n_steps

    def _resolve(self, dt: float) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt: expected a finite number > 0 (s), got {dt!r}")
        h, k = self._timestep, self._substeps
        if h is None:
            k = k or 1
            h = dt / k
        elif k is None:
            k = max(1, round(dt / h))
            if abs(k * h - dt) > 1e-9 * dt:
                raise ValueError(f"dt = {dt} s is not a whole number of MuJoCo steps of {h} s")
        elif abs(k * h - dt) > 1e-9 * dt:
            raise ValueError(f"dt = {dt} s differs from timestep {h} s x substeps {k}")
        self.model.opt.timestep = h
        self._n_steps = k
        self._dt = dt

    # --- plant interface -----------------------------------------------------------
    def reset(self, q0, qd0=None) -> None:
        """Starts from the state (q0, qd0) (qd0 default: at rest) with a zero held command."""
        n = self.dof
        q0 = np.asarray(q0, dtype=float)
        qd0 = np.zeros(n) if qd0 is None else np.asarray(qd0, dtype=float)
        for label, x in (("q0", q0), ("qd0", qd0)):
            if x.shape != (n,):
                raise ValueError(f"{label}: expected {n} values, got shape {x.shape}")
            if not np.all(np.isfinite(x)):
                raise ValueError(f"{label}: must be finite, got {x}")
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = q0
        d.qvel[:] = qd0
        np.negative(self._offm, out=d.ctrl)  # tau = 0 held
        # Position and velocity stages at the new state (what mj_step2 expects).
        mujoco.mj_forward(m, d)
        # Before the first step no torque has been applied: as for the analytic
        # plant, report q̈ = 0 and the sensor torque of the arm held still there.
        self._reset_tau_s = np.asarray(self._loaded_robot.h(q0, qd0, side="link"), dtype=float)
        if self._wrench_items:
            self._reset_tau_s -= _core.external_torques(self._loaded_robot, self._wrenches, q0, 0.0)
            self._apply_wrenches(0.0)
        self._at_reset = True
        self._acc_fresh = True

    def step(self, tau, dt: float) -> None:
        """Advances by dt (s) under the held motor torque tau (N·m, N)."""
        if dt != self._dt:
            self._resolve(dt)
        m, d = self.model, self.data
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.dof,):
            raise ValueError(f"tau: expected {self.dof} motor torques, got shape {tau.shape}")
        if not np.isfinite(tau, out=self._finite).all():  # MuJoCo would clamp an infinite one silently
            raise MujocoPlantError(self._bad_torque_message(d.time, tau))
        np.subtract(tau, self._offm, out=d.ctrl)
        t0 = d.time  # MuJoCo resets the data (and its clock) when it gives up
        h = float(m.opt.timestep)
        if self._split:
            # Split step: mj_step2 (actuation, acceleration, integration) then
            # mj_step1 (position and velocity stages at the new state), so a
            # measurement only needs the acceleration stage.
            for i in range(self._n_steps):
                self._apply_wrenches(t0 + i * h)
                mujoco.mj_step2(m, d)
                mujoco.mj_step1(m, d)
            self._apply_wrenches(t0 + self._n_steps * h)
        else:
            for i in range(self._n_steps):
                self._apply_wrenches(t0 + i * h)
                mujoco.mj_step(m, d)
        self._at_reset = False
        # acceleration="step": qacc and the forces are those of the last MuJoCo
        # step, all evaluated at its start; nothing more to compute.
        self._acc_fresh = self.acceleration == "step"
        if self._warnings.any():
            raise MujocoPlantError(self._warning_message(t0))

    def measurement(self):
        """(q, q̇, q̈, τ_s) at the current time."""
        if self._at_reset:
            np.copyto(self._q, self.data.qpos)
            np.copyto(self._qd, self.data.qvel)
            self._qdd[:] = 0.0
            np.copyto(self._tau_s, self._reset_tau_s)
            return self._q, self._qd, self._qdd, self._tau_s
        if not self._acc_fresh:
            self._accelerations()
        return self._fill()

    def _accelerations(self) -> None:
        """Acceleration stage at the current state under the held command."""
        m, d = self.model, self.data
        t = d.time
        if self._rk4:
            mujoco.mj_forward(m, d)  # RK4 leaves every stage at an intermediate state
        else:
            mujoco.mj_forwardSkip(m, d, _STAGE_VEL, 0)
        self._acc_fresh = True
        if self._warnings.any():
            raise MujocoPlantError(self._warning_message(t))

    def _fill(self):
        d = self.data
        np.copyto(self._q, d.qpos)
        np.copyto(self._qd, d.qvel)
        np.copyto(self._qdd, d.qacc)
        # Joint friction force: one frictionloss row per dof with Fc > 0, each
        # acting on its own dof, so without other rows (no joint beyond a limit)
        # it is qfrc_constraint itself.
        fc = self._fc
        nefc = d.nefc
        if nefc == self._n_friction_rows:
            np.copyto(fc, d.qfrc_constraint)
        else:
            fc[:] = 0.0
            rows = d.efc_type[:nefc] == _FRICTION_DOF
            fc[d.efc_id[:nefc][rows]] = d.efc_force[:nefc][rows]
        ts = self._tau_s
        # τ_s = τ_m - Ia q̈ - τ_fm + offl, τ_fm = Fvm q̇ - share · (friction force, which opposes motion).
        np.multiply(self._ia, d.qacc, out=ts)
        np.subtract(d.qfrc_actuator, ts, out=ts)
        tmp = self._tmp
        np.multiply(self._fvm, d.qvel, out=tmp)
        ts -= tmp
        np.multiply(self._motor_share, fc, out=tmp)
        ts += tmp
        ts += self._offl
        return self._q, self._qd, self._qdd, ts

    def _bad_torque_message(self, t: float, tau) -> str:
        j = int(np.flatnonzero(~np.isfinite(np.asarray(tau, dtype=float)))[0])
        return (
            f"at t = {t:.6f} s: motor torque for joint {j + 1} ({self.robot.joint_names[j]}) is {tau[j]}, "
            "expected a finite number"
        )

    def _warning_message(self, t: float) -> str:
        """What MuJoCo flagged, for the step that started at time t."""
        counts = self._warnings
        kind = int(np.flatnonzero(counts)[0])
        info = int(self.data.warning[kind].lastinfo)
        text = _WARNINGS.get(kind, "unknown warning")
        name = mujoco.mjtWarning(kind).name
        if kind == mujoco.mjtWarning.mjWARN_BADCTRL and 0 <= info < self.dof:
            # One motor per joint, in joint order.
            return (
                f"at t = {t:.6f} s: motor torque for joint {info + 1} ({self.robot.joint_names[info]}) "
                f"is not finite ({name})"
            )
        where = ""
        if kind in _DOF_WARNINGS and 0 <= info < self.dof:
            where = f" at joint {info + 1} ({self.robot.joint_names[info]})"
        return (
            f"in the step from t = {t:.6f} s: MuJoCo warning {name}: {text}{where}; the step may be too large "
            f"for the model (MuJoCo step {self.timestep:g} s, integrator {self.integrator})"
        )

    def _loads(self, payload: dict | None, wrenches: list | None) -> None:
        """The payload's robot (for the sensor torque at reset) and the wrenches as
        (MuJoCo body id, wrench in that body's frame) for xfrc_applied."""
        from ..loads import with_payload

        self._loaded_robot = with_payload(self.robot, payload)
        self._wrenches = list(wrenches or [])
        self._wrench_items = []
        tool = self.robot.tool
        for w in self._wrenches:
            w = dict(w)
            if w.get("body", "tool") == "tool":
                w["point"] = (tool[:3, 3] + tool[:3, :3] @ np.asarray(w.get("point", [0.0] * 3), dtype=float)).tolist()
                link = self.dof - 1
            else:
                link = int(w["body"])
            w["body"] = link
            body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"link{link + 1}")
            self._wrench_items.append((body, w))

    def _apply_wrenches(self, t: float) -> None:
        """xfrc_applied at time t from the body poses of the last position stage
        (force at the point, moved to the body's centre of mass)."""
        if not self._wrench_items:
            return
        d = self.data
        for body, _ in self._wrench_items:
            d.xfrc_applied[body] = 0.0
        for body, w in self._wrench_items:
            s = _profile_scale(w, t)
            p = d.xpos[body] + d.xmat[body].reshape(3, 3) @ np.asarray(w["point"], dtype=float)
            f = np.asarray(w["force"], dtype=float) * s
            d.xfrc_applied[body, :3] += f
            d.xfrc_applied[body, 3:] += np.asarray(w["moment"], dtype=float) * s + np.cross(p - d.xipos[body], f)

    def native(self):
        """This plant stepped from Rust (`_core.MujocoNative`): the same model,
        data and numbers without a Python call per step. Give it to the closed
        loop in place of the plant. Raises RuntimeError where MuJoCo's shared
        library cannot be found (then use the plant itself)."""
        # Not cached: the native plant refers to this one, not the other way round.
        check_mujoco_version()  # the C functions' signatures are those of the tested releases
        return _core.MujocoNative(self, str(mujoco_library()))

    def __repr__(self) -> str:
        return f"MujocoPlant({self.robot.name!r}, integrator={self.integrator}, friction={self.friction})"


def _profile_scale(w: dict, t: float) -> float:
    """s(t) of a wrench dict, as crates/lwrsim-core/src/load.rs defines it."""
    kind = w.get("profile", "constant")
    if kind == "constant":
        return 1.0
    if kind == "step":
        return float(t >= w["t_start"])
    if kind == "ramp":
        return float(np.clip((t - w["t_start"]) / (w["t_end"] - w["t_start"]), 0.0, 1.0))
    times, scale = np.asarray(w["times"], dtype=float), np.asarray(w["scale"], dtype=float)
    return float(np.interp(t, times, scale))
