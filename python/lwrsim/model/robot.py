"""Robot files → checked robots.

A robot file is TOML: a name, gravity, optional base and tool transforms, and one
``[[joints]]`` table per joint with its MDH row, its standard parameters and
its limits (docs/robot-file.md). Everything is checked on load; a mistake is a
:class:`RobotFileError` naming the file, the joint and the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .. import _core
from .. import data as data_files
from ..errors import LwrsimError, UsageError
from ..limits import quote as _quote
from ..tomlread import read_toml
from . import geometry as _geometry

PARAMS_PER_JOINT: int = _core.PARAMS_PER_JOINT
"""Standard parameters per joint (docs/model.md §5), the core's count."""

PARAM_NAMES: tuple[str, ...] = tuple(_core.PARAM_NAMES)
"""The standard parameters of a joint, in regressor order (docs/model.md §5)."""

DEFAULT_ROBOT: str = _core.DEFAULTS["robot"]  # the core's (lwrsim_core::defaults)

Side = Literal["motor", "link"]
"""Where torques are taken: at the motor (drive inertia, motor friction included) or at the link."""

# Relative margin below which an inertia counts as on the boundary of physical
# consistency (MuJoCo, for one, refuses tensors that are exactly on it): the core's.
_CONSISTENCY_RTOL: float = _core.CONSISTENCY_RTOL


class RobotFileError(LwrsimError, ValueError):
    """A robot file (or robot description) that cannot be used, and why."""


# Physical bounds of a serial arm's description (SI), the core's (robot.rs `bounds`):
# beyond them the dynamics overflow or lose positive definiteness in floating point.
BOUNDS: dict[str, Any] = dict(_core.ROBOT_BOUNDS)


def builtin_robots() -> list[str]:
    """Names of the robot files shipped with the package."""
    return data_files.builtin("robots")


def _resolve(name_or_path: str | Path | None) -> Path:
    return data_files.resolve("robots", DEFAULT_ROBOT if name_or_path is None else name_or_path, RobotFileError)


# --- field checking -------------------------------------------------------------------


class _Ctx:
    """Where a value comes from, for error messages."""

    def __init__(self, source: str, joint: str | None = None):
        self.source = source
        self.joint = joint

    def at(self, joint: str) -> _Ctx:
        return _Ctx(self.source, joint)

    def error(self, field: str, message: str) -> RobotFileError:
        where = self.source + (f": {self.joint}" if self.joint else "")
        return RobotFileError(f"{where}: field '{field}': {message}")


def _number(ctx: _Ctx, field: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ctx.error(field, f"expected a number, got {type(value).__name__} {_quote(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise ctx.error(field, f"expected a finite number, got {_quote(value)}")
    return x


def _vector(ctx: _Ctx, field: str, value: Any, n: int) -> np.ndarray:
    if not isinstance(value, list) or len(value) != n:
        raise ctx.error(field, f"expected a list of {n} numbers, got {_quote(value)}")
    return np.array([_number(ctx, f"{field}[{i}]", v) for i, v in enumerate(value)])


def _table(ctx: _Ctx, field: str, value: Any) -> dict:
    if not isinstance(value, dict):
        raise ctx.error(field, f"expected a table, got {type(value).__name__}")
    return value


def _no_unknown(ctx: _Ctx, prefix: str, table: dict, known: set[str]) -> None:
    for key in table:
        if key not in known:
            raise ctx.error(f"{prefix}{key}", f"unknown field (expected one of: {', '.join(sorted(known))})")


def _angle(ctx: _Ctx, prefix: str, table: dict, key: str, required: bool = True, default: float = 0.0):
    """An angle given as `key` (rad) or `key_deg` (degrees), not both."""
    has_rad, has_deg = key in table, f"{key}_deg" in table
    if has_rad and has_deg:
        raise ctx.error(f"{prefix}{key}", f"give either {key} (rad) or {key}_deg, not both")
    if has_deg:
        return math.radians(_number(ctx, f"{prefix}{key}_deg", table[f"{key}_deg"]))
    if has_rad:
        return _number(ctx, f"{prefix}{key}", table[key])
    if required:
        raise ctx.error(f"{prefix}{key}", f"missing (give {key} in rad or {key}_deg in degrees)")
    return default


def _check_bounds(ctx: _Ctx, p: dict[str, float]) -> None:
    """A joint's standard parameters within BOUNDS, naming the first one outside."""
    lo, hi = BOUNDS["mass"]
    if not lo <= p["M"] <= hi:
        raise ctx.error("parameters.M", f"mass {p['M']:g} kg is outside [{lo:g}, {hi:g}] kg")
    com = math.hypot(p["MX"], p["MY"], p["MZ"]) / p["M"]  # hypot: no overflow of the squares
    if com > BOUNDS["length"]:
        raise ctx.error(
            "parameters.MX",
            f"the centre of mass (MX, MY, MZ)/M is {com:g} m from the joint, beyond {BOUNDS['length']:g} m",
        )
    for key, bound, unit in (
        ("Ia", "inertia", "kg*m^2"),
        ("XX", "inertia", "kg*m^2"),
        ("XY", "inertia", "kg*m^2"),
        ("XZ", "inertia", "kg*m^2"),
        ("YY", "inertia", "kg*m^2"),
        ("YZ", "inertia", "kg*m^2"),
        ("ZZ", "inertia", "kg*m^2"),
        ("Fvm", "friction", ""),
        ("Fcm", "friction", ""),
        ("offm", "friction", ""),
        ("Fvl", "friction", ""),
        ("Fcl", "friction", ""),
        ("offl", "friction", ""),
    ):
        if abs(p[key]) > BOUNDS[bound]:
            raise ctx.error(f"parameters.{key}", f"|{key}| = {p[key]:g} is beyond {BOUNDS[bound]:g} {unit}".rstrip())


def _transform(ctx: _Ctx, field: str, value: Any) -> np.ndarray:
    table = _table(ctx, field, value)
    _no_unknown(ctx, f"{field}.", table, {"translation", "bryant", "bryant_deg"})
    p = _vector(ctx, f"{field}.translation", table.get("translation", [0.0, 0.0, 0.0]), 3)
    if "bryant" in table and "bryant_deg" in table:
        raise ctx.error(f"{field}.bryant", "give either bryant (rad) or bryant_deg, not both")
    if "bryant_deg" in table:
        th = np.radians(_vector(ctx, f"{field}.bryant_deg", table["bryant_deg"], 3))
    else:
        th = _vector(ctx, f"{field}.bryant", table.get("bryant", [0.0, 0.0, 0.0]), 3)
    t = np.eye(4)
    t[:3, :3] = _core.bryant_to_rotation(th)
    t[:3, 3] = p
    return t


@dataclass(frozen=True)
class InertiaCheck:
    """Physical consistency of one link's inertial parameters (docs/model.md §5)."""

    mass: float
    com: np.ndarray  # centre of mass in frame j (m)
    inertia_com: np.ndarray  # inertia about the centre of mass, frame j
    eigenvalues: np.ndarray  # principal moments about the centre of mass, ascending
    triangle_margin: float  # min over k of (sum of the other two) - I_k, relative to trace

    rule: str | None = None  # the core's verdict (lwrsim_core LinkParameters::inertial_problem)

    @property
    def consistent(self) -> bool:
        return self.rule is None

    def problem(self) -> str | None:
        """Why the link is not a rigid body, or None: the core's one rule and tolerance."""
        return self.rule


def inertia_check(chi_j: np.ndarray) -> InertiaCheck:
    """Consistency of one joint's standard parameters (PARAMS_PER_JOINT of them)."""
    m = float(chi_j[PARAM_NAMES.index("M")])
    rule = _core.inertial_problem(np.asarray(chi_j, dtype=float))
    if m <= 0:
        nan = np.full(3, np.nan)
        return InertiaCheck(m, nan, np.full((3, 3), np.nan), nan, -np.inf, rule)
    # What `lwrsim robot` shows of the link; the verdict is the core's.
    c, i_c = _core.inertia_at_com(chi_j)
    ev = np.linalg.eigvalsh(i_c)
    trace = max(ev.sum(), np.finfo(float).tiny)
    margin = min(ev.sum() - 2 * ev[k] for k in range(3)) / trace
    return InertiaCheck(m, c, i_c, ev, float(margin), rule)


@dataclass(frozen=True)
class RobotInfo:
    """What a robot's file says beyond the model the core holds (the core is the
    truth for the name, joints, geometry, parameters, limits, gravity, base and
    tool): where it came from and how it looks."""

    description: str = ""
    source: str = "<robot>"
    visual: tuple[dict | None, ...] = ()
    """Per link: the robot file's display mesh (file, scale, pos, rotation, rgba) or None."""
    urdf: dict | None = None
    """Read from a URDF: the chain's base and tip links and each link's body (0: the world)."""
    urdf_visuals: tuple[dict, ...] = field(default=())
    """Read from a URDF: each <visual>, placed in the MDH frame of the body it moves with."""


@dataclass(frozen=True)
class _Model:
    """The arguments of the core model's constructor, checked."""

    name: str
    joint_names: list[str]
    mdh: np.ndarray
    parameters: np.ndarray
    limits: np.ndarray
    gravity: np.ndarray
    base: np.ndarray
    tool: np.ndarray


def _parse(doc: dict, source: str, check_consistency: bool = True) -> tuple[_Model, RobotInfo]:
    """Checks a parsed robot document; returns the model (SI, rad) and what the
    file says beside it."""
    ctx = _Ctx(source)
    _no_unknown(ctx, "", doc, {"name", "description", "gravity", "base", "tool", "joints"})
    if "name" not in doc:
        raise ctx.error("name", "missing (the robot's name)")
    if not isinstance(doc["name"], str) or not doc["name"]:
        raise ctx.error("name", f"expected a non-empty string, got {doc['name']!r}")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise ctx.error("description", "expected a string")
    if "gravity" not in doc:
        raise ctx.error("gravity", "missing (gravity vector in the world frame, m/s^2, e.g. [0, 0, -9.81])")
    gravity = _vector(ctx, "gravity", doc["gravity"], 3)
    if np.linalg.norm(gravity) > BOUNDS["gravity"]:
        raise ctx.error("gravity", f"|g| = {np.linalg.norm(gravity):g} m/s^2 is beyond {BOUNDS['gravity']:g} m/s^2")
    base = _transform(ctx, "base", doc.get("base", {}))
    tool = _transform(ctx, "tool", doc.get("tool", {}))
    for label, t in (("base", base), ("tool", tool)):
        if np.abs(t[:3, 3]).max() > BOUNDS["length"]:
            raise ctx.error(f"{label}.translation", f"beyond {BOUNDS['length']:g} m (a length of an arm)")
    joints_doc = doc.get("joints")
    if not isinstance(joints_doc, list) or not joints_doc:
        raise ctx.error("joints", "missing or empty: one [[joints]] table per joint is needed")

    names: list[str] = []
    mdh: list[list[float]] = []
    params: list[float] = []
    limits: list[list[float]] = []
    visuals: list[dict | None] = []
    for j, jd in enumerate(joints_doc):
        label = f"joint {j + 1}"
        jctx = ctx.at(label)
        jd = _table(jctx, "joints", jd)
        _no_unknown(jctx, "", jd, {"name", "mdh", "parameters", "limits", "visual"})
        name = jd.get("name", f"q{j + 1}")
        if not isinstance(name, str) or not name:
            raise jctx.error("name", f"expected a non-empty string, got {_quote(name)}")
        jctx = ctx.at(f"{label} ({name})")
        for section in ("mdh", "parameters", "limits"):
            if section not in jd:
                raise jctx.error(section, "missing table")

        m = _table(jctx, "mdh", jd["mdh"])
        _no_unknown(jctx, "mdh.", m, {"sigma", "alpha", "alpha_deg", "d", "theta_offset", "theta_offset_deg", "r"})
        if "sigma" not in m:
            raise jctx.error("mdh.sigma", "missing (0 revolute, 1 prismatic)")
        sigma = m["sigma"]
        if isinstance(sigma, bool) or sigma not in (0, 1):
            raise jctx.error("mdh.sigma", f"expected 0 (revolute) or 1 (prismatic), got {_quote(sigma)}")
        alpha = _angle(jctx, "mdh.", m, "alpha")
        for key in ("d", "r"):
            if key not in m:
                raise jctx.error(f"mdh.{key}", "missing (m)")
        d = _number(jctx, "mdh.d", m["d"])
        r = _number(jctx, "mdh.r", m["r"])
        for key, v in (("d", d), ("r", r)):
            if abs(v) > BOUNDS["length"]:
                raise jctx.error(
                    f"mdh.{key}", f"|{key}| = {v:g} m is beyond {BOUNDS['length']:g} m (a length of an arm)"
                )
        theta = _angle(jctx, "mdh.", m, "theta_offset", required=False)
        mdh.append([float(sigma), alpha, d, theta, r])

        pt = _table(jctx, "parameters", jd["parameters"])
        _no_unknown(jctx, "parameters.", pt, set(PARAM_NAMES))
        chi = []
        for key in PARAM_NAMES:
            if key not in pt:
                raise jctx.error(f"parameters.{key}", "missing")
            chi.append(_number(jctx, f"parameters.{key}", pt[key]))
        for key in ("Ia", "Fvm", "Fcm", "Fvl", "Fcl"):
            if chi[PARAM_NAMES.index(key)] < 0:
                raise jctx.error(f"parameters.{key}", f"must be >= 0, got {chi[PARAM_NAMES.index(key)]}")
        if chi[PARAM_NAMES.index("M")] <= 0:
            raise jctx.error("parameters.M", f"mass must be > 0, got {chi[PARAM_NAMES.index('M')]}")
        _check_bounds(jctx, dict(zip(PARAM_NAMES, chi)))
        if check_consistency:
            problem = inertia_check(np.array(chi)).problem()
            if problem:
                raise jctx.error("parameters", f"physically inconsistent link: {problem}")
        params.extend(chi)

        lt = _table(jctx, "limits", jd["limits"])
        revolute = sigma == 0
        known = {"q_min", "q_max", "qd_max", "qdd_max", "tau_max"}
        if revolute:
            known |= {"q_min_deg", "q_max_deg", "qd_max_deg_s", "qdd_max_deg_s2"}
        _no_unknown(jctx, "limits.", lt, known)

        def limit(key: str, deg_key: str | None, required: bool = True, lt=lt, jctx=jctx) -> float:
            if deg_key and key in lt and deg_key in lt:
                raise jctx.error(f"limits.{key}", f"give either {key} or {deg_key}, not both")
            if deg_key and deg_key in lt:
                return math.radians(_number(jctx, f"limits.{deg_key}", lt[deg_key]))
            if key in lt:
                return _number(jctx, f"limits.{key}", lt[key])
            if required:
                hint = f" (or {deg_key})" if deg_key else ""
                raise jctx.error(f"limits.{key}", f"missing{hint}")
            return math.inf

        q_min = limit("q_min", "q_min_deg" if revolute else None)
        q_max = limit("q_max", "q_max_deg" if revolute else None)

        def given(key: str, lt=lt, revolute=revolute) -> tuple[str, Any]:
            """The limit's field and value as the file wrote them (degrees if so)."""
            deg = {"q_min": "q_min_deg", "q_max": "q_max_deg", "qd_max": "qd_max_deg_s", "qdd_max": "qdd_max_deg_s2"}
            k = deg.get(key, key) if revolute and deg.get(key, key) in lt else key
            return k, lt.get(k)

        if not q_min < q_max:
            raise jctx.error(
                f"limits.{given('q_min')[0]}",
                "position limits inverted or empty: {} = {} >= {} = {}".format(*given("q_min"), *given("q_max")),
            )
        qd_max = limit("qd_max", "qd_max_deg_s" if revolute else None)
        qdd_max = limit("qdd_max", "qdd_max_deg_s2" if revolute else None, required=False)
        tau_max = limit("tau_max", None)
        for key, val in (("qd_max", qd_max), ("qdd_max", qdd_max), ("tau_max", tau_max)):
            if val <= 0:
                field, value = given(key)
                raise jctx.error(f"limits.{field}", f"must be > 0, got {value}")
        limits.append([q_min, q_max, qd_max, qdd_max, tau_max])
        names.append(name)
        if "visual" in jd:  # optional display mesh (lwrsim.viz.model)
            from ..viz.model import parse_visual

            visuals.append(parse_visual(jctx, _table(jctx, "visual", jd["visual"]), Path(source).parent))
        else:
            visuals.append(None)

    if len(set(names)) != len(names):
        raise ctx.error("joints", f"joint names must be unique, got {names}")
    model = _Model(doc["name"], names, np.array(mdh), np.array(params), np.array(limits), gravity, base, tool)
    return model, RobotInfo(description=description, source=source, visual=tuple(visuals))


@dataclass(frozen=True)
class BaseParameters:
    """Identifiable combinations of the standard parameters (Gautier 1990).

    ``chi_base = K @ chi`` and ``W[:, columns] @ chi_base == W @ chi`` for every
    state; ``names`` labels each base parameter by its base column, with the
    columns regrouped into it.
    """

    columns: np.ndarray  # indices of the base columns in the standard parameter vector
    K: np.ndarray  # (b, PARAMS_PER_JOINT n) regrouping matrix
    names: list[str]
    regrouping: list[str]  # e.g. "ZZ2 + 1 YY3 + 0.16 M3" (readable form of K's rows)

    def __len__(self) -> int:
        return len(self.columns)


class Robot(_core.Robot):
    """A checked robot model: dynamics and geometry (docs/model.md §2–§9, §13).

    ``Robot.load()`` gives the default KUKA LWR 4; ``Robot.load("kuka_lwr4_cad")``
    a built-in by name; ``Robot.load("my_arm.toml")`` a file. All methods take and
    return numpy arrays (SI units, rad). The compiled core model is the truth for
    name, joint_names, mdh, limits, gravity_vector, base, tool and parameters();
    ``info`` holds what the file says beside it.
    """

    info: RobotInfo

    @classmethod
    def load(cls, name_or_path: str | Path | None = None, check_consistency: bool = True) -> Robot:
        if name_or_path is not None and Path(name_or_path).suffix.lower() == ".urdf":
            return cls.from_urdf(name_or_path, check_consistency=check_consistency)
        path = _resolve(name_or_path)
        doc = read_toml(path, RobotFileError)
        return cls.from_dict(doc, source=str(path), check_consistency=check_consistency)

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        base: str | None = None,
        tip: str | None = None,
        gravity=None,
        check_consistency: bool = True,
    ) -> Robot:
        """The serial chain from link `base` to link `tip` of a URDF file (docs/urdf.md)."""
        from .urdf import load_urdf

        robot = load_urdf(path, base=base, tip=tip, gravity=gravity, check_consistency=check_consistency)
        if type(robot) is cls:
            return robot
        model = _Model(
            robot.name,
            robot.joint_names,
            robot.mdh,
            robot.parameters(),
            robot.limits,
            robot.gravity_vector,
            robot.base,
            robot.tool,
        )
        return cls._build(model, robot.info)

    def save_urdf(self, path: str | Path, force: bool = False) -> Path:
        """Writes this robot as a URDF file that reads back exactly (docs/urdf.md);
        an existing file is replaced only with force=True."""
        from .urdf import write_urdf

        return write_urdf(self, path, force)

    def to_urdf(self, path: str | Path, force: bool = False) -> Path:
        """The old name of `save_urdf` (a `to_*` gives text; a `save*` writes a file)."""
        import warnings

        warnings.warn(
            "Robot.to_urdf is deprecated and goes in the next release: use Robot.save_urdf",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.save_urdf(path, force)

    @classmethod
    def from_dict(cls, doc: dict, source: str = "<robot>", check_consistency: bool = True) -> Robot:
        """A robot from a parsed robot document (the TOML structure as dicts and lists)."""
        return cls._build(*_parse(doc, source, check_consistency))

    def __init__(self, *args, **kwargs):
        # Robot(...) would build the core model without its checked description.
        raise TypeError("build a Robot with Robot.load(name or path) or Robot.from_dict(document)")

    @classmethod
    def _build(cls, model: _Model, info: RobotInfo) -> Robot:
        obj = cls.__new__(
            cls,
            model.name,
            model.joint_names,
            model.mdh,
            model.parameters,
            model.limits,
            model.gravity,
            model.base,
            model.tool,
        )
        obj.info = info
        return obj

    # --- description (name, joint_names, mdh, limits, gravity_vector, base, tool: the core's) ---
    @property
    def description(self) -> str:
        return self.info.description

    @property
    def source(self) -> str:
        """The file (or origin) this robot was read from."""
        return self.info.source

    @property
    def visual_meshes(self) -> list[dict | None]:
        """Per link: the robot file's display mesh (file, scale, pos, rotation, rgba) or None."""
        return list(self.info.visual or [None] * self.dof)

    @property
    def revolute(self) -> np.ndarray:
        return self.mdh[:, 0] == 0

    @property
    def q_min(self) -> np.ndarray:
        return self.limits[:, 0]

    @property
    def q_max(self) -> np.ndarray:
        return self.limits[:, 1]

    @property
    def qd_max(self) -> np.ndarray:
        return self.limits[:, 2]

    @property
    def qdd_max(self) -> np.ndarray:
        """Acceleration limits; inf where the robot file gives none."""
        return self.limits[:, 3]

    @property
    def tau_max(self) -> np.ndarray:
        return self.limits[:, 4]

    def parameter_names(self) -> list[str]:
        """Names of the standard parameters, joint after joint, e.g. 'ZZ3' (the order of docs/model.md §5)."""
        return [f"{p}{j + 1}" for j in range(self.dof) for p in PARAM_NAMES]

    def link_parameters(self, j: int) -> dict[str, float]:
        """The standard parameters of joint j (0-based) by name."""
        if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or not 0 <= j < self.dof:
            raise IndexError(f"joint index {j!r}: expected 0 to {self.dof - 1} (0-based)")
        chi = self.parameters()[PARAMS_PER_JOINT * j : PARAMS_PER_JOINT * (j + 1)]
        return dict(zip(PARAM_NAMES, chi.tolist()))

    def consistency(self) -> list[InertiaCheck]:
        """Physical consistency of each link's inertial parameters."""
        return self.consistency_of(self.parameters())

    def with_parameters(self, chi, check_consistency: bool = True) -> Robot:
        """The same robot with other standard parameters (PARAMS_PER_JOINT per joint, in the
        order of docs/model.md §5); the core checks their count and finiteness."""
        new = super().with_parameters(np.asarray(chi, dtype=float))
        new.info = self.info
        if check_consistency:
            for j, c in enumerate(new.consistency()):
                problem = c.problem()
                if problem:
                    raise UsageError(f"joint {j + 1} ({self.joint_names[j]}): physically inconsistent link: {problem}")
        return new

    def consistency_of(self, chi) -> list[InertiaCheck]:
        chi = np.asarray(chi, dtype=float)
        return [inertia_check(chi[PARAMS_PER_JOINT * j : PARAMS_PER_JOINT * (j + 1)]) for j in range(self.dof)]

    def without_friction(self) -> Robot:
        """The same robot with every viscous and Coulomb friction coefficient set to 0."""
        chi = self.parameters().reshape(self.dof, PARAMS_PER_JOINT).copy()
        chi[:, [PARAM_NAMES.index(k) for k in ("Fvm", "Fcm", "Fvl", "Fcl")]] = 0.0
        return self.with_parameters(chi.ravel(), check_consistency=False)

    def scaled(self, factor: float, check_consistency: bool = True) -> Robot:
        """The same robot with every standard parameter multiplied by `factor`
        (a simple model-error study)."""
        return self.with_parameters(self.parameters() * float(factor), check_consistency)

    # --- geometry helpers ----------------------------------------------------------
    def random_configurations(self, count: int, rng: np.random.Generator | None = None) -> np.ndarray:
        """`count` configurations drawn uniformly within the position limits."""
        rng = rng or np.random.default_rng()
        lo = np.where(np.isfinite(self.q_min), self.q_min, -np.pi)
        hi = np.where(np.isfinite(self.q_max), self.q_max, np.pi)
        return rng.uniform(lo, hi, size=(count, self.dof))

    def igm(self, target, q_seed=None, **options):
        """Inverse geometric model: (q, IgmReport); see `lwrsim.model.geometry.igm`
        (no seed: `lwrsim.model.geometry.default_seed`, as `lwrsim igm` starts)."""
        return _geometry.igm(self, target, q_seed, **options)

    # --- base parameters ----------------------------------------------------------
    def base_parameters(
        self, side: Side = "motor", samples: int | None = None, seed: int = 0, rtol: float = 1e-10
    ) -> BaseParameters:
        """Base parameters by QR with column pivoting of the regressor stacked over
        random states (Gautier 1990).

        rtol: a column is independent when its |R_kk| exceeds rtol · |R_00|.
        """
        from scipy.linalg import qr

        n = self.dof
        p = PARAMS_PER_JOINT * n
        samples = samples or max(20 * p // n, 100)
        if samples * n < 2 * p:
            # Fewer equations than twice the unknowns: the rank found is that of too few rows.
            raise UsageError(
                f"samples: {samples} random states give {samples * n} equations for {p} parameters; "
                f"use at least {-(-2 * p // n)}"
            )
        rng = np.random.default_rng(seed)
        q = self.random_configurations(samples, rng)
        qd = rng.normal(0.0, 1.0, size=(samples, n))
        qdd = rng.normal(0.0, 3.0, size=(samples, n))
        w = self.regressor_batch(q, qd, qdd, side=side).reshape(samples * n, p)
        # Columns scaled to unit norm so the rank decision does not depend on units.
        norms = np.linalg.norm(w, axis=0)
        # A column zero to rounding (e.g. a first moment that only gravity along an
        # axis it is parallel to would excite) must stay zero: scaled to unit norm it
        # would pass for an independent column.
        nonzero = norms > 1e-9 * norms.max()
        ws = np.where(nonzero, w / np.where(nonzero, norms, 1.0), 0.0)
        _, r, perm = qr(ws, mode="economic", pivoting=True)
        diag = np.abs(np.diag(r))
        rank = int(np.sum(diag > rtol * diag[0]))
        base = perm[:rank]
        rest = perm[rank:]
        # W_rest = W_base · beta, solved in the scaled space then unscaled.
        beta_s = np.linalg.solve(r[:rank, :rank], r[:rank, rank:])
        beta = beta_s * norms[rest][None, :] / norms[base][:, None]
        beta[np.abs(beta) < 1e-10] = 0.0
        order = np.argsort(base)
        base, beta = base[order], beta[order]
        k = np.zeros((rank, p))
        k[np.arange(rank), base] = 1.0
        k[:, rest] = beta
        names_all = self.parameter_names()
        names, regroup = [], []
        for i, col in enumerate(base):
            others = [(names_all[c], k[i, c]) for c in rest if k[i, c] != 0.0]
            names.append(names_all[col] + ("R" if others else ""))
            regroup.append(
                " ".join([names_all[col]] + [f"{'+' if v > 0 else '-'} {abs(v):.6g} {nm}" for nm, v in others])
            )
        return BaseParameters(columns=base, K=k, names=names, regrouping=regroup)

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, {self.dof} joints, from {self.source})"
