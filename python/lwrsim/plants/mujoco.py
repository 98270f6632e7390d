"""The MuJoCo plant: an lwrsim robot simulated by MuJoCo, an independent
multibody engine, behind the common plant interface (docs/model.md §21).

:class:`MujocoPlant` simulates the MJCF model of :mod:`lwrsim.plants.mjcf`
(``reset``, ``step``, ``measurement``); :meth:`MujocoPlant.native` gives the
same plant stepped from Rust. The MJCF writer's names (:func:`to_mjcf`,
:func:`load_model`, :func:`write_mjcf`, :class:`MjcfError`) are importable from
here too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import LwrsimError, UsageError
from ..viz.gl import choose_gl

choose_gl()  # MuJoCo fixes its OpenGL backend on import: headless where there is no display
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from .. import _core
from ..model.robot import Robot
from .integrators import DEFAULT_INTEGRATOR
from .mjcf import INTEGRATORS, MjcfError, load_model, to_mjcf, write_mjcf

__all__ = [
    "MjcfError",
    "MujocoPlantError",
    "MujocoVersionError",
    "check_mujoco_version",
    "MujocoPlant",
    "to_mjcf",
    "load_model",
    "write_mjcf",
]


class MujocoPlantError(LwrsimError, RuntimeError):
    """MuJoCo flagged the simulation as failed (diverged or bad input)."""


class MujocoVersionError(LwrsimError, RuntimeError):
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


def mujoco_library() -> Path:
    """The MuJoCo shared library the `mujoco` package loaded."""
    folder = Path(mujoco.__file__).parent
    found = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib"))
    if not found:
        raise MujocoPlantError(f"no libmujoco shared library next to the mujoco package in {folder}")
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

    The rules come from the core: ``step_mode`` ("rk4", "split" or "step",
    ``_core.mujoco_step_mode``) and ``coefficients`` (``_core.MujocoCoefficients``:
    offsets, drive inertia, motor friction share, the sensor torque).

    :meth:`native` gives the same plant stepped from Rust, which calls back
    into this object for the rare cases, through public methods only:
    ``reset(q0, qd0)`` then ``measurement()`` (a reset), ``start_period(dt)``
    (a new control period: MuJoCo's step and the steps per period),
    ``measurement()`` (a joint beyond its limit, where the friction force is
    read apart from the limit force), ``warning_message(t)`` and
    ``bad_torque_message(t, tau)`` (the text of its errors).
    """

    def __init__(
        self,
        robot: Robot,
        timestep: float | None = None,
        integrator: str = DEFAULT_INTEGRATOR,
        substeps: int | None = None,
        friction: bool = True,
        acceleration: str = "state",
        friction_solref: tuple[float, ...] | None = None,
        friction_solimp: tuple[float, ...] | None = None,
        payload: dict | None = None,
        external_wrench: list | None = None,
    ):
        check_mujoco_version()
        self.integrator = INTEGRATORS.get(str(integrator).lower(), integrator)
        # The core decides how a period is stepped: "rk4", "split" or "step".
        self.step_mode = _core.mujoco_step_mode(self.integrator == "RK4", str(acceleration))
        self.acceleration = acceleration
        if substeps is not None and (isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1):
            raise UsageError(f"substeps: expected an integer >= 1, got {substeps!r}")
        self.robot = robot
        self.friction = bool(friction)
        self._timestep = None if timestep is None else float(timestep)
        self._substeps = substeps
        self._friction_constraint: dict[str, Any] = {
            "friction_solref": friction_solref,
            "friction_solimp": friction_solimp,
            "payload": payload,
        }
        self.model = load_model(robot, timestep=1e-3 if timestep is None else timestep, integrator=integrator,
                                friction=friction, **self._friction_constraint)  # fmt: skip
        self.data = mujoco.MjData(self.model)
        n = robot.dof
        self.dof = n
        # Offsets, drive inertia and the motor's friction share, from the core.
        self.coefficients = _core.MujocoCoefficients(robot, self.friction)
        self._offm = np.array(self.coefficients.offm)
        self._warnings = self.data.warning.number  # aliases MuJoCo's counters
        self._dt: float | None = None  # control period the step count was resolved for
        self._n_steps = 1
        self._q, self._qd, self._qdd, self._tau_s = (np.zeros(n) for _ in range(4))
        self._fc = np.zeros(n)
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
        # The core's rule: timestep x substeps = dt, whichever of the two is given.
        h, k = _core.mujoco_period(self._timestep, self._substeps, dt)
        self.model.opt.timestep = h
        self._n_steps = k
        self._dt = dt

    # --- the native plant's callbacks (crates/lwrsim-py/src/mujoco_plant.rs) --------
    def start_period(self, dt: float) -> int:
        """A control period of dt (s) begins in the native plant: resolves MuJoCo's
        step for it (as :meth:`step` does) and returns the MuJoCo steps per period.
        From here on the data is stepped from Rust, with the accelerations and
        forces always current for :meth:`measurement`."""
        self._resolve(dt)
        self._at_reset = False
        self._acc_fresh = True
        return self._n_steps

    # --- plant interface -----------------------------------------------------------
    def reset(self, q0, qd0=None) -> None:
        """Starts from the state (q0, qd0) (qd0 default: at rest) with a zero held command."""
        n = self.dof
        q0 = np.asarray(q0, dtype=float)
        qd0 = np.zeros(n) if qd0 is None else np.asarray(qd0, dtype=float)
        for label, x in (("q0", q0), ("qd0", qd0)):
            if x.shape != (n,):
                raise UsageError(f"{label}: expected {n} values, got shape {x.shape}")
            if not np.all(np.isfinite(x)):
                raise UsageError(f"{label}: must be finite, got {x}")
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
            raise UsageError(f"tau: expected {self.dof} motor torques, got shape {tau.shape}")
        if not np.isfinite(tau, out=self._finite).all():  # MuJoCo would clamp an infinite one silently
            raise MujocoPlantError(self.bad_torque_message(d.time, tau))
        np.subtract(tau, self._offm, out=d.ctrl)
        t0 = d.time  # MuJoCo resets the data (and its clock) when it gives up
        h = float(m.opt.timestep)
        if self.step_mode == "split":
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
        self._acc_fresh = self.step_mode == "step"
        if self._warnings.any():
            raise MujocoPlantError(self.warning_message(t0))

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
        if self.step_mode == "rk4":
            mujoco.mj_forward(m, d)  # RK4 leaves every stage at an intermediate state
        else:
            mujoco.mj_forwardSkip(m, d, _STAGE_VEL, 0)
        self._acc_fresh = True
        if self._warnings.any():
            raise MujocoPlantError(self.warning_message(t))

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
        # τ_s = τ_m - Ia q̈ - τ_fm + offl, τ_fm = Fvm q̇ - share · (friction force,
        # which opposes motion): the core's formula, the native plant's numbers.
        self.coefficients.sensor_torques(d.qfrc_actuator, d.qacc, d.qvel, fc, self._tau_s)
        return self._q, self._qd, self._qdd, self._tau_s

    def bad_torque_message(self, t: float, tau) -> str:
        """The error's text for the motor command tau at time t, not finite (a
        callback of the native plant too)."""
        j = int(np.flatnonzero(~np.isfinite(np.asarray(tau, dtype=float)))[0])
        return (
            f"at t = {t:.6f} s: motor torque for joint {j + 1} ({self.robot.joint_names[j]}) is {tau[j]}, "
            "expected a finite number"
        )

    def warning_message(self, t: float) -> str:
        """What MuJoCo flagged, for the step that started at time t (a callback of
        the native plant too)."""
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
        (MuJoCo body id, wrench in that body's frame), written into xfrc_applied
        by the core (``_core.MujocoWrenches``, shared with the native plant)."""
        from ..model.loads import with_payload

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
        d = self.data
        self.wrenches = _core.MujocoWrenches(self._wrench_items, d.xpos, d.xmat, d.xipos, d.xfrc_applied)

    def _apply_wrenches(self, t: float) -> None:
        """xfrc_applied at time t from the body poses of the last position stage
        (force at the point, moved to the body's centre of mass)."""
        if self._wrench_items:
            self.wrenches.apply(t)

    def native(self):
        """This plant stepped from Rust (`_core.MujocoNative`): the same model,
        data and numbers without a Python call per step. Give it to the closed
        loop in place of the plant. Raises RuntimeError where MuJoCo's shared
        library cannot be found (then use the plant itself)."""
        # Not cached: the native plant refers to this one, not the other way round.
        check_mujoco_version()  # the C functions' signatures are those of the tested releases
        m, d = self.model, self.data
        config = _core.MujocoNativeConfig(
            library=str(mujoco_library()),
            # The `mujoco` package's addresses of mjModel and mjData.
            model_address=m._address,
            data_address=d._address,
            qpos=d.qpos, qvel=d.qvel, qacc=d.qacc, ctrl=d.ctrl,
            qfrc_actuator=d.qfrc_actuator, qfrc_constraint=d.qfrc_constraint,
            warning_counts=self._warnings,
            step_mode=self.step_mode,
            coefficients=self.coefficients,
            q_min=m.jnt_range[:, 0].tolist(),
            q_max=m.jnt_range[:, 1].tolist(),
            wrenches=self.wrenches,
        )  # fmt: skip
        return _core.MujocoNative(self, config)

    def __repr__(self) -> str:
        return f"MujocoPlant({self.robot.name!r}, integrator={self.integrator}, friction={self.friction})"
