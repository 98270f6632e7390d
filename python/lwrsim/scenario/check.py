"""A scenario document checked as a whole: every section, every mistake reported."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from .._core import DEFAULTS
from ..limits import LIMITS, check_name, quote
from ..model.robot import Robot
from ..tomlread import plain_copy
from .controller import CONTROLLER_FIELDS, CONTROLLER_KINDS, CONTROLLERS, _ControllerContext, _not_a_field
from .errors import ScenarioError
from .extras import _payload_section, _sensors_section, _wrench_section
from .files import ROBOT_FIELDS, _load_robot
from .plant import INTEGRATORS, PLANTS, _mujoco_friction_constraint
from .reference import CARTESIAN_FIELDS, REFERENCES, _cartesian_reference, _joint_speed_limits, _points, _within_limits
from .section import _Section
from .stability import hold_gain

# Documents already checked: a run checks its scenario file, then the scenario with
# its settings, and does so again every run; a study checks its scenario once per
# variation. The check is a function of the document, where it comes from and the
# robots it reads, and `_load_robot` hands out the same (immutable) Robot while its
# file is unchanged, so a hit whose robots are still those objects is that check's
# result. A Python controller's file is looked for by the check: such documents are
# checked every time.
_CHECKED: dict[tuple[str, str, str], tuple[dict, dict[str, Robot]]] = {}
_MAX_CHECKED = 64


def check(doc: dict, source: str, base_dir: Path) -> tuple[dict, dict[str, Robot]]:
    """`_check`'s resolved document (a fresh copy, the caller's to change) and robots,
    from the checks already made where the same document, source and folder read
    the same robot files."""
    controller = doc.get("controller") if isinstance(doc, dict) else None
    if isinstance(controller, dict) and controller.get("type") == "python":
        return _check(doc, source, base_dir)
    try:
        key = (json.dumps(doc), source, os.path.abspath(base_dir))
    except (TypeError, ValueError):  # a TOML date, or anything JSON has no form for
        return _check(doc, source, base_dir)
    hit = _CHECKED.get(key)
    if hit is not None and _same_robots(*hit, base_dir, source):
        return plain_copy(hit[0]), dict(hit[1])
    resolved, robots = _check(doc, source, base_dir)
    if len(_CHECKED) >= _MAX_CHECKED:
        _CHECKED.clear()
    _CHECKED[key] = (plain_copy(resolved), dict(robots))
    return resolved, robots


def _same_robots(resolved: dict, robots: dict[str, Robot], base_dir: Path, source: str) -> bool:
    """Whether each robot a check read is still the one its file gives (a file gone
    or changed: the check is made again, and reports it)."""
    try:
        return all(
            _load_robot(resolved[s][ROBOT_FIELDS[s]], base_dir, f"{s}.{ROBOT_FIELDS[s]}", source) is robot
            for s, robot in robots.items()
        )
    except ScenarioError:
        return False


def _check(doc: dict, source: str, base_dir: Path) -> tuple[dict, dict[str, Robot]]:
    """Checks every section and reports every mistake: each section is checked on
    its own (a section that needs another, e.g. the controller the timing, is
    skipped when that one failed), and all the messages are raised together."""
    if not isinstance(doc, dict):
        raise ScenarioError(f"{source}: expected a TOML document")
    errors: list[str] = []
    st: dict[str, Any] = {}

    def step(fn, *needs: str) -> None:
        if all(k in st for k in needs):
            try:
                fn()
            except ScenarioError as e:
                errors.extend(e.errors)

    def top():
        known = {
            "name",
            "description",
            "robot",
            "plant",
            "timing",
            "reference",
            "controller",
            "model_error",
            "output",
            "sensors",
            "payload",
            "external_wrench",
        }
        bad = [k for k in doc if k not in known]
        if bad:
            raise ScenarioError(
                f"{source}: field '{str(bad[0])[:60]}': unknown section (expected one of: "
                f"{', '.join(sorted(known))})" + (f"; also unknown: {quote(bad[1:], 80)}" if bad[1:] else "")
            )

    def name():
        value = doc.get("name")
        if value is None:
            raise ScenarioError(f"{source}: field 'name': missing")
        problem = check_name(value)  # the name becomes part of the run directory's path
        if problem:
            raise ScenarioError(f"{source}: field 'name': {problem}")
        st["name"] = value

    def description():
        value = doc.get("description", "")
        if not isinstance(value, str):
            raise ScenarioError(f"{source}: field 'description': expected a string")
        st["description"] = value

    def robot():
        rsec = _Section(source, "robot", doc.get("robot"), {"name"})
        rsec.string("name", default=DEFAULTS["robot"])
        st["robot_robot"] = _load_robot(rsec.out["name"], base_dir, "robot.name", source)
        st["robot"] = rsec.out

    def plant():
        psec = _Section(
            source,
            "plant",
            doc.get("plant"),
            {"type", "integrator", "substeps", "friction", "friction_epsilon", "friction_solref", "friction_solimp"},
        )
        ptype = psec.choice("type", PLANTS, default="analytic")
        psec.choice("integrator", INTEGRATORS[ptype], default=INTEGRATORS[ptype][0])
        psec.integer("substeps", default=DEFAULTS["substeps"], minimum=1, maximum=LIMITS["max_substeps"])
        psec.boolean("friction", default=True)
        psec.number("friction_epsilon", default=DEFAULTS["friction_epsilon"], minimum=0.0, strict=True)
        tsec_doc = doc.get("timing") if isinstance(doc.get("timing"), dict) else {}
        _mujoco_friction_constraint(psec, ptype, tsec_doc.get("ts", 1e-3))
        st["plant"] = psec.out

    def timing():
        tsec = _Section(source, "timing", doc.get("timing"), {"ts", "duration", "settle", "delay_samples"})
        tsec.number("ts", default=DEFAULTS["ts"], minimum=0.0, strict=True)
        tsec.number("settle", default=DEFAULTS["settle"], minimum=0.0)
        if tsec.has("duration"):
            tsec.number("duration", minimum=0.0, strict=True)
        tsec.integer("delay_samples", default=DEFAULTS["delay_samples"], minimum=0, maximum=LIMITS["max_delay_samples"])
        st["timing"] = tsec.out

    def reference():
        robot = st["robot_robot"]
        ref_doc = doc.get("reference") or {}
        rtype = ref_doc.get("type", "joint") if isinstance(ref_doc, dict) else "joint"
        if rtype == "cartesian":
            refsec = _Section(source, "reference", ref_doc, CARTESIAN_FIELDS)
            refsec.choice("type", REFERENCES)
            points = _cartesian_reference(refsec, robot)
        elif rtype == "fourier":  # a periodic excitation (lwrsim excite; identification/excitation.py)
            from ..identification.excitation import check_reference

            refsec = _Section(source, "reference", ref_doc, {"type", "period", "periods", "offset", "a", "b"})
            refsec.choice("type", REFERENCES)
            points = check_reference(refsec, robot)
        else:
            refsec = _Section(
                source,
                "reference",
                ref_doc,
                {"type", "points", "points_deg", "qd_max", "qd_max_deg_s", "qdd_max", "qdd_max_deg_s2", "dwell"},
            )
            refsec.choice("type", REFERENCES, default="joint")
            points = _points(refsec, robot.dof)
            for i, p in enumerate(points):
                _within_limits(refsec, "points", f"point {i + 1}", robot, p)
            _joint_speed_limits(refsec, robot, "qd_max", "qd_max_deg_s", "qdd_max", "qdd_max_deg_s2")
            refsec.number("dwell", default=DEFAULTS["dwell"], minimum=0.0)
        st["reference"], st["points"] = refsec.out, points

    def controller():
        # points: None when the reference failed (its own error is reported); the PID's
        # stability over the reference's inertias is then left until it is fixed.
        plant = st.get("plant")  # the ideal hold while [plant] has its own error
        ctx = _ControllerContext(
            robot=st["robot_robot"],
            points=st.get("points"),
            ts=st["timing"]["ts"],
            delay=st["timing"]["delay_samples"],
            base_dir=base_dir,
            hold=hold_gain(plant["type"], plant["integrator"], plant["substeps"]) if plant else 0.5,
        )
        csec = _Section(source, "controller", doc.get("controller"), set().union(*CONTROLLER_FIELDS.values()))
        kind = csec.choice("type", CONTROLLERS)
        for key in csec.table:
            if key not in CONTROLLER_FIELDS[kind]:
                raise csec.error(key, _not_a_field(kind, key))
        CONTROLLER_KINDS[kind](csec, ctx)
        st["controller"] = csec.out

    def model_error():
        n = st["robot_robot"].dof
        msec = _Section(source, "model_error", doc.get("model_error"), {"robot", "scale"})
        if msec.has("robot"):
            msec.string("robot")
            model = _load_robot(msec.out["robot"], base_dir, "model_error.robot", source)
            if model.dof != n:
                raise msec.error("robot", f"the controller's model has {model.dof} joints, the plant's robot {n}")
            st["model_error_robot"] = model
        scale = msec.number("scale", default=1.0, minimum=0.0, strict=True)
        if not 1e-3 <= scale <= 1e3:  # beyond, the scaled model underflows or overflows
            raise msec.error("scale", f"must be between 0.001 and 1000, got {scale:g}")
        st["model_error"] = msec.out

    def output():
        osec = _Section(source, "output", doc.get("output"), {"figures", "dpi", "csv", "mat", "decimate"})
        osec.boolean("figures", default=True)
        osec.boolean("csv", default=True)
        osec.boolean("mat", default=False)
        osec.integer("decimate", default=1, minimum=1, maximum=1_000_000)
        osec.integer("dpi", default=110, minimum=LIMITS["min_dpi"], maximum=LIMITS["max_dpi"])
        st["output"] = osec.out

    def extras():
        robot, ts = st["robot_robot"], st["timing"]["ts"]
        for key, value in (
            ("sensors", _sensors_section(doc, source, robot, ts)),
            ("payload", _payload_section(doc, source)),
            ("external_wrench", _wrench_section(doc, source, robot)),
        ):
            if value is not None:
                st[key] = value

    step(top)
    step(name)
    step(description)
    step(robot)
    step(plant)
    step(timing)
    step(reference, "robot")
    step(controller, "robot", "timing")
    step(model_error, "robot")
    step(output)
    step(extras, "robot", "timing")
    if errors:
        raise ScenarioError.collect(errors)
    keys = ("name", "description", "robot", "plant", "timing", "reference", "controller", "model_error", "output")
    optional = ("sensors", "payload", "external_wrench")
    robots = {"robot": st["robot_robot"]} | (
        {"model_error": st["model_error_robot"]} if "model_error_robot" in st else {}
    )
    return {k: st[k] for k in keys} | {k: st[k] for k in optional if k in st}, robots
