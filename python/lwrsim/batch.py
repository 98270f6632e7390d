"""Studies: one scenario run many times over its variations, on every core.

    study = lwrsim.batch("joint", lwrsim.grid(controller__omega=[20, 40, 60]))
    study.table                      # one row per run: the values, the figures, status, message
    study.result(0)                  # a run's full Result (keep="log" or "log:every=10")

Every variation is resolved and checked in Python first (the scenario checked,
the reference, the controller and the plant built once per distinct setting);
then one call into the core runs them all on a rayon pool with the GIL
released, no Python per run. A run that diverges or is refused is a row with
its status and message; the others go on.

Variation keys are the scenario's settings (``controller.omega``, or
``controller__omega`` as a keyword) plus the robot parameters of the
controller's model (``model.M3``, ``model.ZZ2``: the standard parameters by
name, SI) and of the analytic plant's robot (``plant_robot.M7``), and one
factor per link on a link's ten inertial parameters (``model.inertia_scale3``,
``plant_robot.inertia_scale7``: mass, first moments and inertia scaled together,
which keeps a link physically consistent).
"""

from __future__ import annotations

import itertools
import math
import os
import re
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from .errors import LwrsimError, UsageError
from .robot import PARAM_NAMES, PARAMS_PER_JOINT, Robot
from .scenario import Scenario, ScenarioError

# The most runs one study may hold (a grid of 10^9 is refused before anything runs).
MAX_RUNS = 1_000_000
# Runs per Ray task: large enough that a task's overhead is small next to its runs.
RAY_CHUNK = 64
FIGURES = tuple(_core.BATCH_FIGURES)  # the core's per-joint figures of a run
STATUSES = ("ok", "failed", "refused", "not run")
INERTIAL = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
# Prefixes of the robot-parameter keys: whose robot they change.
PARAM_PREFIXES = {"model": "the controller's model", "plant_robot": "the plant's robot"}
# Messages of the scenario check that mean a key or a value's type is wrong
# (refuse the study) rather than a run that cannot go (a refused row).
_KEY_ERRORS = ("unknown field", "unknown section", "expected section.field", "is not a table",
               "expected a finite number", "expected a string", "expected true or false",
               "expected an integer", "expected one of", "expected a list", "expected a number or a list",
               "expected a table")


class BatchError(LwrsimError, ValueError):
    """A study refused before any run: names the variation, the key and the limit."""


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C during a study: `batch` holds the rows finished before it."""

    def __init__(self, batch: Batch):
        super().__init__("study interrupted: the finished runs are in .batch")
        self.batch = batch


# --- building variations ------------------------------------------------------------


def _key(k: str) -> str:
    return k.replace("__", ".")


def grid(**axes: Sequence[Any]) -> list[dict[str, Any]]:
    """Every combination of the given values, e.g.
    ``grid(controller__omega=[20, 40], timing__delay_samples=[0, 1, 2])`` (6 runs)."""
    if not axes:
        raise BatchError("grid: give at least one setting and its values")
    sizes = {}
    for k, values in axes.items():
        if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
            raise BatchError(f"grid: '{_key(k)}': expected a list of values, got {values!r}")
        if len(values) == 0:
            raise BatchError(f"grid: '{_key(k)}': no values")
        sizes[_key(k)] = len(values)
    total = math.prod(sizes.values())
    if total > MAX_RUNS:
        raise BatchError(f"grid: {' x '.join(f'{k} ({s})' for k, s in sizes.items())} = {total} runs, "
                         f"more than the limit of {MAX_RUNS} runs per study")
    keys = list(sizes)
    return [dict(zip(keys, combo)) for combo in itertools.product(*[list(_plain(v) for v in axes[k]) for k in axes])]


def _plain(v: Any) -> Any:
    """numpy scalars and arrays as Python values (TOML, CSV and the checks want them)."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


@dataclass(frozen=True)
class Distribution:
    """What monte_carlo draws for a key; made by uniform, normal, choice,
    link_scale or identified."""

    kind: str
    args: tuple

    def columns(self, key: str, scenario: Scenario | None) -> list[str]:
        if self.kind == "link_scale":
            prefix, n = key.split(".")[0], self.args[2]
            return [f"{prefix}.inertia_scale{j + 1}" for j in range(n)]
        if self.kind == "identified":
            return [f"{key}.{name}" for name in self.args[0]]
        return [key]

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, columns) values."""
        k, a = self.kind, self.args
        if k == "uniform":
            return rng.uniform(a[0], a[1], size=(n, 1))
        if k == "normal":
            return rng.normal(a[0], a[1], size=(n, 1))
        if k == "choice":
            idx = rng.integers(0, len(a[0]), size=n)
            return np.array(a[0], dtype=object)[idx].reshape(n, 1)
        if k == "link_scale":
            return rng.uniform(a[0], a[1], size=(n, a[2]))
        # identified: nominal + N(0, σ) on each base parameter's own column
        names, nominal, std = a
        return nominal[None, :] + rng.standard_normal((n, len(names))) * std[None, :]


def uniform(low: float, high: float) -> Distribution:
    if not (math.isfinite(low) and math.isfinite(high) and low <= high):
        raise BatchError(f"uniform: expected finite low <= high, got {low}, {high}")
    return Distribution("uniform", (float(low), float(high)))


def normal(mean: float, std: float) -> Distribution:
    if not (math.isfinite(mean) and math.isfinite(std) and std >= 0):
        raise BatchError(f"normal: expected a finite mean and std >= 0, got {mean}, {std}")
    return Distribution("normal", (float(mean), float(std)))


def choice(values: Sequence[Any]) -> Distribution:
    if len(values) == 0:
        raise BatchError("choice: no values")
    return Distribution("choice", (tuple(_plain(v) for v in values),))


def link_scale(low: float, high: float, dof: int = 7) -> Distribution:
    """One factor per link, uniform in [low, high], on its ten inertial parameters
    (under the key "model" or "plant_robot"): e.g. link_scale(0.9, 1.1) is a ±10 %
    mass and inertia error."""
    if not (0 < low <= high and math.isfinite(high)):
        raise BatchError(f"link_scale: expected 0 < low <= high, got {low}, {high}")
    return Distribution("link_scale", (float(low), float(high), int(dof)))


def identified(identification, robot: Robot | None = None, scale: float = 1.0) -> Distribution:
    """The identification's uncertainty (under the key "model" or "plant_robot"):
    each base parameter drawn from N(its value in `robot`, (scale·σ)²), σ the
    identification's standard deviation, put on the base parameter's own column
    (the standard parameter it is named after), so the base combination moves by
    exactly the draw. `robot`: the nominal robot (default the built-in LWR 4)."""
    robot = robot or Robot.load()
    names_all = robot.parameter_names()
    chi = robot.parameters()
    cols, std = [], []
    for name, s in zip(identification.names, identification.std):
        col = name[:-1] if name.endswith("R") and name[:-1] in names_all else name
        if col not in names_all:
            raise BatchError(f"identified: base parameter {name!r} has no column in {robot.name}")
        cols.append(col)
        std.append(float(s) * scale)
    nominal = np.array([chi[names_all.index(c)] for c in cols])
    return Distribution("identified", (tuple(cols), nominal, np.array(std)))


def monte_carlo(n: int, seed: int, parameters: dict[str, Distribution]) -> list[dict[str, Any]]:
    """n variations drawn from `parameters` ({key: distribution}) with numpy's
    PCG64 generator seeded by `seed`: the same seed gives the same draws, bit for bit.

    ``monte_carlo(200, 1, {"model": link_scale(0.9, 1.1), "controller.omega": uniform(30, 80)})``
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise BatchError(f"monte_carlo: n: expected an integer >= 1, got {n!r}")
    if n > MAX_RUNS:
        raise BatchError(f"monte_carlo: n = {n} runs is more than the limit of {MAX_RUNS} runs per study")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise BatchError(f"monte_carlo: seed: expected an integer, got {seed!r}")
    rng = np.random.default_rng(int(seed))
    cols: dict[str, np.ndarray] = {}
    for key, dist in parameters.items():
        key = _key(key)
        if not isinstance(dist, Distribution):
            raise BatchError(f"monte_carlo: '{key}': expected a distribution (uniform, normal, choice, "
                             f"link_scale, identified), got {dist!r}")
        if dist.kind in ("link_scale", "identified") and key not in PARAM_PREFIXES:
            raise BatchError(f"monte_carlo: '{key}': {dist.kind} draws a robot's parameters: use the key "
                             f"{' or '.join(repr(p) for p in PARAM_PREFIXES)}")
        names = dist.columns(key, None)
        if dist.kind == "identified":
            names = [f"{key}.{c}" for c in dist.args[0]]
        values = dist.draw(rng, int(n))
        for j, name in enumerate(names):
            cols[name] = values[:, j]
    return [{k: _plain(v[i]) for k, v in cols.items()} for i in range(int(n))]


# --- checking and resolving -----------------------------------------------------------


def _parse_keep(keep: str) -> int:
    """Rows of the log kept per run: 0 (summary), 1 (log), k (log:every=k)."""
    if keep == "summary":
        return 0
    if keep == "log":
        return 1
    m = re.fullmatch(r"log:every=(\d+)", keep) if isinstance(keep, str) else None
    if not m or int(m.group(1)) < 1:
        raise BatchError(f"keep: expected 'summary', 'log' or 'log:every=K' (K >= 1), got {keep!r}")
    return int(m.group(1))


def _memory_limit() -> int:
    """Bytes of logs a study may keep: half the memory available now."""
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2)
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 4 << 30


_PARAM_KEY = re.compile(r"^(model|plant_robot)\.(?:(inertia_scale)(\d+)|([A-Za-z]+)(\d+))$")


@dataclass
class _Prepared:
    """One distinct setting's scenario and core objects, shared by its runs."""

    scenario: Scenario
    robot: Robot
    reference: Any
    controller: Any
    plant: Any  # AnalyticPlant, or the MujocoPlant options
    ts: float
    duration: float
    delay: int
    model_chi: np.ndarray | None
    plant_chi: np.ndarray
    extra: dict


class _Keys:
    """Classifies variation keys once per study (a study repeats a few keys
    thousands of times): a scenario setting, or a robot-parameter edit as
    (prefix, joint index, parameter index or None for an inertia scale)."""

    def __init__(self, n: int):
        self.n = n
        self.known: dict[str, tuple] = {}

    def classify(self, i: int, k: Any) -> tuple:
        got = self.known.get(k)
        if got is not None:
            return got
        if not isinstance(k, str):
            raise BatchError(f"variation {i}: key {k!r}: expected a string")
        key = _key(k)
        prefix = key.split(".")[0]
        if prefix in PARAM_PREFIXES:
            m = _PARAM_KEY.match(key)
            if not m:
                raise BatchError(f"variation {i}: key '{key}': unknown key (expected {prefix}.<parameter><joint>, "
                                 f"e.g. {prefix}.M3, or {prefix}.inertia_scale3)")
            j = int(m.group(3) or m.group(5))
            pname = m.group(4)
            if not 1 <= j <= self.n:
                raise BatchError(f"variation {i}: key '{key}': joint {j} is not one of 1..{self.n}")
            if pname is not None and pname not in PARAM_NAMES:
                raise BatchError(f"variation {i}: key '{key}': unknown parameter {pname!r} (one of {', '.join(PARAM_NAMES)})")
            got = ("param", key, prefix, j - 1, None if pname is None else PARAM_NAMES.index(pname))
        else:
            if "." not in key:
                raise BatchError(f"variation {i}: key '{key}': expected section.field (e.g. controller.omega), "
                                 f"{' or '.join(PARAM_PREFIXES)}.<parameter><joint>")
            got = ("setting", key)
        self.known[k] = got
        return got

    def split(self, i: int, variation: dict) -> tuple[dict, dict]:
        """A variation's scenario settings and robot-parameter edits (checked)."""
        if not isinstance(variation, dict):
            raise BatchError(f"variation {i}: expected a dict of settings, got {type(variation).__name__}")
        settings, params = {}, {}
        for k, v in variation.items():
            c = self.classify(i, k)
            if c[0] == "setting":
                settings[c[1]] = _plain(v)
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
                raise BatchError(f"variation {i}: key '{c[1]}': expected a finite number, got {v!r}")
            params[c] = float(v)
        return settings, params


_INERTIAL_IDX = [PARAM_NAMES.index(p) for p in INERTIAL]


def _apply_params(chi: np.ndarray, edits: list[dict], prefix: str) -> list[np.ndarray | None]:
    """chi with each run's edits of `prefix` applied (scales first, then
    absolute values), vectorised over the runs that edit the same keys."""
    out: list[np.ndarray | None] = [None] * len(edits)
    groups: dict[tuple, list[int]] = {}
    for r, e in enumerate(edits):
        keys = tuple(c for c in e if c[2] == prefix)
        if keys:
            groups.setdefault(keys, []).append(r)
    n = len(chi) // PARAMS_PER_JOINT
    for keys, rows in groups.items():
        m = np.tile(chi.reshape(n, PARAMS_PER_JOINT), (len(rows), 1, 1))
        vals = np.array([[edits[r][c] for c in keys] for r in rows])
        for k, c in enumerate(keys):
            if c[4] is None:
                m[:, c[3], _INERTIAL_IDX] *= vals[:, k, None]
        for k, c in enumerate(keys):
            if c[4] is not None:
                m[:, c[3], c[4]] = vals[:, k]
        m = m.reshape(len(rows), PARAMS_PER_JOINT * n)
        for k, r in enumerate(rows):
            out[r] = m[k]
    return out


def _prepare(sc: Scenario) -> _Prepared:
    from .run import build_controller, build_plant, build_reference, check_joint_rates, reference_summary

    robot = sc.robot()
    reference = build_reference(sc, robot)
    if sc["reference"]["type"] == "cartesian":
        check_joint_rates(robot, reference, sc["timing"]["ts"])
    controller = build_controller(sc, robot)
    p = sc["plant"]
    plant = build_plant(sc, robot) if p["type"] == "analytic" else None
    timing = sc["timing"]
    duration = timing.get("duration", reference.duration + timing["settle"])
    model_chi = controller.model.parameters() if isinstance(controller, _core.ComputedTorque) else None
    extra = {"scenario": sc.name, "plant": p["type"], "controller": sc["controller"]["type"],
             "reference": reference_summary(sc, robot, reference)}
    return _Prepared(sc, robot, reference, controller, plant, timing["ts"], float(duration),
                     timing["delay_samples"], model_chi, robot.parameters(), extra)


def _mujoco_key(sc: Scenario) -> tuple:
    p = sc["plant"]
    return (sc["robot"]["name"], str(sc.base_dir), p["integrator"], p["substeps"], p["friction"],
            tuple(p.get("friction_solref", ())), tuple(p.get("friction_solimp", ())), sc["timing"]["ts"])


# --- the study ------------------------------------------------------------------------


@dataclass
class Batch:
    """A study's runs: `table` (one row per run), `result(i)` (with kept logs)."""

    scenario: Scenario
    variations: list[dict]
    table: Any  # pandas.DataFrame
    seconds: np.ndarray  # loop time per run (s); NaN for runs not started
    wall_time: float
    keep: str
    interrupted: bool = False
    _logs: list = field(default_factory=list, repr=False)
    _runs: list = field(default_factory=list, repr=False)

    def __len__(self) -> int:
        return len(self.variations)

    @property
    def ok(self) -> np.ndarray:
        return (self.table["status"] == "ok").to_numpy()

    def result(self, i: int):
        """Run i's full Result (arrays, summary, figures), from its kept log."""
        from .results import Result, summarize

        if not 0 <= i < len(self.variations):
            raise IndexError(f"run {i}: the study has {len(self.variations)} runs")
        log = self._logs[i] if self._logs else None
        if log is None:
            why = ("the study kept summaries only (keep='summary'): run it with keep='log' or 'log:every=K'"
                   if self.keep == "summary" else f"run {i} has no log (status {self.table['status'].iloc[i]})")
            raise UsageError(f"run {i}: no log: {why}")
        prep: _Prepared = self._runs[i]
        arrays = {k: np.asarray(v) for k, v in log.items()}
        extra = dict(prep.extra)
        extra["variation"] = self.variations[i]
        extra["status"] = self.table["status"].iloc[i]
        if self.keep != "log":
            extra["log"] = f"every {_parse_keep(self.keep)}th sample kept ({self.keep}); figures from the full log"
        if prep.scenario["reference"]["type"] == "cartesian" and len(arrays["t"]) and self.keep == "log":
            from .run import cartesian_tracking

            # The tool-pose errors, from the logged q and q_d as a single run computes them.
            cart, extra["cartesian"] = cartesian_tracking(prep.robot, prep.reference, arrays)
            arrays.update(cart)
        summary = summarize(arrays, prep.robot, float(self.seconds[i]), extra)
        # The row's figures come from every sample (a decimated log may miss a peak).
        row = self.table.iloc[i]
        for j, name in enumerate(prep.robot.joint_names):
            for fig in FIGURES:
                v = row[f"{fig}_{j + 1}"]
                summary["joints"][name][fig] = int(v) if fig == "clipped_samples" else float(v)
        return Result(scenario=prep.scenario, robot=prep.robot, arrays=arrays, summary=summary)


def batch(scenario: str | Path | Scenario, variations: Iterable[dict], *, plant: str | None = None,
          workers: int | None = None, backend: str = "local", keep: str = "summary",
          progress: Callable[[int], Any] | None = None, ray_address: str | None = None) -> Batch:
    """Runs `scenario` once per variation (override dicts, e.g. from grid or
    monte_carlo) and returns a Batch. plant: "analytic" or "mujoco" for every
    run. workers: threads (default: every core). backend: "local" or "ray"
    (chunks of runs on a Ray cluster; ray_address: "auto", an address, or None
    for a local Ray). keep: "summary", "log" or "log:every=K". progress(done)
    is called as runs finish. Everything is checked before the first run."""
    import time

    from .run import apply_overrides, as_scenario

    start = time.perf_counter()
    every = _parse_keep(keep)
    if backend not in ("local", "ray"):
        raise BatchError(f"backend: expected 'local' or 'ray', got {backend!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise BatchError(f"workers: expected an integer >= 1, got {workers!r}")
    if isinstance(variations, dict):
        raise BatchError("variations: expected a list of dicts (e.g. from lwrsim.grid), got one dict")
    variations = list(variations)
    if not variations:
        raise BatchError("variations: no runs (an empty list)")
    if len(variations) > MAX_RUNS:
        raise BatchError(f"variations: {len(variations)} runs is more than the limit of {MAX_RUNS} runs per study")
    base = apply_overrides(as_scenario(scenario), plant, None)
    if backend == "ray":
        from .cluster import run_on_ray

        return run_on_ray(base, variations, workers=workers, keep=keep, progress=progress,
                          address=ray_address, start=start)
    workers = cap_workers(workers)
    runs = resolve(base, variations)
    rows_bytes = 0
    if every:
        n = base.robot().dof
        per_row = (12 * n + 1) * 8 + n  # 12 float columns, t, and the clipped flags
        rows_bytes = sum((_core.sample_count(p.duration, p.ts) + every - 1) // every * per_row
                         for p in runs if isinstance(p, _Run))
        limit = _memory_limit()
        if rows_bytes > limit:
            raise BatchError(f"keep={keep!r}: the logs of {len(runs)} runs would take {rows_bytes / 2**30:.2f} GiB, "
                             f"more than the limit of {limit / 2**30:.2f} GiB (half the memory available): "
                             f"keep='summary', a sparser 'log:every=K' or fewer runs")
    raw = execute(runs, variations, workers=workers, every=every, progress=progress)
    out = _assemble(base, variations, runs, raw, keep, time.perf_counter() - start)
    if out.interrupted:
        raise BatchInterrupted(out)
    return out


def resolve(base: Scenario, variations: list[dict]) -> list:
    """Each variation's prepared run (scenario checked, objects built once per
    distinct setting); raises BatchError for unknown keys and wrong types. A
    variation the scenario check refuses (unstable gains, say) becomes a
    refused run (_Refused, with the message)."""
    keys = _Keys(base.robot().dof)
    cache: dict[str, Any] = {}
    preps, edits = [], []
    for i, v in enumerate(variations):
        settings, params = keys.split(i, v)
        skey = repr(sorted(settings.items()))
        if skey not in cache:
            try:
                sc = base.with_settings(settings) if settings else base
                cache[skey] = _prepare(sc)
            except ScenarioError as e:
                msg = str(e)
                if any(s in msg for s in _KEY_ERRORS):
                    raise BatchError(f"variation {i}: {msg}") from None
                cache[skey] = msg
            except ValueError as e:  # a core object refused its arguments
                cache[skey] = str(e)
        prep = cache[skey]
        if not isinstance(prep, str):
            if prep.model_chi is None and any(c[2] == "model" for c in params):
                raise BatchError(f"variation {i}: model.* keys change a computed-torque controller's model; "
                                 f"this scenario's controller is {prep.scenario['controller']['type']}")
            if prep.plant is None and any(c[2] == "plant_robot" for c in params):
                raise BatchError(f"variation {i}: plant_robot.* keys need the analytic plant (the MuJoCo model is "
                                 f"compiled once per study)")
        preps.append(prep)
        edits.append(params)
    out: list = [None] * len(variations)
    by_prep: dict[int, list[int]] = {}
    for i, prep in enumerate(preps):
        if isinstance(prep, str):
            out[i] = _Refused(prep)
        else:
            by_prep.setdefault(id(prep), []).append(i)
    for rows in by_prep.values():
        prep = preps[rows[0]]
        sub = [edits[i] for i in rows]
        model = _apply_params(prep.model_chi, sub, "model") if prep.model_chi is not None else [None] * len(rows)
        plant = _apply_params(prep.plant_chi, sub, "plant_robot")
        for k, i in enumerate(rows):
            out[i] = _Run(prep, model[k], plant[k])
    return out


@dataclass
class _Run:
    prep: _Prepared
    model_chi: np.ndarray | None
    plant_chi: np.ndarray | None

    def __getattr__(self, name):
        return getattr(self.__dict__["prep"], name)


@dataclass
class _Refused:
    message: str


def cap_workers(workers: int | None) -> int | None:
    """At most one worker thread per core: more only queue on the same cores (and
    each thread costs a stack and, on MuJoCo, a model's data). Says so when it caps."""
    cores = os.cpu_count() or 1
    if workers is not None and workers > cores:
        warnings.warn(f"workers: {workers} asked, capped at the {cores} cores of this machine", stacklevel=3)
        return cores
    return workers


def execute(runs: list, variations: list[dict], workers: int | None, every: int,
            progress: Callable[[int], Any] | None) -> dict:
    """Runs the prepared runs in the core; returns the rows in order."""
    count = len(runs)
    rows: dict[str, Any] = {"status": [None] * count, "message": [""] * count, "time": [None] * count,
                             "joint": [None] * count, "seconds": [math.nan] * count, "samples": [0] * count,
                             "logs": [None] * count}
    figs: dict[str, list] = {f: [None] * count for f in FIGURES}
    groups: dict[Any, list[int]] = {}
    for i, r in enumerate(runs):
        if isinstance(r, _Refused):
            rows["status"][i], rows["message"][i] = "refused", r.message
            continue
        key = "analytic" if r.prep.plant is not None else _mujoco_key(r.prep.scenario)
        groups.setdefault(key, []).append(i)
    done_before = [count - sum(len(g) for g in groups.values())]
    interrupted = False
    threads = workers or os.cpu_count() or 1
    for key, idx in groups.items():
        pool = None
        if key != "analytic":
            from .run import build_plant

            sc = runs[idx[0]].prep.scenario
            robot = runs[idx[0]].prep.robot
            # One MuJoCo plant (one MjData) per worker.
            pool = [build_plant(sc, robot).native() for _ in range(min(threads, len(idx)))]
        specs = []
        for i in idx:
            r, p = runs[i], runs[i].prep
            specs.append((p.reference, p.controller, p.plant, p.ts, p.duration, p.delay, r.model_chi, r.plant_chi))
        base_done = done_before[0]
        cb = (lambda d, b=base_done: progress(b + d)) if progress else None
        # Read by column name: a plain mapping (the stub's TypedDict wants literal keys).
        raw: dict[str, Any] = dict(
            _core.simulate_batch(specs, workers=workers, keep_every=every, mujoco_plants=pool, progress=cb))
        for k, i in enumerate(idx):
            for f in ("status", "message", "time", "joint", "seconds", "samples"):
                rows[f][i] = raw[f][k]
            rows["logs"][i] = raw["logs"][k]
            for f in FIGURES:
                figs[f][i] = raw[f][k]
        done_before[0] += len(idx)
        if raw["interrupted"]:
            interrupted = True
            break
    if progress:
        progress(sum(s is not None for s in rows["status"]))
    rows["figures"] = figs
    rows["interrupted"] = interrupted
    return rows


def _assemble(base: Scenario, variations: list[dict], runs: list, raw: dict, keep: str, wall: float) -> Batch:
    import pandas as pd

    n = base.robot().dof
    count = len(variations)
    cols: dict[str, Any] = {"run": np.arange(count)}
    keys: list[str] = []
    for v in variations:
        for k in v:
            k = _key(k)
            if k not in keys:
                keys.append(k)
    for k in keys:
        vals = []
        for v in variations:
            x = v.get(k, v.get(k.replace(".", "__")))
            vals.append(str(x) if isinstance(x, (list, tuple, dict)) else x)
        cols[k] = vals
    status = [s if s is not None else "not run" for s in raw["status"]]
    cols["status"] = pd.Categorical(status, categories=STATUSES)
    cols["message"] = raw["message"]
    cols["failure_time"] = np.array([math.nan if t is None else t for t in raw["time"]])
    cols["failure_joint"] = pd.array([None if j is None else j + 1 for j in raw["joint"]], dtype="Int64")
    cols["samples"] = np.array(raw["samples"], dtype=np.int64)
    per = {}
    for f in FIGURES:
        m = np.full((count, n), math.nan)
        for i, row in enumerate(raw["figures"][f]):
            if row is not None:
                m[i] = row
        per[f] = m
    with np.errstate(all="ignore"):
        has = ~np.isnan(per["max_position_error"]).all(axis=1)
        for f in ("max_position_error", "max_velocity_error"):
            cols[f] = np.where(has, np.nanmax(np.where(has[:, None], per[f], 0.0), axis=1), math.nan)
        cols["worst_rms_position_error"] = np.where(has, np.nanmax(np.where(has[:, None], per["rms_position_error"], 0.0), axis=1), math.nan)
        cols["clipped_samples"] = pd.array([int(x) if h else None for x, h in
                                            zip(np.nansum(per["clipped_samples"], axis=1), has)], dtype="Int64")
    for f in FIGURES:
        for j in range(n):
            if f == "clipped_samples":
                cols[f"{f}_{j + 1}"] = pd.array([None if math.isnan(x) else int(x) for x in per[f][:, j]], dtype="Int64")
            else:
                cols[f"{f}_{j + 1}"] = per[f][:, j]
    table = pd.DataFrame(cols)
    preps = [r.prep if isinstance(r, _Run) else None for r in runs]
    logs = raw["logs"] if any(log is not None for log in raw["logs"]) else []
    return Batch(scenario=base, variations=[{_key(k): v for k, v in d.items()} for d in variations], table=table,
                 seconds=np.array(raw["seconds"], dtype=float), wall_time=wall, keep=keep,
                 interrupted=raw["interrupted"], _logs=logs, _runs=preps)
