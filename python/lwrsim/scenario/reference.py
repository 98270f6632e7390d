"""The [reference] section: joint-space points and the Cartesian reference."""

from __future__ import annotations

import math

import numpy as np

from .. import _core
from .._core import DEFAULTS
from ..limits import quote
from ..model.robot import Robot
from .section import _Section

REFERENCES = ("joint", "cartesian", "fourier")


ORIENTATION_MODES = tuple(_core.NAMES["orientation"])  # the first is the default


def _points(sec: _Section, n: int) -> np.ndarray:
    key = "points_deg" if sec.has("points_deg") else "points"
    if sec.has("points") and sec.has("points_deg"):
        raise sec.error("points", "give either points (rad) or points_deg, not both")
    if not sec.has(key):
        raise sec.error("points", f"missing: a list of at least 2 points of {n} joint values (or points_deg)")
    pts = sec.table[key]
    if not isinstance(pts, list) or len(pts) < 2:
        raise sec.error(key, "expected a list of at least 2 points")
    out = []
    for i, p in enumerate(pts):
        if not isinstance(p, list) or len(p) != n:
            raise sec.error(key, f"point {i + 1}: expected {n} joint values, got {quote(p)}")
        row = []
        for j, x in enumerate(p):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise sec.error(key, f"point {i + 1}, joint {j + 1}: expected a finite number, got {quote(x)}")
            row.append(float(x))
        out.append(row)
    arr = np.array(out)
    if key == "points_deg":
        arr = np.radians(arr)
    sec.out["points"] = arr.tolist()
    return arr


def _within_limits(sec: _Section, key: str, label: str, robot: Robot, q: np.ndarray) -> None:
    # As Python floats: a check reads every point, and numpy scalars compare slowly.
    rows = zip(robot.q_min.tolist(), np.asarray(q, dtype=float).tolist(), robot.q_max.tolist())
    for j, (lo, x, hi) in enumerate(rows):
        if not lo <= x <= hi:
            unit, f = ("deg", math.degrees) if robot.revolute[j] else ("m", float)
            raise sec.error(
                key,
                f"{label}, joint {j + 1} ({robot.joint_names[j]}): {f(x):.4g} {unit} is outside the "
                f"joint limits [{f(lo):.4g}, {f(hi):.4g}] {unit}",
            )


def _joint_speed_limits(sec: _Section, robot: Robot, kv: str, kv_deg: str, ka: str, ka_deg: str) -> None:
    """Velocity and acceleration limits of a joint-space law: default the robot's."""
    n = robot.dof
    sec.per_joint(kv, n, positive=True, deg_key=kv_deg, default=robot.qd_max, unit="rad/s")
    qdd = robot.qdd_max
    sec.per_joint(
        ka,
        n,
        positive=True,
        deg_key=ka_deg,
        default=qdd if np.all(np.isfinite(qdd)) else None,
        unit="rad/s^2; the robot file gives no acceleration limits",
    )
    v = np.array(sec.out[kv])
    over = np.nonzero(v > robot.qd_max * (1 + 1e-12))[0]
    if over.size:
        j = int(over[0])
        raise sec.error(
            kv,
            f"joint {j + 1} ({robot.joint_names[j]}): {v[j]:.4g} rad/s exceeds the robot's "
            f"velocity limit {robot.qd_max[j]:.4g} rad/s",
        )


CARTESIAN_FIELDS = {
    "type",
    "start",
    "start_deg",
    "seed",
    "seed_deg",
    "positions",
    "orientations",
    "orientations_deg",
    "orientation",
    "v_max",
    "a_max",
    "w_max",
    "w_max_deg_s",
    "wd_max",
    "wd_max_deg_s2",
    "dwell",
    "joint_qd_max",
    "joint_qd_max_deg_s",
    "joint_qdd_max",
    "joint_qdd_max_deg_s2",
    "approach_dwell",
    "igm_position_tolerance",
    "igm_orientation_tolerance",
    "igm_damping",
    "igm_sigma_threshold",
}


def _rows(sec: _Section, key: str, deg_key: str | None, width: int, what: str, count: int | None = None):
    if deg_key and sec.has(key) and sec.has(deg_key):
        raise sec.error(key, f"give either {key} or {deg_key}, not both")
    use = deg_key if deg_key and sec.has(deg_key) else key
    if not sec.has(use):
        raise sec.error(key, f"missing: a list of {what}s of {width} values" + (f" (or {deg_key})" if deg_key else ""))
    rows = sec.table[use]
    if not isinstance(rows, list):
        raise sec.error(use, f"expected a list of {what}s")
    if count is None and len(rows) < 2:
        raise sec.error(use, f"expected a list of at least 2 {what}s")
    if count is not None and len(rows) != count:
        raise sec.error(use, f"expected {count} {what}s (one per position), got {len(rows)}")
    out = []
    for i, r in enumerate(rows):
        if not isinstance(r, list) or len(r) != width:
            raise sec.error(use, f"{what} {i + 1}: expected {width} values, got {quote(r)}")
        for x in r:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise sec.error(use, f"{what} {i + 1}: expected finite numbers, got {quote(r)}")
        out.append([float(x) for x in r])
    arr = np.array(out)
    if use == deg_key:
        arr = np.radians(arr)
    sec.out[key] = arr.tolist()
    return arr


def _cartesian_reference(sec: _Section, robot: Robot) -> np.ndarray:
    """The cartesian reference: a joint move from `start` out of (say) a singular
    pose to the IGM solution of the first pose nearest `seed`, then the degree-5
    Cartesian motion through the poses. Returns the joint configurations known
    before the run (start, seed) for the gain checks."""
    n = robot.dof
    start = sec.per_joint("start", n, deg_key="start_deg", default=np.zeros(n), unit="rad")
    seed = sec.per_joint(
        "seed", n, deg_key="seed_deg", unit="rad: the joint configuration the first pose is solved from"
    )
    _within_limits(sec, "start", "start", robot, start)
    _within_limits(sec, "seed", "seed", robot, seed)
    positions = _rows(sec, "positions", None, 3, "position")
    _rows(sec, "orientations", "orientations_deg", 3, "orientation", count=len(positions))
    sec.choice("orientation", ORIENTATION_MODES, default=ORIENTATION_MODES[0])
    sec.per_joint("v_max", 3, positive=True, unit="m/s", what="coordinate")
    sec.per_joint("a_max", 3, positive=True, unit="m/s^2", what="coordinate")
    sec.per_joint("w_max", 3, positive=True, deg_key="w_max_deg_s", unit="rad/s", what="coordinate")
    sec.per_joint("wd_max", 3, positive=True, deg_key="wd_max_deg_s2", unit="rad/s^2", what="coordinate")
    sec.number("dwell", default=DEFAULTS["dwell"], minimum=0.0)
    _joint_speed_limits(sec, robot, "joint_qd_max", "joint_qd_max_deg_s", "joint_qdd_max", "joint_qdd_max_deg_s2")
    sec.number("approach_dwell", default=0.0, minimum=0.0)
    igm = _core.IGM_DEFAULTS
    sec.number("igm_position_tolerance", default=igm["tol_p"], minimum=0.0, strict=True)  # m
    sec.number("igm_orientation_tolerance", default=igm["tol_o"], minimum=0.0, strict=True)  # rad
    sec.number("igm_damping", default=igm["damping"], minimum=0.0)
    sec.number("igm_sigma_threshold", default=igm["sigma_threshold"], minimum=0.0)
    # Unreachable targets are refused here, before anything runs (the IGM's own reach check).
    refused = _core.first_out_of_reach(robot, positions)
    if refused is not None:
        i, dist, radius = refused
        centre, _ = _core.reach(robot)
        raise sec.error(
            "positions",
            f"position {i + 1} {np.array2string(positions[i], precision=4)} m is out of reach: {dist:.4f} m from the "
            f"shoulder {np.array2string(centre, precision=4)}, the reach is {radius:.4f} m",
        )
    return np.array([start, seed])
