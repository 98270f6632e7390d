"""Scenario files → checked scenarios.

A scenario is one experiment: the robot, the plant that simulates it, the timing,
the reference, the controller, an optional model error and what to write. It is
TOML (docs/scenario-file.md); every field is checked and every default is filled
in, so the resolved scenario written with each run reproduces it exactly.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, overload

import numpy as np

from . import _core
from . import data as data_files
from .limits import LIMITS, check_name, quote
from .plants.integrators import DEFAULT_INTEGRATOR as MUJOCO_DEFAULT
from .plants.integrators import INTEGRATORS as MUJOCO_INTEGRATORS
from .robot import Robot, RobotFileError
from .tomlread import read_toml


class ScenarioError(ValueError):
    """A scenario that cannot be run, and why (names the file and the field).
    `errors` lists every mistake found (one message each); str() joins them, one
    per line."""

    def __init__(self, message: str = ""):
        super().__init__(message)
        self.errors = [message]

    @classmethod
    def collect(cls, errors: list[str]) -> ScenarioError:
        e = cls("\n".join(errors))
        e.errors = list(errors)
        return e


PLANTS = ("analytic", "mujoco")
INTEGRATORS = {  # the first of each is the default
    "analytic": tuple(_core.NAMES["integrator"]),  # the core's plant
    "mujoco": (MUJOCO_DEFAULT, *(k for k in MUJOCO_INTEGRATORS if k != MUJOCO_DEFAULT)),
}
FRICTION_COMPENSATION = tuple(_core.NAMES["friction"])  # the first is the default
REFERENCES = ("joint", "cartesian", "fourier")
ORIENTATION_MODES = tuple(_core.NAMES["orientation"])  # the first is the default


def builtin_scenarios() -> list[str]:
    return data_files.builtin("scenarios")


def _resolve(name_or_path: str | Path) -> Path:
    return data_files.resolve("scenarios", name_or_path, ScenarioError)


# --- field checking -------------------------------------------------------------------


class _Section:
    """Reads one table of a scenario, checking each field and recording defaults."""

    def __init__(self, source: str, name: str, table: Any, known: set[str]):
        self.source, self.name = source, name
        if table is None:
            table = {}
        if not isinstance(table, dict):
            raise self.error("", f"expected a table [{name}], got {type(table).__name__}")
        unknown = [key for key in table if key not in known]
        if unknown:
            also = f"; also unknown: {', '.join(quote(k, 40) for k in unknown[1:5])}" if unknown[1:] else ""
            raise self.error(str(unknown[0])[:60],
                             f"unknown field (expected one of: {', '.join(sorted(known))}){also}")
        self.table = table
        self.out: dict[str, Any] = {}

    def error(self, key: str, message: str) -> ScenarioError:
        where = f"{self.name}.{key}" if key else self.name
        return ScenarioError(f"{self.source}: field '{where}': {message}")

    def has(self, key: str) -> bool:
        return key in self.table

    def choice(self, key: str, options: tuple[str, ...], default: str | None = None) -> str:
        if key not in self.table:
            if default is None:
                raise self.error(key, f"missing (one of: {', '.join(options)})")
            self.out[key] = default
            return default
        v = self.table[key]
        if v not in options:
            raise self.error(key, f"expected one of {', '.join(repr(o) for o in options)}, got {quote(v)}")
        self.out[key] = v
        return v

    def string(self, key: str, default: str | None = None) -> str | None:
        v = self.table.get(key, default)
        if v is not None and not isinstance(v, str):
            raise self.error(key, f"expected a string, got {quote(v)}")
        if v is not None:
            self.out[key] = v
        return v

    def boolean(self, key: str, default: bool) -> bool:
        v = self.table.get(key, default)
        if not isinstance(v, bool):
            raise self.error(key, f"expected true or false, got {quote(v)}")
        self.out[key] = v
        return v

    @overload
    def number(self, key: str, default: float, minimum: float | None = None, strict: bool = False,
               required: bool = False) -> float: ...
    @overload
    def number(self, key: str, default: None = None, minimum: float | None = None, strict: bool = False, *,
               required: Literal[True]) -> float: ...
    @overload
    def number(self, key: str, default: None = None, minimum: float | None = None, strict: bool = False,
               required: bool = False) -> float | None: ...

    def number(self, key: str, default: float | None = None, minimum: float | None = None,
               strict: bool = False, required: bool = False) -> float | None:
        if key not in self.table:
            if required:
                raise self.error(key, "missing")
            if default is not None:
                self.out[key] = default
            return default
        v = self.table[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.error(key, f"expected a finite number, got {quote(v)}")
        v = float(v)
        if minimum is not None and (v <= minimum if strict else v < minimum):
            raise self.error(key, f"must be {'>' if strict else '>='} {minimum:g}, got {v:g}")
        self.out[key] = v
        return v

    def integer(self, key: str, default: int, minimum: int, maximum: int) -> int:
        """Every integer setting is bounded (a count of samples, steps or pixels: the
        core's LIMITS), so none can hang or exhaust memory."""
        v = self.table.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(key, f"expected an integer, got {quote(v)}")
        if v < minimum:
            raise self.error(key, f"must be >= {minimum}, got {v}")
        if v > maximum:
            raise self.error(key, f"must be <= {maximum} (limit), got {quote(v)}")
        self.out[key] = v
        return v

    def per_joint(self, key: str, n: int, positive: bool = False, deg_key: str | None = None,
                  default: np.ndarray | None = None, unit: str = "", what: str = "joint") -> np.ndarray:
        """A per-joint (or per-coordinate: what="coordinate") value: a scalar (the
        same for all) or a list of n numbers, in SI under `key` or in degrees under
        `deg_key`. Recorded in SI. Missing without a default: an error."""
        if deg_key and key in self.table and deg_key in self.table:
            raise self.error(key, f"give either {key} or {deg_key}, not both")
        use = deg_key if deg_key and deg_key in self.table else key
        if use not in self.table:
            if default is not None:
                self.out[key] = [float(x) for x in default]
                return np.asarray(default, dtype=float)
            hint = f" ({unit})" if unit else ""
            alt = f" or {deg_key}" if deg_key else ""
            raise self.error(key, f"missing{hint}: a number or a list of {n}{alt}")
        v = self.table[use]
        vals = v if isinstance(v, list) else [v] * n
        if len(vals) != n:
            raise self.error(use, f"expected a number or a list of {n} numbers (one per {what}), got {len(vals)}")
        out = []
        for j, x in enumerate(vals):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise self.error(use, f"{what} {j + 1}: expected a finite number, got {quote(x)}")
            if positive and x <= 0:
                raise self.error(use, f"{what} {j + 1}: must be > 0, got {x:g}")
            out.append(float(x))
        arr = np.array(out)
        if use == deg_key:
            arr = np.radians(arr)
        self.out[key] = arr.tolist()
        return arr


@dataclass
class Scenario:
    """A checked scenario: `resolved` holds every field with its default filled in
    (SI units, radians), ready to be written back as TOML."""

    name: str
    source: str
    resolved: dict
    base_dir: Path = field(default_factory=Path.cwd)
    robots: dict[str, Robot] = field(default_factory=dict, repr=False, compare=False)
    """The robots the check read, by section ("robot", "model_error"): a run uses
    these objects rather than reading the files again."""

    def __getstate__(self) -> dict:
        # Compiled robots do not pickle: a copy sent elsewhere (a Ray worker) reads them again.
        return {**self.__dict__, "robots": {}}

    # --- construction ---------------------------------------------------------------
    @classmethod
    def load(cls, name_or_path: str | Path) -> Scenario:
        path = _resolve(name_or_path)
        doc = read_toml(path, ScenarioError)
        return cls.from_dict(doc, source=str(path), base_dir=path.parent)

    @classmethod
    def from_dict(cls, doc: dict, source: str = "<scenario>", base_dir: Path | None = None) -> Scenario:
        base_dir = base_dir or Path.cwd()
        resolved, robots = _check(doc, source, base_dir)
        return cls(name=resolved["name"], source=source, resolved=resolved, base_dir=base_dir, robots=robots)

    def with_settings(self, settings: dict[str, Any]) -> Scenario:
        """A copy with fields overridden by dotted keys, e.g. {"controller.omega": 20}.
        The result is checked again as a whole."""
        doc = copy.deepcopy(self.resolved)
        changed = []
        for key, value in settings.items():
            parts = key.split(".")
            if len(parts) < 2:
                raise ScenarioError(f"setting {key!r}: expected section.field, e.g. plant.type")
            table = doc
            for p in parts[:-1]:
                node = table.setdefault(p, {})
                if not isinstance(node, dict):
                    raise ScenarioError(f"setting {key!r}: {p} is not a table")
                table = node
            _drop_alternates(table, parts[-1])
            if key == "plant.type" and value != table.get("type"):
                # Fields of the old plant's kind give way to the new plant's defaults.
                for own in ("integrator", "friction_solref", "friction_solimp"):
                    if f"plant.{own}" not in settings:
                        table.pop(own, None)
            if table.get(parts[-1]) != value:
                changed.append(f"{key[:60]} = {quote(value, 40)}")
            table[parts[-1]] = value
        if changed and "description" not in settings:  # the resolved scenario says what was changed
            doc["description"] = f"{doc.get('description', '')} [with {', '.join(changed)}]".strip()
        return Scenario.from_dict(doc, source=f"{self.source} (with {', '.join(settings)})", base_dir=self.base_dir)

    # --- accessors --------------------------------------------------------------------
    def __getitem__(self, section: str) -> dict:
        return self.resolved[section]

    def loaded_robot(self, section: str) -> Robot | None:
        """The robot file named by [robot] or [model_error] as read (None where
        [model_error] names none): the object the check read, else read now."""
        key = {"robot": "name", "model_error": "robot"}[section]
        name = self.resolved.get(section, {}).get(key)
        if not name:
            return None
        if section not in self.robots:
            self.robots[section] = _load_robot(name, self.base_dir, f"{section}.{key}", self.source)
        return self.robots[section]

    def robot(self) -> Robot:
        """The plant's robot (friction removed when plant.friction is false)."""
        robot = self.loaded_robot("robot")
        assert robot is not None  # [robot] always has a name (resolved)
        return robot if self.resolved["plant"]["friction"] else robot.without_friction()

    def controller_model(self, plant_robot: Robot | None = None) -> Robot:
        """The controller's own model: the plant's robot unless model_error says otherwise."""
        me = self.resolved["model_error"]
        plant_robot = plant_robot or self.robot()
        named = self.loaded_robot("model_error")
        if named is not None:
            model = named
            if not self.resolved["plant"]["friction"]:
                model = model.without_friction()
        else:
            model = plant_robot
        if me["scale"] != 1.0:
            model = model.scaled(me["scale"])
        return model


def _drop_alternates(table: dict, key: str) -> None:
    """A setting replaces its alternative spellings (kv_deg_s for kv, kp/kv for
    omega, ...) rather than clash with them."""
    stems = {
        "points": ["points_deg"], "points_deg": ["points"],
        "kv_deg_s": ["kv"], "ka": ["ka_deg_s2"], "ka_deg_s2": ["ka"],
        # kv names both the reference's velocity limit and the controller's gain.
        "kv": ["kv_deg_s", "omega", "zeta"],
        "omega": ["kp", "kv"], "kp": ["omega", "zeta"],
        "object": ["params"],  # another Python controller: its own keyword arguments or none
    }
    for stem, deg in (("start", "start_deg"), ("seed", "seed_deg"), ("orientations", "orientations_deg"),
                      ("kv_angular", "kv_angular_deg_s"), ("ka_angular", "ka_angular_deg_s2"),
                      ("joint_kv", "joint_kv_deg_s"), ("joint_ka", "joint_ka_deg_s2")):
        stems[stem], stems[deg] = [deg], [stem]
    for other in stems.get(key, []):
        table.pop(other, None)


# Robots read, by file and its modification time: a study checks its scenario once
# per variation, and reading the robot file is most of that check. A Robot never
# changes once built (its methods return copies), so one object serves them all.
_ROBOTS: dict[tuple, Robot] = {}


def _load_robot(name: str, base_dir: Path, field_name: str, source: str) -> Robot:
    p = Path(name)
    candidate = p if p.is_absolute() else base_dir / p
    target = candidate if (p.suffix in (".toml", ".urdf") or len(p.parts) > 1) else name
    try:
        from .robot import _resolve as resolve_robot

        path = resolve_robot(target)
        st = path.stat()
        key = (str(path), st.st_mtime_ns, st.st_size)
        if key not in _ROBOTS:
            if len(_ROBOTS) >= 32:
                _ROBOTS.clear()
            _ROBOTS[key] = Robot.load(path)
        return _ROBOTS[key]
    except OSError as e:
        raise ScenarioError(f"{source}: field '{field_name}': {target}: cannot be read: {e}") from None
    except RobotFileError as e:
        raise ScenarioError(f"{source}: field '{field_name}': {e}") from None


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
    for j in range(robot.dof):
        if not robot.q_min[j] <= q[j] <= robot.q_max[j]:
            unit, f = ("deg", math.degrees) if robot.revolute[j] else ("m", float)
            raise sec.error(
                key,
                f"{label}, joint {j + 1} ({robot.joint_names[j]}): {f(q[j]):.4g} {unit} is outside the "
                f"joint limits [{f(robot.q_min[j]):.4g}, {f(robot.q_max[j]):.4g}] {unit}",
            )


def _joint_speed_limits(sec: _Section, robot: Robot, kv: str, kv_deg: str, ka: str, ka_deg: str) -> None:
    """Velocity and acceleration limits of a joint-space law: default the robot's."""
    n = robot.dof
    sec.per_joint(kv, n, positive=True, deg_key=kv_deg, default=robot.qd_max, unit="rad/s")
    qdd = robot.qdd_max
    sec.per_joint(ka, n, positive=True, deg_key=ka_deg,
                  default=qdd if np.all(np.isfinite(qdd)) else None,
                  unit="rad/s^2; the robot file gives no acceleration limits")
    v = np.array(sec.out[kv])
    over = np.nonzero(v > robot.qd_max * (1 + 1e-12))[0]
    if over.size:
        j = int(over[0])
        raise sec.error(kv, f"joint {j + 1} ({robot.joint_names[j]}): {v[j]:.4g} rad/s exceeds the robot's "
                            f"velocity limit {robot.qd_max[j]:.4g} rad/s")


CARTESIAN_FIELDS = {
    "type", "start", "start_deg", "seed", "seed_deg", "positions", "orientations", "orientations_deg",
    "orientation", "kv_linear", "ka_linear", "kv_angular", "kv_angular_deg_s", "ka_angular",
    "ka_angular_deg_s2", "dwell", "joint_kv", "joint_kv_deg_s", "joint_ka", "joint_ka_deg_s2",
    "approach_dwell", "igm_tolerance", "igm_damping", "igm_sigma_threshold",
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
    seed = sec.per_joint("seed", n, deg_key="seed_deg", unit="rad: the joint configuration the first pose is solved from")
    _within_limits(sec, "start", "start", robot, start)
    _within_limits(sec, "seed", "seed", robot, seed)
    positions = _rows(sec, "positions", None, 3, "position")
    _rows(sec, "orientations", "orientations_deg", 3, "orientation", count=len(positions))
    sec.choice("orientation", ORIENTATION_MODES, default=ORIENTATION_MODES[0])
    sec.per_joint("kv_linear", 3, positive=True, unit="m/s", what="coordinate")
    sec.per_joint("ka_linear", 3, positive=True, unit="m/s^2", what="coordinate")
    sec.per_joint("kv_angular", 3, positive=True, deg_key="kv_angular_deg_s", unit="rad/s", what="coordinate")
    sec.per_joint("ka_angular", 3, positive=True, deg_key="ka_angular_deg_s2", unit="rad/s^2", what="coordinate")
    sec.number("dwell", default=0.0, minimum=0.0)
    _joint_speed_limits(sec, robot, "joint_kv", "joint_kv_deg_s", "joint_ka", "joint_ka_deg_s2")
    sec.number("approach_dwell", default=0.0, minimum=0.0)
    igm = _core.IGM_DEFAULTS
    sec.number("igm_tolerance", default=igm["tol_p"], minimum=0.0, strict=True)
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


def _mujoco_friction_constraint(sec: _Section, plant: str, ts: Any) -> None:
    """MuJoCo's Coulomb friction is a soft constraint: solref (time constant,
    damping ratio) and solimp (d0, d_width, width[, midpoint, power]) set how
    stiff. Only meaningful on the MuJoCo plant."""
    for key, sizes in (("friction_solref", (2,)), ("friction_solimp", (3, 5))):
        if not sec.has(key):
            continue
        if plant != "mujoco":
            raise sec.error(key, "only for the mujoco plant (the analytic plant's Coulomb friction is exact)")
        v = sec.table[key]
        if (not isinstance(v, list) or len(v) not in sizes
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in v)):
            raise sec.error(key, f"expected a list of {' or '.join(map(str, sizes))} finite numbers, got {quote(v)}")
        v = [float(x) for x in v]
        if key == "friction_solref":
            step = (float(ts) if isinstance(ts, (int, float)) else 1e-3) / sec.out["substeps"]
            if v[0] < 2 * step or v[1] <= 0:
                raise sec.error(key, f"time constant must be >= 2 MuJoCo steps ({2 * step:g} s) and the damping "
                                     f"ratio > 0, got {v}")
        elif not (0 < v[0] <= v[1] < 1 and v[2] > 0):
            raise sec.error(key, f"expected 0 < d0 <= d_width < 1 and width > 0, got {v}")
        sec.out[key] = v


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
        known = {"name", "description", "robot", "plant", "timing", "reference", "controller", "model_error", "output",
                 "sensors", "payload", "external_wrench"}
        bad = [k for k in doc if k not in known]
        if bad:
            raise ScenarioError(f"{source}: field '{str(bad[0])[:60]}': unknown section (expected one of: "
                                f"{', '.join(sorted(known))})" + (f"; also unknown: {quote(bad[1:], 80)}" if bad[1:] else ""))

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
        rsec.string("name", default="kuka_lwr4")
        st["robot_robot"] = _load_robot(rsec.out["name"], base_dir, "robot.name", source)
        st["robot"] = rsec.out

    def plant():
        psec = _Section(source, "plant", doc.get("plant"), {"type", "integrator", "substeps", "friction",
                                                            "friction_epsilon", "friction_solref", "friction_solimp"})
        ptype = psec.choice("type", PLANTS, default="analytic")
        psec.choice("integrator", INTEGRATORS[ptype], default=INTEGRATORS[ptype][0])
        psec.integer("substeps", default=1, minimum=1, maximum=LIMITS["max_substeps"])
        psec.boolean("friction", default=True)
        psec.number("friction_epsilon", default=1e-3, minimum=0.0, strict=True)
        tsec_doc = doc.get("timing") if isinstance(doc.get("timing"), dict) else {}
        _mujoco_friction_constraint(psec, ptype, tsec_doc.get("ts", 1e-3))
        st["plant"] = psec.out

    def timing():
        tsec = _Section(source, "timing", doc.get("timing"), {"ts", "duration", "settle", "delay_samples"})
        tsec.number("ts", default=1e-3, minimum=0.0, strict=True)
        tsec.number("settle", default=0.5, minimum=0.0)
        if tsec.has("duration"):
            tsec.number("duration", minimum=0.0, strict=True)
        tsec.integer("delay_samples", default=1, minimum=0, maximum=LIMITS["max_delay_samples"])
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
            from .identification.excitation import check_reference

            refsec = _Section(source, "reference", ref_doc, {"type", "period", "periods", "offset", "a", "b"})
            refsec.choice("type", REFERENCES)
            points = check_reference(refsec, robot)
        else:
            refsec = _Section(source, "reference", ref_doc,
                              {"type", "points", "points_deg", "kv", "kv_deg_s", "ka", "ka_deg_s2", "dwell"})
            refsec.choice("type", REFERENCES, default="joint")
            points = _points(refsec, robot.dof)
            for i, p in enumerate(points):
                _within_limits(refsec, "points", f"point {i + 1}", robot, p)
            _joint_speed_limits(refsec, robot, "kv", "kv_deg_s", "ka", "ka_deg_s2")
            refsec.number("dwell", default=0.0, minimum=0.0)
        st["reference"], st["points"] = refsec.out, points

    def controller():
        # points: None when the reference failed (its own error is reported); the PID's
        # stability over the reference's inertias is then left until it is fixed.
        plant = st.get("plant")  # the ideal hold while [plant] has its own error
        ctx = _ControllerContext(
            robot=st["robot_robot"], points=st.get("points"), ts=st["timing"]["ts"],
            delay=st["timing"]["delay_samples"], base_dir=base_dir,
            hold=hold_gain(plant["integrator"], plant["substeps"]) if plant else 0.5)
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
        osec = _Section(source, "output", doc.get("output"), {"figures", "dpi", "csv", "decimate"})
        osec.boolean("figures", default=True)
        osec.boolean("csv", default=True)
        osec.integer("decimate", default=1, minimum=1, maximum=1_000_000)
        osec.integer("dpi", default=110, minimum=LIMITS["min_dpi"], maximum=LIMITS["max_dpi"])
        st["output"] = osec.out

    def extras():
        robot, ts = st["robot_robot"], st["timing"]["ts"]
        for key, value in (("sensors", _sensors_section(doc, source, robot, ts)),
                           ("payload", _payload_section(doc, source)),
                           ("external_wrench", _wrench_section(doc, source, robot))):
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
    robots = {"robot": st["robot_robot"]} | ({"model_error": st["model_error_robot"]} if "model_error_robot" in st else {})
    return {k: st[k] for k in keys} | {k: st[k] for k in optional if k in st}, robots


# --- controller kinds (docs/scenario-file.md [controller]): one check each ----------------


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
    sec.number("fc", default=50.0, minimum=0.0, strict=True)
    if sec.out["fc"] >= 0.5 / ctx.ts:
        raise sec.error("fc", f"derivative filter cutoff {sec.out['fc']:g} Hz must be below the Nyquist "
                              f"frequency {0.5 / ctx.ts:g} Hz of timing.ts")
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
        omega = sec.per_joint("omega", n, positive=True, default=np.full(n, 2 * np.pi * 10), unit="rad/s")
        zeta = sec.per_joint("zeta", n, positive=True, default=np.ones(n))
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
    "python": {"type", "object", "params"},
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


def hold_gain(integrator: str, substeps: int) -> float:
    """How far one period's held acceleration a moves the position, in units of
    ts² a: 1/2 for an exact (rk4) integration; (s + 1) / (2 s) for the
    semi-implicit Euler steps of the time-stepping and MuJoCo integrators (s steps
    per period: the velocity is updated first, then moves the position). The
    stability checks use the plant's own step, not the ideal hold."""
    return 0.5 if integrator == "rk4" else (substeps + 1) / (2 * substeps)


def ctc_spectral_radius(kp: float, kv: float, ts: float, delay: int, hold: float = 0.5) -> float:
    """Spectral radius of the sampled error loop of one joint under computed torque
    with a perfect model: a double integrator driven through a zero-order hold by
    w = -kp e - kv ė, delayed by `delay` periods, the position advanced by
    hold · ts² per unit acceleration (hold_gain). Below 1 means stable."""
    # State: e, ė, then the `delay` commands waiting in the delay line.
    a = np.array([[1.0, ts], [0.0, 1.0]])
    b = np.array([ts * ts * hold, ts])
    k = np.array([kp, kv])
    size = 2 + delay
    m = np.zeros((size, size))
    m[:2, :2] = a
    if delay == 0:
        m[:2, :2] -= np.outer(b, k)
    else:
        m[:2, 2 + delay - 1] = b          # the oldest command acts now
        m[2, :2] = -k                      # the newest command enters the line
        for i in range(1, delay):
            m[2 + i, 2 + i - 1] = 1.0
    if not np.all(np.isfinite(m)):  # gains so large they overflow: unstable
        return math.inf
    return float(max(abs(np.linalg.eigvals(m))))


def pid_spectral_radius(kp: float, ki: float, kd: float, inertia: float, ts: float, delay: int,
                        hold: float = 0.5) -> float:
    """Spectral radius of the sampled loop of one joint under the discrete PID of
    docs/model.md §15 (checked as in §17), the joint seen as an inertia driven through a zero-order hold and a
    `delay`-period delay (no friction: the conservative case). Below 1 is stable."""
    a = np.array([[1.0, ts], [0.0, 1.0]])
    b = np.array([ts * ts * hold, ts]) / inertia
    # State: q, q̇, I_{k-1}, delay line. Reference 0: e = -q, I_k = I_{k-1} - Ts q,
    # u = Kp e + Ki I_k - Kd q̇ = -(Kp + Ki Ts) q - Kd q̇ + Ki I_{k-1}.
    # Without integral action the integrator state is decoupled (an eigenvalue 1
    # that the loop never sees): leave it out.
    k = np.array([-(kp + ki * ts), -kd, ki])
    s = 3 if ki > 0 else 2
    size = s + delay
    m = np.zeros((size, size))
    m[:2, :2] = a
    if s == 3:
        m[2, 0], m[2, 2] = -ts, 1.0
    if delay == 0:
        m[:2, :s] += np.outer(b, k[:s])
    else:
        m[:2, s + delay - 1] = b
        m[s, :s] = k[:s]
        for i in range(1, delay):
            m[s + i, s + i - 1] = 1.0
    if not np.all(np.isfinite(m)):  # gains so large they overflow: unstable
        return math.inf
    return float(max(abs(np.linalg.eigvals(m))))


def _check_pid_stability(sec: _Section, robot: Robot, points: np.ndarray, ts: float, delay: int,
                         hold: float = 0.5) -> None:
    """Each joint's loop must be stable over the inertia it sees along the reference
    (the diagonal of A(q) at the reference points, smallest and largest)."""
    diag = np.array([np.diag(robot.inertia(p)) for p in points])
    kp, ki, kd = (np.array(sec.out[k]) for k in ("kp", "ki", "kd"))
    for j in range(robot.dof):
        for inertia in (diag[:, j].min(), diag[:, j].max()):
            rho = pid_spectral_radius(kp[j], ki[j], kd[j], inertia, ts, delay, hold)
            if rho >= 1.0:
                raise sec.error(
                    "",
                    f"joint {j + 1} ({robot.joint_names[j]}): gains kp = {kp[j]:.4g}, ki = {ki[j]:.4g}, kd = {kd[j]:.4g} "
                    f"are unstable on an inertia of {inertia:.3g} kg*m^2 at Ts = {ts:g} s with a {delay}-sample delay "
                    f"(sampled loop spectral radius {rho:.3f} >= 1): lower kd or kp, or Ts",
                )


def _check_ctc_stability(sec: _Section, kp: np.ndarray, kv: np.ndarray, ts: float, delay: int,
                         hold: float = 0.5) -> None:
    for j in range(len(kp)):
        rho = ctc_spectral_radius(kp[j], kv[j], ts, delay, hold)
        if rho >= 1.0:
            raise sec.error(
                "omega" if sec.has("omega") or not sec.has("kp") else "kp",
                f"joint {j + 1}: gains Kp = {kp[j]:.4g}, Kv = {kv[j]:.4g} are unstable at Ts = {ts:g} s with a "
                f"{delay}-sample delay and the plant's own integration step (sampled error loop spectral radius "
                f"{rho:.3f} >= 1); lower omega or Ts",
            )


# --- user controllers, sensors, payload and external wrenches (docs/controllers.md, docs/sensors.md) ---

VELOCITY_ESTIMATES = ("exact", "difference", "lowpass", "butterworth2")
WRENCH_PROFILES = ("constant", "step", "ramp", "table")


def _python_controller_section(sec: _Section, base_dir: Path) -> None:
    """controller.type = "python": `object` names a controller ("module:attr" or
    "file.py:attr", relative to the scenario's folder), `params` the keyword
    arguments of a class. Imported here so a wrong name fails before the run."""
    from .controllers import load_object

    spec = sec.string("object")
    if spec is None:
        raise sec.error("object", 'missing: "module:attribute" or "path/to/file.py:attribute"')
    params = sec.table.get("params", {})
    if not isinstance(params, dict):
        raise sec.error("params", f"expected a table of keyword arguments, got {params!r}")
    try:
        obj = load_object(spec, base_dir)
    except ValueError as e:
        raise sec.error("object", str(e)) from None
    if params and not isinstance(obj, type):
        raise sec.error("params", f"{spec} is not a class: params are the keyword arguments of a class")
    if not (hasattr(obj, "command") or callable(obj)):
        raise sec.error("object", f"{spec} has no command(t, measurement, reference) and is not a function")
    if params:
        sec.out["params"] = copy.deepcopy(params)


def _sensors_section(doc: dict, source: str, robot: Robot, ts: float) -> dict | None:
    """[sensors]: encoders, velocity estimate, torque sensors (docs/sensors.md)."""
    if doc.get("sensors") is None:
        return None
    sec = _Section(source, "sensors", doc["sensors"], {
        "encoder_counts", "velocity", "velocity_fc", "torque_noise", "torque_bias", "torque_fc", "seed"})
    n = robot.dof
    counts = (sec.per_joint("encoder_counts", n, positive=True, unit="counts per revolution")
              if sec.has("encoder_counts") else None)
    if counts is not None and np.any(counts != np.round(counts)):
        raise sec.error("encoder_counts", f"expected whole numbers of counts, got {counts.tolist()}")
    kind = sec.choice("velocity", VELOCITY_ESTIMATES, default="exact")
    if kind in ("lowpass", "butterworth2"):
        fc = sec.number("velocity_fc", required=True, minimum=0.0, strict=True)
        if fc >= 0.5 / ts:
            raise sec.error("velocity_fc", f"{fc:g} Hz must be below the Nyquist frequency {0.5 / ts:g} Hz of timing.ts")
    elif sec.has("velocity_fc"):
        raise sec.error("velocity_fc", f"only with velocity = \"lowpass\" or \"butterworth2\" (velocity is {kind!r})")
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
    if (not isinstance(v, list) or len(v) != count
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in v)):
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
    from .loads import inertia_problem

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
        sec = _Section(source, f"external_wrench[{i}]", item,
                       {"link", "point", "force", "moment", "profile", "t_start", "t_end", "times", "scale"})
        link = sec.table.get("link", "tool")
        if link != "tool" and (isinstance(link, bool) or not isinstance(link, int) or not 1 <= link <= robot.dof):
            raise sec.error("link", f'expected "tool" or a link number 1..{robot.dof}, got {link!r}')
        sec.out["link"] = link
        _vector3(sec, "point")
        _vector3(sec, "force")
        _vector3(sec, "moment")
        profile = sec.choice("profile", WRENCH_PROFILES, default="constant")
        if profile in ("step", "ramp"):
            t0 = sec.number("t_start", required=True, minimum=0.0)
            if profile == "ramp":
                t1 = sec.number("t_end", required=True, minimum=0.0)
                if t1 <= t0:
                    raise sec.error("t_end", f"must be after t_start ({t0:g} s), got {t1:g} s")
        if profile == "table":
            times, scale = sec.table.get("times"), sec.table.get("scale")
            if not (isinstance(times, list) and isinstance(scale, list) and len(times) == len(scale) >= 1
                    and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                            for x in times + scale)):
                raise sec.error("times", "a table profile needs times (s) and scale, two lists of finite numbers "
                                         "of the same length")
            if any(b <= a for a, b in zip(times, times[1:])):
                raise sec.error("times", f"must increase strictly, got {times}")
            sec.out["times"], sec.out["scale"] = [float(x) for x in times], [float(x) for x in scale]
        for key in ("t_start", "t_end", "times", "scale"):
            if sec.has(key) and key not in sec.out:
                raise sec.error(key, f"not a field of the {profile!r} profile")
        out.append(sec.out)
    return out
