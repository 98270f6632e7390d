"""Studies: one scenario run many times over its variations, on every core.

    study = lwrsim.batch("joint", lwrsim.study.grid(controller__omega=[20, 40, 60]))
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

import importlib
import math
import os
import re
import sys
import threading
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..errors import UsageError
from ..limits import usable_cores
from ..model.robot import PARAM_NAMES, PARAMS_PER_JOINT
from ..scenario import Scenario, ScenarioError
from ..scenario.vocabulary import rename_setting
from .variations import MAX_RUNS, PARAM_PREFIXES, BatchError, _key, _plain

# Runs per Ray task: large enough that a task's overhead is small next to its runs.
RAY_CHUNK = 64
FIGURES = tuple(_core.BATCH_FIGURES)  # the core's per-joint figures of a run
STATUSES = ("ok", "failed", "refused", "not run")
INERTIAL = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
# Messages of the scenario check that mean a key or a value's type is wrong
# (refuse the study) rather than a run that cannot go (a refused row).
_KEY_ERRORS = (
    "unknown field",
    "unknown section",
    "expected section.field",
    "is not a table",
    "expected a finite number",
    "expected a string",
    "expected true or false",
    "expected an integer",
    "expected one of",
    "expected a list",
    "expected a number or a list",
    "expected a table",
)


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C during a study: `batch` holds the rows finished before it."""

    def __init__(self, batch: Batch):
        super().__init__("study interrupted: the finished runs are in .batch")
        self.batch = batch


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
                raise BatchError(
                    f"variation {i}: key '{key}': unknown key (expected {prefix}.<parameter><joint>, "
                    f"e.g. {prefix}.M3, or {prefix}.inertia_scale3)"
                )
            j = int(m.group(3) or m.group(5))
            pname = m.group(4)
            if not 1 <= j <= self.n:
                raise BatchError(f"variation {i}: key '{key}': joint {j} is not one of 1..{self.n}")
            if pname is not None and pname not in PARAM_NAMES:
                raise BatchError(
                    f"variation {i}: key '{key}': unknown parameter {pname!r} (one of {', '.join(PARAM_NAMES)})"
                )
            got = ("param", key, prefix, j - 1, None if pname is None else PARAM_NAMES.index(pname))
        else:
            if "." not in key:
                raise BatchError(
                    f"variation {i}: key '{key}': expected section.field (e.g. controller.omega), "
                    f"{' or '.join(PARAM_PREFIXES)}.<parameter><joint>"
                )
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


def _prepare(sc: Scenario, user_controller=None):
    """A distinct setting's run, built by the one builder of a run (run.plan_run)."""
    from ..runner.plan import plan_run

    return plan_run(sc, user_controller, build_mujoco=False)


def _mujoco_key(sc: Scenario) -> tuple:
    """What a MuJoCo model is compiled from: runs that agree on it share a pool of
    plants; runs that differ in any of it (the robot, the plant's settings, the
    payload, the external wrenches, the period) get a pool of their own."""
    p = sc["plant"]
    return (
        sc["robot"]["name"],
        str(sc.base_dir),
        p["integrator"],
        p["substeps"],
        p["friction"],
        tuple(p.get("friction_solref", ())),
        tuple(p.get("friction_solimp", ())),
        sc["timing"]["ts"],
        repr(sc.resolved.get("payload")),
        repr(sc.resolved.get("external_wrench")),
    )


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
        if not 0 <= i < len(self.variations):
            raise IndexError(f"run {i}: the study has {len(self.variations)} runs")
        log = self._logs[i] if self._logs else None
        if log is None:
            why = (
                "the study kept summaries only (keep='summary'): run it with keep='log' or 'log:every=K'"
                if self.keep == "summary"
                else f"run {i} has no log (status {self.table['status'].iloc[i]})"
            )
            raise UsageError(f"run {i}: no log: {why}")
        run: _Run = self._runs[i]
        plan = run.prep
        extra = {"variation": self.variations[i], "status": self.table["status"].iloc[i]}
        if self.keep != "log":
            extra["log"] = f"every {_parse_keep(self.keep)}th sample kept ({self.keep}); figures from the full log"
        from ..runner.plan import finish_run

        # As a single run makes its Result (the tool-pose errors from the logged q and q_d).
        result = finish_run(plan, log, float(self.seconds[i]), extra, cartesian=self.keep == "log")
        summary = result.summary
        # The row's figures come from every sample (a decimated log may miss a peak).
        row = self.table.iloc[i]
        for j, name in enumerate(plan.robot.joint_names):
            for fig in FIGURES:
                v = row[f"{fig}_{j + 1}"]
                summary["joints"][name][fig] = int(v) if fig == "clipped_samples" else float(v)
        result.mjcf = None
        if run.edits:
            keys = ", ".join(sorted({c[1] for c in run.edits}))
            result.not_saved = (
                f"run {i} edits robot parameters ({keys}), which a run directory's scenario.toml "
                f"cannot hold: its rerun would be another run"
            )
        return result


def batch(
    scenario: str | Path | Scenario,
    variations: Iterable[dict],
    *,
    plant: str | None = None,
    workers: int | None = None,
    backend: str = "local",
    keep: str = "summary",
    progress: Callable[[int], Any] | None = None,
    ray_address: str | None = None,
    controller=None,
    controller_factory: Callable[[int, dict], Any] | None = None,
    policy: Callable[[float, Any], Any] | None = None,
) -> Batch:
    """Runs `scenario` once per variation (override dicts, e.g. from grid or
    monte_carlo) and returns a Batch. plant: "analytic" or "mujoco" for every
    run. workers: threads (default: every core). backend: "local" or "ray"
    (chunks of runs on a Ray cluster; ray_address: "auto", an address, or None
    for a local Ray). keep: "summary", "log" or "log:every=K". progress(done)
    is called as runs finish. controller: a controller written in Python (as
    `lwrsim.run` takes it) for every run, reset by the loop before each;
    controller_factory(i, variation): a controller of its own per run. Runs with a
    part written in Python run one after the other on the calling thread, each
    the same call as `lwrsim.run`. policy(t, obs) -> (runs, n) torques: a
    vectorised controller of every run at once, called once per sample while the
    core advances all runs in lockstep (obs: read-only (runs, n) arrays q, qd,
    qdd, tau_s, q_d, qd_d, qdd_d and the (runs,) `active` mask; analytic plant,
    local backend). Everything is checked before the first run."""
    import time

    from ..runner.plan import apply_overrides, as_scenario

    start = time.perf_counter()
    every = _parse_keep(keep)
    if backend not in ("local", "ray"):
        raise BatchError(f"backend: expected 'local' or 'ray', got {backend!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise BatchError(f"workers: expected an integer >= 1, got {workers!r}")
    if isinstance(variations, dict):
        raise BatchError("variations: expected a list of dicts (e.g. from lwrsim.study.grid), got one dict")
    variations = list(variations)
    if not variations:
        raise BatchError("variations: no runs (an empty list)")
    if len(variations) > MAX_RUNS:
        raise BatchError(f"variations: {len(variations)} runs is more than the limit of {MAX_RUNS} runs per study")
    variations = _new_names(variations)
    base = apply_overrides(as_scenario(scenario), plant, None)
    if policy is not None:
        if not callable(policy):
            raise BatchError(f"policy: expected a callable policy(t, obs) -> (runs, n) torques, got {policy!r}")
        if controller is not None or controller_factory is not None:
            raise BatchError("policy commands every run: give it without controller or controller_factory")
        if backend == "ray":
            raise BatchError(
                "policy: a vectorised policy steps every run in one process, in lockstep; "
                "backend='ray' cuts a study into independent chunks: use backend='local'"
            )
    if backend == "ray":
        from .ray import run_on_ray

        return run_on_ray(
            base,
            variations,
            workers=workers,
            keep=keep,
            progress=progress,
            address=ray_address,
            start=start,
            controller=controller,
            controller_factory=controller_factory,
        )
    if controller is not None and controller_factory is not None:
        raise BatchError("give controller (one for every run) or controller_factory (one per run), not both")
    workers = cap_workers(workers)
    runs = resolve(base, variations, controller, controller_factory)
    rows_bytes = 0
    if every:
        n = base.robot().dof
        per_row = (12 * n + 1) * 8 + n  # 12 float columns, t, and the clipped flags
        rows_bytes = sum(
            (_core.sample_count(p.prep.duration, p.prep.ts) + every - 1) // every * per_row
            for p in runs
            if isinstance(p, _Run)
        )
        limit = _memory_limit()
        if rows_bytes > limit:
            raise BatchError(
                f"keep={keep!r}: the logs of {len(runs)} runs would take {rows_bytes / 2**30:.2f} GiB, "
                f"more than the limit of {limit / 2**30:.2f} GiB (half the memory available): "
                f"keep='summary', a sparser 'log:every=K' or fewer runs"
            )
    if policy is not None:
        raw = execute_lockstep(runs, policy, workers=workers, every=every)
    else:
        raw = execute(runs, variations, workers=workers, every=every, progress=progress)
    out = _assemble(base, variations, runs, raw, keep, time.perf_counter() - start)
    if out.interrupted:
        raise BatchInterrupted(out)
    return out


def _new_names(variations: list) -> list:
    """The variations with settings under their old names (lwrsim.scenario.vocabulary)
    moved to the new ones, each old name warned about once: the table's columns,
    a run rerun from its directory and a scenario file then use the same names."""
    keys = {k for v in variations if isinstance(v, dict) for k in v if isinstance(k, str)}
    renamed = {k: new for k in sorted(keys) if (new := rename_setting(k, "variations")) != [k]}
    if not renamed:
        return variations
    return [
        {n: value for k, value in v.items() for n in renamed.get(k, [k])} if isinstance(v, dict) else v
        for v in variations
    ]


def resolve(base: Scenario, variations: list[dict], controller=None, controller_factory=None) -> list:
    """Each variation's prepared run (scenario checked, objects built once per
    distinct setting by the one builder of a run); raises BatchError for unknown
    keys and wrong types. A variation the scenario check refuses (unstable gains,
    say) or whose robot parameters are not physical becomes a refused run
    (_Refused, with the message). controller: a controller written in Python for
    every run (reset by the loop before each); controller_factory(i, variation):
    one per run."""
    keys = _Keys(base.robot().dof)
    cache: dict[str, Any] = {}
    preps, edits = [], []
    for i, v in enumerate(variations):
        settings, params = keys.split(i, v)
        user = controller_factory(i, dict(v)) if controller_factory is not None else controller
        skey = repr(sorted(settings.items()))
        if controller_factory is not None:
            skey += f"#{i}"  # a controller of its own
        if skey not in cache:
            try:
                sc = base.with_settings(settings) if settings else base
                cache[skey] = _prepare(sc, user)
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
                raise BatchError(
                    f"variation {i}: model.* keys change a computed-torque controller's model; "
                    f"this scenario's controller is {prep.extra['controller']}"
                )
            if prep.scenario["plant"]["type"] != "analytic" and any(c[2] == "plant_robot" for c in params):
                raise BatchError(
                    f"variation {i}: plant_robot.* keys need the analytic plant (the MuJoCo model is "
                    f"compiled once per study)"
                )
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
        plant = _apply_params(prep.robot.parameters(), sub, "plant_robot")
        for k, i in enumerate(rows):
            # Edits are of the robots' own parameters; the payload is merged after them,
            # as a single run merges it (the core's increment, added).
            m, p, own = model[k], plant[k], plant[k]
            if prep.payload_increment is not None:
                if m is not None and prep.model_payload:
                    m = m + prep.payload_increment
                if p is not None:
                    p = p + prep.payload_increment
            out[i] = _Run(prep, m, p, edits[i], own)
    return out


@dataclass
class _Run:
    prep: Any  # run.RunPlan
    model_chi: np.ndarray | None
    plant_chi: np.ndarray | None
    edits: dict = field(default_factory=dict)
    plant_base: np.ndarray | None = None  # plant_chi before the payload (a run alone rebuilds from it)


@dataclass
class _Refused:
    message: str


def cap_workers(workers: int | None) -> int | None:
    """At most one worker thread per core: more only queue on the same cores (and
    each thread costs a stack and, on MuJoCo, a model's data). Says so when it caps."""
    cores = usable_cores()
    if workers is not None and workers > cores:
        warnings.warn(f"workers: {workers} asked, capped at {cores}, the cores this process may use", stacklevel=3)
        return cores
    return workers


def _run_alone(r: _Run, every: int) -> dict:
    """A run with a part written in Python, on this thread, through the same core
    loop as a single run (`RunPlan.simulate`), with its row as the core makes one."""
    import time

    from ..runner.build import build_plant

    plan = r.prep
    plant = None
    if r.plant_base is not None:
        # The edited robot before its payload: build_plant adds it, as for a single run.
        edited = plan.robot.with_parameters(r.plant_base, check_consistency=False)
        why = edited.physical_problem()
        if why:
            return {"status": "refused", "message": f"the plant's robot is not physical: {why}"}
        plant = build_plant(plan.scenario, edited)
    elif plan.plant is None:  # MuJoCo: a plant of its own
        plant = build_plant(plan.scenario, plan.robot)
    start = time.perf_counter()
    try:
        log = plan.simulate(plant=plant)
        status, message, t, joint = "ok", "", None, None
    except _core.SimulationError as e:
        log, status, message, t, joint = e.result, "failed", str(e), e.time, e.joint
    seconds = time.perf_counter() - start
    log = {k: np.asarray(v) for k, v in log.items()}
    figs = _core.log_figures(log)
    kept = None
    if every:
        kept = {k: (v[::every] if v.ndim and len(v) == len(log["t"]) else v) for k, v in log.items()}
    return {
        "status": status,
        "message": message,
        "time": t,
        "joint": joint,
        "seconds": seconds,
        "samples": len(log["t"]),
        "log": kept,
        "figures": {f: np.asarray(figs[f]) for f in FIGURES},
    }


def _empty_rows(runs: list) -> tuple[dict[str, Any], dict[str, list]]:
    """The rows of a study before anything runs (refused runs filled in) and its figures."""
    count = len(runs)
    rows: dict[str, Any] = {
        "status": [None] * count,
        "message": [""] * count,
        "time": [None] * count,
        "joint": [None] * count,
        "seconds": [math.nan] * count,
        "samples": [0] * count,
        "logs": [None] * count,
    }
    for i, r in enumerate(runs):
        if isinstance(r, _Refused):
            rows["status"][i], rows["message"][i] = "refused", r.message
    return rows, {f: [None] * count for f in FIGURES}


def _put_rows(rows: dict, figs: dict, idx: list[int], raw: dict) -> None:
    """The core's rows `raw` (in the order of `idx`) into the study's rows."""
    for k, i in enumerate(idx):
        for f in ("status", "message", "time", "joint", "seconds", "samples"):
            rows[f][i] = raw[f][k]
        rows["logs"][i] = raw["logs"][k]
        for f in FIGURES:
            figs[f][i] = raw[f][k]


def execute(
    runs: list, variations: list[dict], workers: int | None, every: int, progress: Callable[[int], Any] | None
) -> dict:
    """Runs the prepared runs in the core; returns the rows in order."""
    rows, figs = _empty_rows(runs)
    groups: dict[Any, list[int]] = {}
    alone: list[int] = []
    for i, r in enumerate(runs):
        if isinstance(r, _Refused):
            continue
        if not r.prep.in_core_batch:
            alone.append(i)
        else:
            key = "analytic" if r.prep.plant is not None else _mujoco_key(r.prep.scenario)
            groups.setdefault(key, []).append(i)
    done = [sum(isinstance(r, _Refused) for r in runs)]
    interrupted = False
    threads = workers or usable_cores()
    if groups:
        _import_beside("pandas")
    for key, idx in groups.items():
        pool = None
        if key != "analytic":
            from ..runner.build import build_plant

            plan = runs[idx[0]].prep
            # One MuJoCo plant (one MjData) per worker, compiled from this group's model.
            pool = [build_plant(plan.scenario, plan.robot).native() for _ in range(min(threads, len(idx)))]
        specs = [runs[i].prep.core_spec(runs[i].model_chi, runs[i].plant_chi) for i in idx]
        base_done = done[0]
        cb = (lambda d, b=base_done: progress(b + d)) if progress else None
        # Read by column name: a plain mapping (the stub's TypedDict wants literal keys).
        raw: dict[str, Any] = dict(
            _core.simulate_batch(specs, workers=workers, keep_every=every, mujoco_plants=pool, progress=cb)
        )
        _put_rows(rows, figs, idx, raw)
        done[0] += len(idx)
        if raw["interrupted"]:
            interrupted = True
            break
    try:
        for i in [] if interrupted else alone:
            row = _run_alone(runs[i], every)
            for f in ("status", "message", "time", "joint", "seconds", "samples"):
                if f in row:
                    rows[f][i] = row[f]
            rows["logs"][i] = row.get("log")
            for f in FIGURES:
                figs[f][i] = row["figures"][f] if "figures" in row else None
            done[0] += 1
            if progress:
                progress(done[0])
    except KeyboardInterrupt:
        interrupted = True
    if progress:
        progress(sum(s is not None for s in rows["status"]))
    rows["figures"] = figs
    rows["interrupted"] = interrupted
    return rows


def execute_lockstep(runs: list, policy: Callable[[float, Any], Any], workers: int | None, every: int) -> dict:
    """Every run advanced in lockstep under `policy` (the core's crate::lockstep):
    one Python call per sample for all runs; the rows in order."""
    idx = [i for i, r in enumerate(runs) if isinstance(r, _Run)]
    for i in idx:
        plan = runs[i].prep
        if plan.plant is None:
            raise BatchError(
                f"variation {i}: a policy's runs need the analytic plant (plant='analytic'): MuJoCo "
                f"plants are one per worker, not one per run"
            )
        if runs[i].edits and any(c[2] == "model" for c in runs[i].edits):
            raise BatchError(
                f"variation {i}: model.* keys change a computed-torque controller's model; a policy commands these runs"
            )
    specs = [
        _core.RunSpec(
            reference=runs[i].prep.reference,
            controller=None,
            plant=runs[i].prep.plant,
            ts=runs[i].prep.ts,
            duration=runs[i].prep.duration,
            delay_samples=runs[i].prep.delay_samples,
            sensors=runs[i].prep.sensors,
            plant_parameters=runs[i].plant_chi,
        )
        for i in idx
    ]
    raw: dict[str, Any] = dict(_core.simulate_lockstep(specs, policy, workers=workers, keep_every=every))
    rows, figs = _empty_rows(runs)
    _put_rows(rows, figs, idx, raw)
    rows["figures"] = figs
    rows["interrupted"] = raw["interrupted"]
    return rows


def _import_beside(module: str) -> None:
    """Imports `module` on a thread of its own while the core runs the batch (it
    releases the GIL): pandas, which the table needs, is then there when the runs
    end instead of half a second after. Not a daemon: the interpreter never stops
    in the middle of an import."""
    if module not in sys.modules:
        threading.Thread(target=importlib.import_module, args=(module,), name=f"import-{module}").start()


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
        cols["worst_rms_position_error"] = np.where(
            has, np.nanmax(np.where(has[:, None], per["rms_position_error"], 0.0), axis=1), math.nan
        )
        cols["clipped_samples"] = pd.array(
            [int(x) if h else None for x, h in zip(np.nansum(per["clipped_samples"], axis=1), has)], dtype="Int64"
        )
    for f in FIGURES:
        for j in range(n):
            if f == "clipped_samples":
                cols[f"{f}_{j + 1}"] = pd.array(
                    [None if math.isnan(x) else int(x) for x in per[f][:, j]], dtype="Int64"
                )
            else:
                cols[f"{f}_{j + 1}"] = per[f][:, j]
    table = pd.DataFrame(cols)
    preps = [r if isinstance(r, _Run) else None for r in runs]
    logs = raw["logs"] if any(log is not None for log in raw["logs"]) else []
    return Batch(
        scenario=base,
        variations=[{_key(k): v for k, v in d.items()} for d in variations],
        table=table,
        seconds=np.array(raw["seconds"], dtype=float),
        wall_time=wall,
        keep=keep,
        interrupted=raw["interrupted"],
        _logs=logs,
        _runs=preps,
    )
