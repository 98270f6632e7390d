"""The optional sections: [sensors] (docs/sensors.md), [payload] and [[external_wrench]]."""

from __future__ import annotations

import math

import numpy as np

from .. import _core
from ..model.robot import Robot
from .errors import ScenarioError
from .section import _Section

VELOCITY_ESTIMATES = tuple(_core.NAMES["velocity"])  # the first is the default
FILTERING = tuple(_core.FILTERING_VELOCITY_ESTIMATES)  # these need velocity_fc


WRENCH_PROFILES = tuple(_core.NAMES["profile"])  # the first is the default
# Every field some profile takes (which one takes which: _core.WRENCH_PROFILE_FIELDS).
WRENCH_PROFILE_FIELDS = tuple(dict.fromkeys(f for fields in _core.WRENCH_PROFILE_FIELDS.values() for f in fields))


def _sensors_section(doc: dict, source: str, robot: Robot, ts: float) -> dict | None:
    """[sensors]: encoders, velocity estimate, torque sensors (docs/sensors.md)."""
    if doc.get("sensors") is None:
        return None
    sec = _Section(
        source,
        "sensors",
        doc["sensors"],
        {"encoder_counts", "velocity", "velocity_fc", "torque_noise", "torque_bias", "torque_fc", "seed"},
    )
    n = robot.dof
    counts = (
        sec.per_joint("encoder_counts", n, positive=True, unit="counts per revolution")
        if sec.has("encoder_counts")
        else None
    )
    if counts is not None and np.any(counts != np.round(counts)):
        raise sec.error("encoder_counts", f"expected whole numbers of counts, got {counts.tolist()}")
    kind = sec.choice("velocity", VELOCITY_ESTIMATES, default=VELOCITY_ESTIMATES[0])
    if kind in FILTERING:
        fc = sec.number("velocity_fc", required=True, minimum=0.0, strict=True)
        if fc >= 0.5 / ts:
            raise sec.error(
                "velocity_fc", f"{fc:g} Hz must be below the Nyquist frequency {0.5 / ts:g} Hz of timing.ts"
            )
    elif sec.has("velocity_fc"):
        only = " or ".join(f'"{k}"' for k in FILTERING)
        raise sec.error("velocity_fc", f"only with velocity = {only} (velocity is {kind!r})")
    sec.per_joint("torque_noise", n, default=np.zeros(n), unit="N*m")
    if any(x < 0 for x in sec.out["torque_noise"]):
        raise sec.error("torque_noise", "standard deviations must be >= 0")
    sec.per_joint("torque_bias", n, default=np.zeros(n), unit="N*m")
    if sec.has("torque_fc"):
        fc = sec.number("torque_fc", minimum=0.0, strict=True, required=True)
        if fc >= 0.5 / ts:
            raise sec.error("torque_fc", f"{fc:g} Hz must be below the Nyquist frequency {0.5 / ts:g} Hz of timing.ts")
    seed = sec.table.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise sec.error("seed", f"expected an integer >= 0, got {seed!r}")
    sec.out["seed"] = seed
    return sec.out


def _vector3(sec: _Section, key: str, default=(0.0, 0.0, 0.0), count: int = 3) -> list[float]:
    v = sec.table.get(key, list(default))
    if (
        not isinstance(v, list)
        or len(v) != count
        or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in v)
    ):
        raise sec.error(key, f"expected a list of {count} finite numbers, got {v!r}")
    sec.out[key] = [float(x) for x in v]
    return sec.out[key]


def _payload_section(doc: dict, source: str) -> dict | None:
    """[payload]: a rigid body on the tool (mass, centre of mass and inertia about
    it in the tool frame) that the plant carries; in_model: whether the
    controller's model carries it too."""
    if doc.get("payload") is None:
        return None
    sec = _Section(source, "payload", doc["payload"], {"mass", "com", "inertia", "in_model"})
    sec.number("mass", required=True, minimum=0.0, strict=True)
    _vector3(sec, "com")
    inertia = _vector3(sec, "inertia", default=(0.0,) * 6, count=6)
    from ..model.loads import inertia_problem

    problem = inertia_problem(inertia)
    if problem:
        raise sec.error("inertia", f"[Ixx, Iyy, Izz, Ixy, Ixz, Iyz] about the centre of mass: {problem}")
    sec.boolean("in_model", default=True)
    return sec.out


def _wrench_section(doc: dict, source: str, robot: Robot) -> list | None:
    """[[external_wrench]]: a force and moment (world frame) on the tool or a link,
    at a point given in that body's frame, scaled by a profile of time."""
    items = doc.get("external_wrench")
    if items is None:
        return None
    if not isinstance(items, list):
        raise ScenarioError(f"{source}: field 'external_wrench': expected an array of tables [[external_wrench]]")
    out = []
    for i, item in enumerate(items):
        sec = _Section(
            source,
            f"external_wrench[{i}]",
            item,
            {"link", "point", "force", "moment", "profile", *WRENCH_PROFILE_FIELDS},
        )
        link = sec.table.get("link", "tool")
        if link != "tool" and (isinstance(link, bool) or not isinstance(link, int) or not 1 <= link <= robot.dof):
            raise sec.error("link", f'expected "tool" or a link number 1..{robot.dof}, got {link!r}')
        sec.out["link"] = link
        _vector3(sec, "point")
        _vector3(sec, "force")
        _vector3(sec, "moment")
        profile = sec.choice("profile", WRENCH_PROFILES, default=WRENCH_PROFILES[0])
        given = {key: sec.table[key] for key in WRENCH_PROFILE_FIELDS if sec.has(key)}
        try:
            sec.out.update(_core.check_wrench_profile(profile, given))
        except _core.ConfigError as e:
            field, _, problem = str(e).partition(": ")  # the core names the field first
            raise sec.error(field, problem) from None
        out.append(sec.out)
    return out
