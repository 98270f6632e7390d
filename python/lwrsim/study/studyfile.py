"""Study files (`lwrsim sweep STUDY.toml`): a scenario, its variations, and the
study directory they produce (docs/studies.md).

    name = "omega"
    scenario = "joint"                  # a built-in name, a path (from this file), or an inline table
    plant = "analytic"                  # optional: every run's plant
    keep = "summary"                    # "log" / "log:every=K" keep logs in memory (Python API)
    run_dirs = [0, 3]                   # per-run directories: "none" (default), "failed", "all" or indices
    figures_of_merit = ["max_position_error", "worst_rms_position_error"]
    [settings]                          # fixed overrides of the scenario
    [grid]                              # every combination
    "controller.omega" = [20.0, 40.0, 80.0]
    [monte_carlo]                       # n draws (seeded), the same draws at every grid point
    n = 50
    seed = 1
    [monte_carlo.parameters]
    model = { link_scale = [0.9, 1.1] }
    "controller.zeta" = { uniform = [0.8, 1.2] }
    [[variations]]                      # explicit runs, added after the grid
    "controller.omega" = 50.0
"""

from __future__ import annotations

import copy
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import data as data_files
from ..limits import check_name, quote
from ..scenario import Scenario, ScenarioError
from ..tomlread import read_toml
from ..viz import figworker
from . import batches as B
from . import variations as V

KNOWN = {
    "name",
    "description",
    "scenario",
    "plant",
    "keep",
    "run_dirs",
    "figures_of_merit",
    "settings",
    "grid",
    "monte_carlo",
    "variations",
    "workers",
    "runs",
}
FIGURES_OF_MERIT = ("max_position_error", "worst_rms_position_error", "max_velocity_error", "clipped_samples")
DISTRIBUTIONS = {"uniform": 2, "normal": 2, "choice": 1, "link_scale": 2}


def builtin_studies() -> list[str]:
    return data_files.builtin("studies")


@dataclass
class Study:
    name: str
    description: str
    scenario: Scenario
    doc: dict  # as given, with the scenario resolved
    variations: list[dict]
    keep: str
    run_dirs: Any
    figures_of_merit: list[str]
    workers: int | None
    source: str

    @classmethod
    def load(cls, name_or_path: str | Path) -> Study:
        try:
            path = data_files.resolve("studies", name_or_path, ScenarioError)
        except ScenarioError as e:
            raise ScenarioError(str(e).replace("studie ", "study ")) from None
        doc = read_toml(path, ScenarioError)
        return cls.from_dict(doc, source=str(path), base_dir=path.parent)

    @classmethod
    def from_dict(cls, doc: dict, source: str = "<study>", base_dir: Path | None = None) -> Study:
        base_dir = base_dir or Path.cwd()

        def err(key: str, msg: str) -> V.BatchError:
            return V.BatchError(f"{source}: field '{key}': {msg}")

        for k in doc:
            if k not in KNOWN:
                raise err(k, f"unknown field (expected one of: {', '.join(sorted(KNOWN))})")
        name = doc.get("name")
        if not isinstance(name, str) or not name:
            raise err("name", "missing or not a string")
        problem = check_name(name)  # the name becomes part of the study directory's path, as a scenario's
        if problem:
            raise err("name", problem)
        sc_doc = doc.get("scenario")
        if isinstance(sc_doc, dict):
            sc = Scenario.from_dict(sc_doc, source=f"{source} [scenario]", base_dir=base_dir)
        elif isinstance(sc_doc, str):
            p = Path(sc_doc)
            target = base_dir / p if (p.suffix == ".toml" and not p.is_absolute()) else sc_doc
            sc = Scenario.load(target)
        else:
            raise err("scenario", "missing: a built-in scenario name, a scenario file or an inline table")
        settings = doc.get("settings", {})
        if not isinstance(settings, dict):
            raise err("settings", "expected a table of scenario overrides")
        plant = doc.get("plant")
        if plant is not None:
            settings = {**settings, "plant.type": plant}
        if settings:
            sc = sc.with_settings(settings)
        keep = doc.get("keep", "summary")
        B._parse_keep(keep)
        workers = doc.get("workers")
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise err("workers", f"expected an integer >= 1, got {workers!r}")
        foms = doc.get("figures_of_merit", list(FIGURES_OF_MERIT[:2]))
        if not isinstance(foms, list) or not foms or not all(isinstance(f, str) and f for f in foms):
            raise err("figures_of_merit", f"expected a list of column names (strings), got {quote(foms)}")
        for f in foms:
            base = f.rsplit("_", 1)[0] if f[-1:].isdigit() else f
            if f not in FIGURES_OF_MERIT and base not in B.FIGURES:
                raise err(
                    "figures_of_merit",
                    f"unknown figure {f!r} (one of {', '.join(FIGURES_OF_MERIT)}, or a "
                    f"per-joint column such as rms_position_error_3)",
                )
        run_dirs = doc.get("run_dirs", "none")
        if not (
            run_dirs in ("none", "failed", "all")
            or (isinstance(run_dirs, list) and all(isinstance(i, int) and not isinstance(i, bool) for i in run_dirs))
        ):
            raise err("run_dirs", f"expected 'none', 'failed', 'all' or a list of run indices, got {run_dirs!r}")
        variations = _variations(doc, err)
        if isinstance(run_dirs, list):
            outside = [i for i in run_dirs if not 0 <= i < len(variations)]
            if outside:
                raise err(
                    "run_dirs",
                    f"run indices {outside} outside 0 to {len(variations) - 1} (the study has {len(variations)} runs)",
                )
        wanted = (
            range(len(variations)) if run_dirs in ("all", "failed") else run_dirs if isinstance(run_dirs, list) else ()
        )
        drawn = [i for i in wanted if any(k.split(".")[0] in V.PARAM_PREFIXES for k in variations[i])]
        if drawn and B._parse_keep(keep) == 0:
            raise err(
                "run_dirs",
                f"runs {drawn[:5]}{' ...' if len(drawn) > 5 else ''} vary "
                f"{' or '.join(f'{p}.*' for p in V.PARAM_PREFIXES)} parameters, which a scenario "
                "cannot hold: their run directories are the batch's own logs, so set "
                'keep = "log", or leave them out of run_dirs',
            )
        if "runs" in doc and doc["runs"] != len(variations):  # written with a resolved study: a check
            raise err("runs", f"the study says {doc['runs']} runs, its grid and draws make {len(variations)}")
        resolved = copy.deepcopy(doc)
        resolved["scenario"] = sc.resolved
        resolved.pop("settings", None)
        resolved.pop("plant", None)
        resolved["keep"] = keep
        resolved["run_dirs"] = run_dirs
        resolved["figures_of_merit"] = foms
        return cls(name, doc.get("description", ""), sc, resolved, variations, keep, run_dirs, foms, workers, source)


def _distribution(key: str, spec: Any, err) -> V.Distribution:
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
        raise err(
            f"monte_carlo.parameters.{key}",
            f"expected one of {{ {' | '.join(f'{k} = [...]' for k in DISTRIBUTIONS)} }}, got {spec!r}",
        )
    kind, args = next(iter(spec.items()))
    if not isinstance(args, list) or (kind != "choice" and len(args) != DISTRIBUTIONS[kind]):
        raise err(
            f"monte_carlo.parameters.{key}.{kind}", f"expected a list of {DISTRIBUTIONS[kind]} numbers, got {args!r}"
        )
    try:
        if kind == "choice":
            return V.choice(args)
        return getattr(V, kind)(*[float(a) for a in args])
    except (TypeError, ValueError) as e:
        raise err(f"monte_carlo.parameters.{key}", str(e)) from None


def _variations(doc: dict, err) -> list[dict]:
    g = doc.get("grid", {})
    if not isinstance(g, dict):
        raise err("grid", "expected a table of setting = [values]")
    points = V.grid(**g) if g else [{}]
    mc = doc.get("monte_carlo")
    if mc is not None:
        if not isinstance(mc, dict):
            raise err("monte_carlo", "expected a table with n, seed and parameters")
        for k in mc:
            if k not in ("n", "seed", "parameters"):
                raise err(f"monte_carlo.{k}", "unknown field (expected n, seed, parameters)")
        params = mc.get("parameters")
        if not isinstance(params, dict) or not params:
            raise err("monte_carlo.parameters", "missing: a table of key = { distribution = [...] }")
        dists = {k: _distribution(k, v, err) for k, v in params.items()}
        draws = V.monte_carlo(mc.get("n", 0), mc.get("seed", "missing"), dists)
        total = len(points) * len(draws)
        if total > V.MAX_RUNS:
            raise err(
                "monte_carlo.n",
                f"{len(points)} grid points x {len(draws)} draws = {total} runs, more than the "
                f"limit of {V.MAX_RUNS} runs per study",
            )
        points = [{**p, **d} for p in points for d in draws]
    extra = doc.get("variations", [])
    if not isinstance(extra, list) or not all(isinstance(v, dict) for v in extra):
        raise err("variations", "expected an array of tables ([[variations]])")
    runs = (points if (g or mc is not None) else []) + extra
    if not runs:
        raise err("grid", "no runs: give a [grid], a [monte_carlo] or [[variations]]")
    if len(runs) > V.MAX_RUNS:
        raise err("variations", f"{len(runs)} runs, more than the limit of {V.MAX_RUNS} runs per study")
    return runs


# --- running and writing --------------------------------------------------------------


def run_study(
    study: Study,
    out: Path,
    workers: int | None = None,
    ray: str | None = None,
    progress_bar: bool | None = None,
    force: bool = False,
) -> B.Batch:
    """Runs the study and writes its directory (whole or not at all, as every
    output: lwrsim.output.writer; a previous output there is replaced only with force);
    returns the Batch. On Ctrl-C the finished rows are written and
    BatchInterrupted is raised again."""
    from ..output.writer import check_target, output_directory

    out = check_target(out, force)  # an unusable output is refused before the runs

    def write(batch) -> None:
        interrupted = None
        with output_directory(out, "study", force) as tmp:
            try:
                write_study(study, batch, tmp)
            except _Interrupted as e:  # the rows and the run directories done are kept
                interrupted = e
        if interrupted is not None:
            raise B.BatchInterrupted(interrupted.batch)

    bar = None
    if progress_bar is None:
        progress_bar = sys.stderr.isatty()
    if progress_bar:
        from tqdm import tqdm

        bar = tqdm(total=len(study.variations), unit="run", desc=study.name, file=sys.stderr)

    started: list[bool] = []

    def progress(done: int) -> None:
        if bar is not None:
            bar.update(done - bar.n)
        elif not started:  # no terminal: one line when the runs start
            print(f"lwrsim: {len(study.variations)} runs checked, running", file=sys.stderr, flush=True)
        started.append(True)

    backend = "ray" if ray else "local"
    try:
        result = B.batch(
            study.scenario,
            study.variations,
            workers=workers or study.workers,
            backend=backend,
            keep=study.keep,
            progress=progress,
            ray_address=None if ray in (None, "local") else ray,
        )
    except B.BatchInterrupted as e:
        if bar is not None:
            bar.close()
        write(e.batch)
        raise
    if bar is not None:
        bar.close()
    write(result)
    return result


PARQUET_MISSING = (
    "its writer, pyarrow, is not installed (pip install 'lwrsim[parquet]', in a checkout "
    "pip install '.[parquet]'); table.csv has the same table"
)


def parquet_available() -> bool:
    """Whether table.parquet can be written: pyarrow, the `parquet` extra, is installed."""
    import importlib.util

    return importlib.util.find_spec("pyarrow") is not None


def write_study(study: Study, result: B.Batch, out: Path) -> list[Path]:
    """The study directory's files, into the folder `out` (run_study's temporary
    one). A Ctrl-C while the run directories are written stops there: the table,
    study.toml, figures and the run directories already done are kept, the one in
    progress is dropped (each is written whole or not at all), and the interrupt
    is raised again as BatchInterrupted once `out` is complete."""
    import tomli_w

    from ..output.result import _atomic_write, _write_text, rerunnable_scenario

    table = result.table
    _atomic_write(out / "table.csv", lambda tmp: table.to_csv(tmp, index=False))
    written = [out / "table.csv"]
    if parquet_available():  # the `parquet` extra (pyarrow); table.csv always
        _atomic_write(out / "table.parquet", lambda tmp: table.to_parquet(tmp, index=False, engine="pyarrow"))
        written.append(out / "table.parquet")
    resolved = dict(study.doc)
    resolved["runs"] = len(result)
    # The scenario's robot and controller files beside study.toml, named relative to it: the study reruns from there.
    resolved["scenario"] = rerunnable_scenario(study.scenario, out)
    _write_text(out / "study.toml", tomli_w.dumps(_toml_safe(resolved)))
    written.append(out / "study.toml")
    if study.scenario["output"]["figures"]:
        data = study_figure_data(study, result)
        written += _draw_study_figures(data, study_figure_keys(data), out, study.scenario["output"]["dpi"])
    dirs = 0
    try:
        for i in _run_dirs(study.run_dirs, result):
            from ..runner.plan import apply_overrides, run

            sc = apply_overrides(study.scenario, None, None)
            v = result.variations[i]
            settings = {k: val for k, val in v.items() if k.split(".")[0] not in V.PARAM_PREFIXES}
            if any(k.split(".")[0] in V.PARAM_PREFIXES for k in v) or result.table["status"].iloc[i] == "refused":
                # Robot-parameter draws have no scenario form: write the batch's own log when kept.
                if result._logs and result._logs[i] is not None:
                    kept = result.result(i)
                    if kept.not_saved:
                        import warnings

                        warnings.warn(f"runs/{i:05d} not written: {kept.not_saved}", stacklevel=2)
                        continue
                    kept.save(out / "runs" / f"{i:05d}")
                    dirs += 1
                continue
            try:
                run(sc, out=out / "runs" / f"{i:05d}", **{k.replace(".", "__"): val for k, val in settings.items()})
            except (RuntimeError, ValueError):
                pass  # a failed run's row already says why
            written.append(out / "runs" / f"{i:05d}")
            dirs += 1
    except KeyboardInterrupt:
        print(
            f"lwrsim: interrupted while writing the run directories: {dirs} written, the rest left out",
            file=sys.stderr,
            flush=True,
        )
        raise _Interrupted(result) from None
    return written


class _Interrupted(Exception):
    """Ctrl-C while the run directories were written: the study directory is
    finished as it is, then BatchInterrupted is raised (run_study)."""

    def __init__(self, batch: B.Batch):
        super().__init__("interrupted")
        self.batch = batch


def _run_dirs(spec: Any, result: B.Batch) -> list[int]:
    status = result.table["status"]
    if spec == "none":
        return []
    if spec == "all":
        return list(range(len(result)))
    if spec == "failed":
        return [i for i in range(len(result)) if status.iloc[i] in ("failed", "refused")]
    return [i for i in spec if 0 <= i < len(result)]


def _toml_safe(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _toml_safe(v) for k, v in x.items() if v is not None}
    if isinstance(x, (list, tuple)):
        return [_toml_safe(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def varied_columns(result: B.Batch) -> list[str]:
    """The variation keys that take more than one value in the study."""
    keys = [c for c in result.table.columns if c not in ("run",) and c in {k for v in result.variations for k in v}]
    return [k for k in keys if result.table[k].nunique(dropna=True) > 1]


def study_figure_data(study: Study, result: B.Batch) -> dict:
    """What the study figures are drawn from, as plain data (it pickles:
    lwrsim.viz.figworker's process can draw some of them): the table, the varied
    settings, the figures of merit and the study's name."""
    return {
        "name": study.name,
        "foms": list(study.figures_of_merit),
        "table": result.table,
        "varied": varied_columns(result),
        "revolute": [bool(r) for r in study.scenario.robot().revolute],
    }


def fom_label(fom: str, revolute: list[bool]) -> str:
    """A figure of merit's axis label with its unit: rad or m, rad/s or m/s, N·m or
    N by the joint's kind (or the robot's kinds, for a figure over every joint);
    a count of samples has none."""
    base, _, j = fom.rpartition("_")
    joint = int(j) - 1 if j.isdigit() and base else None
    base = base if joint is not None else fom
    kinds = {revolute[joint]} if joint is not None and joint < len(revolute) else set(revolute)
    units = {
        "position_error": ("rad", "m"),
        "velocity_error": ("rad/s", "m/s"),
        "torque": ("N·m", "N"),
    }
    unit = None
    for key, (rot, lin) in units.items():
        if base.endswith(key):
            unit = " or ".join(u for u, kind in ((rot, True), (lin, False)) if kind in kinds)
    text = base.replace("_", " ") + (f" of joint {joint + 1}" if joint is not None else "")
    return text + (f" ({unit})" if unit else "")


def study_figure_keys(data: dict) -> list[str]:
    """The settings that get a figure: every varied one (the plant alone only when
    nothing else varies: otherwise it is the colours of the others)."""
    varied = data["varied"]
    return [k for k in varied if not (k == "plant.type" and len(varied) > 1)]


def study_figures(study: Study, result: B.Batch) -> dict:
    """One figure per varied setting: each figure of merit against it, the runs
    as points, the median per value as a line (one colour per plant when the
    plant varies). Failed runs are left out (the table lists them)."""
    data = study_figure_data(study, result)
    return dict(iter_study_figures(data, study_figure_keys(data)))


def iter_study_figures(data: dict, keys: list[str], reuse: bool = False):
    """(file stem, figure) of study_figures for the settings `keys`, one at a time.
    reuse: a figure over a numeric setting after one over another is the last
    Figure drawn again, its axes, scales and tick artists kept (most of what a
    figure costs), for a caller that saves each before the next; the same bytes
    as drawn afresh (tests/test_figworker.py)."""
    from matplotlib.figure import Figure

    from ..viz.plots import PlainLogFormatter

    t = data["table"]
    ok = t[t["status"] == "ok"]
    varied = data["varied"]
    by_plant = "plant.type" in varied
    groups = sorted(ok["plant.type"].unique()) if by_plant else [None]
    last_numeric, fig, axes = False, None, []
    for key in keys:
        foms = data["foms"]
        numeric = np.issubdtype(np.asarray(ok[key]).dtype, np.number) if len(ok) else False
        again = reuse and numeric and last_numeric
        last_numeric = numeric
        if again and fig is not None:
            for ax in axes:
                for line in list(ax.lines):
                    line.remove()
                if ax.get_legend() is not None:
                    ax.get_legend().remove()
        else:
            fig = Figure(figsize=(5.2 * len(foms), 3.8))
            axes = fig.subplots(1, len(foms), squeeze=False)[0]
        for ax, fom in zip(axes, foms):
            for gi, g in enumerate(groups):
                sub = ok if g is None or key == "plant.type" else ok[ok["plant.type"] == g]
                if not len(sub):
                    continue
                x = sub[key].to_numpy()
                y = sub[fom].to_numpy(dtype=float)
                color = f"C{gi}"
                label = g if g is not None and key != "plant.type" else None
                if numeric:
                    ax.plot(x, y, ".", color=color, alpha=0.35, ms=4)
                    xs = np.unique(x)
                    if len(xs) <= 30:
                        med = [np.median(y[x == v]) for v in xs]
                        ax.plot(xs, med, "-o", color=color, lw=1.4, ms=4, label=label)
                    elif label:
                        ax.plot([], [], ".", color=color, label=label)
                else:
                    cats = sorted(set(map(str, x)))
                    pos = np.array([cats.index(str(v)) for v in x])
                    ax.plot(pos, y, ".", color=color, alpha=0.35)
                    ax.plot(
                        range(len(cats)),
                        [np.median(y[pos == k]) for k in range(len(cats))],
                        "o",
                        color=color,
                        label=label,
                    )
                    ax.set_xticks(range(len(cats)), cats)
            if again:  # the same figure of merit: its scale, formatters and label are set
                ax.relim()
                ax.autoscale_view()
            elif (ok[fom] > 0).any():
                ax.set_yscale("log")
                # matplotlib's labels (10⁻³) in plain text: mathtext was most of the drawing time.
                ax.yaxis.set_major_formatter(PlainLogFormatter())
                ax.yaxis.set_minor_formatter(PlainLogFormatter(labelOnlyBase=False))
            ax.set_xlabel(key)
            if not again:
                ax.set_ylabel(fom_label(fom, data.get("revolute", [])))
                ax.grid(True, lw=0.3, alpha=0.6)
            if by_plant and key != "plant.type":
                ax.legend(fontsize=8)
        failed = int((t["status"] != "ok").sum())
        fig.suptitle(
            f"{data['name']}: {len(ok)} runs" + (f" ({failed} not ok, left out)" if failed else ""), fontsize=11
        )
        # Fixed margins in inches (room for log-scale tick labels and the axis
        # labels): tight_layout measured every tick label first, most of a figure's cost.
        w, h = fig.get_size_inches()
        cols = len(foms)
        axes_w = (w - 0.95 - 0.85 * (cols - 1)) / cols
        fig.subplots_adjust(left=0.8 / w, right=1 - 0.15 / w, bottom=0.6 / h, top=1 - 0.45 / h, wspace=0.85 / axes_w)
        yield study_figure_stem(key), fig


def _draw_study_figures(data: dict, keys: list[str], out: Path, dpi: int) -> list[Path]:
    """The study figures' PNG files: dealt out among the command's drawing
    processes if it started any (lwrsim.viz.figworker), none left to this one,
    which then never imports matplotlib (a second or more after the runs);
    drawn here otherwise, or where a process could not take its share or died."""
    worker = figworker.current()
    count = min(worker.processes, len(keys)) if worker is not None else 0
    shares = [keys[i::count] for i in range(count)]
    target = "lwrsim.study.studyfile:write_study_figures"
    taken = worker.submit_calls(target, [(data, s, out, dpi) for s in shares]) if worker is not None else 0
    mine = [k for s in shares[taken:] for k in s] if shares else keys
    if mine:
        write_study_figures(data, mine, out, dpi)
    if taken and worker is not None and not worker.wait():
        write_study_figures(data, [k for s in shares[:taken] for k in s], out, dpi)
    return [out / f"{study_figure_stem(k)}.png" for k in keys]


def study_figure_stem(key: str) -> str:
    """The file stem of the study figure for the setting `key`."""
    return f"fom_vs_{key.replace('.', '_')}"


def write_study_figures(data: dict, keys: list[str], out: Path, dpi: int) -> list[Path]:
    """PNG files of the study figures for `keys` in `out`."""
    from ..output.result import _atomic_write

    written = []
    for name, fig in iter_study_figures(data, keys, reuse=True):
        path = Path(out) / f"{name}.png"
        _atomic_write(path, lambda tmp, f=fig: f.savefig(tmp, format="png", dpi=dpi))
        written.append(path)
    return written
