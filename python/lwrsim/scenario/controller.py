"""The [controller] section: one check per controller kind (docs/scenario-file.md [controller],
docs/controllers.md for user controllers)."""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import _core
from .._core import DEFAULTS
from ..model.robot import Robot
from .section import _Section
from .stability import _check_ctc_stability, _check_pid_stability

FRICTION_COMPENSATION = tuple(_core.NAMES["friction"])  # the first is the default


@dataclass(frozen=True)
class _ControllerContext:
    """What a controller's check needs from the other sections."""

    robot: Robot
    points: np.ndarray | None  # joint configurations along the reference (None: it failed its own check)
    ts: float
    delay: int
    hold: float  # the plant's hold gain (hold_gain)
    base_dir: Path


def _pid_section(sec: _Section, ctx: _ControllerContext) -> None:
    n = ctx.robot.dof
    sec.per_joint("kp", n, unit="N*m/rad")
    sec.per_joint("ki", n, unit="N*m/(rad*s)")
    sec.per_joint("kd", n, unit="N*m*s/rad")
    for key in ("kp", "ki", "kd"):
        try:
            _core.check_gains(key, sec.out[key])  # the core's rule for a gain
        except _core.ControlError as e:
            raise sec.error(key, str(e)) from None
    sec.number("fc", default=DEFAULTS["pid_fc"], minimum=0.0, strict=True)
    if sec.out["fc"] >= 0.5 / ctx.ts:
        raise sec.error(
            "fc",
            f"derivative filter cutoff {sec.out['fc']:g} Hz must be below the Nyquist "
            f"frequency {0.5 / ctx.ts:g} Hz of timing.ts",
        )
    if sec.has("i_max"):
        sec.per_joint("i_max", n, positive=True, unit="rad*s")
    sec.boolean("gravity_compensation", default=False)
    if ctx.points is not None:
        _check_pid_stability(sec, ctx.robot, ctx.points, ctx.ts, ctx.delay, ctx.hold)


def _computed_torque_section(sec: _Section, ctx: _ControllerContext) -> None:
    n = ctx.robot.dof
    if sec.has("omega") and (sec.has("kp") or sec.has("kv")):
        raise sec.error("omega", "give either omega (and zeta) or kp and kv, not both")
    if sec.has("kp") or sec.has("kv"):
        if sec.has("zeta"):
            raise sec.error("zeta", "zeta goes with omega; with kp and kv give the gains directly")
        kp = sec.per_joint("kp", n, positive=True, unit="1/s^2")
        kv = sec.per_joint("kv", n, positive=True, unit="1/s")
    else:
        omega = sec.per_joint("omega", n, positive=True, default=np.full(n, DEFAULTS["omega"]), unit="rad/s")
        zeta = sec.per_joint("zeta", n, positive=True, default=np.full(n, DEFAULTS["zeta"]))
        kp, kv = _core.gains_from_omega(omega, zeta)  # an overflowing gain is refused as unstable
    sec.choice("friction", FRICTION_COMPENSATION, default=FRICTION_COMPENSATION[0])
    _check_ctc_stability(sec, kp, kv, ctx.ts, ctx.delay, ctx.hold)


def _python_section(sec: _Section, ctx: _ControllerContext) -> None:
    _python_controller_section(sec, ctx.base_dir)


CONTROLLER_KINDS: dict[str, Callable[[_Section, _ControllerContext], None]] = {
    "pid": _pid_section,
    "computed_torque": _computed_torque_section,
    "python": _python_section,
}
"""controller.type → its check, which fills the section's resolved fields."""


CONTROLLERS = tuple(CONTROLLER_KINDS)


CONTROLLER_FIELDS: dict[str, set[str]] = {
    "pid": {"type", "kp", "ki", "kd", "fc", "i_max", "gravity_compensation"},
    "computed_torque": {"type", "omega", "zeta", "kp", "kv", "friction"},
    "python": {"type", "object", "params", "given_as_object"},
}
"""The fields each controller kind takes."""


def _not_a_field(kind: str, key: str) -> str:
    if kind == "computed_torque" and key in ("object", "params"):
        return 'only for controller.type = "python"'
    return {
        "pid": "not a PID field (PID takes kp, ki, kd, fc, i_max, gravity_compensation)",
        "computed_torque": "not a computed-torque field (it takes omega and zeta, or kp and kv, and friction)",
        "python": "not a python-controller field (it takes object and params)",
    }[kind]


def _python_controller_section(sec: _Section, base_dir: Path) -> None:
    """controller.type = "python": `object` names a controller ("module:attr" or
    "file.py:attr", relative to the scenario's folder), `params` the keyword
    arguments of a class. Checked as text only: reading or checking a scenario
    never imports its code (a run directory is looked at without running
    anything); the import, and the check that the object is a controller, come
    when a run starts (lwrsim.runner.controllers.load_controller)."""
    from ..errors import ControllerObjectError
    from ..runner.controllers import check_spec

    if sec.has("given_as_object"):
        # A saved run whose controller was handed to lwrsim.run as a Python object:
        # the file can say what it was, not load it (a rerun is refused by name).
        given = sec.string("given_as_object")
        if sec.has("object"):
            raise sec.error(
                "given_as_object", "a controller is either named (object) or was given as an object, not both"
            )
        if sec.has("params"):
            raise sec.error("params", "params go with object, not with given_as_object")
        sec.out["given_as_object"] = given
        return
    spec = sec.string("object")
    if spec is None:
        raise sec.error("object", 'missing: "module:attribute" or "path/to/file.py:attribute"')
    params = sec.table.get("params", {})
    if not isinstance(params, dict):
        raise sec.error("params", f"expected a table of keyword arguments, got {params!r}")
    try:
        check_spec(spec, base_dir)
    except ControllerObjectError as e:
        raise sec.error("object", str(e)) from None
    if params:
        sec.out["params"] = copy.deepcopy(params)
