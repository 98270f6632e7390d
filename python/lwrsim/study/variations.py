"""The variations of a study: a grid of settings (`grid`) and seeded Monte Carlo
draws (`monte_carlo`) of the distributions `uniform`, `normal`, `choice`,
`link_scale` (one factor per link on its inertial parameters) and `identified`
(an identification's uncertainty). Each variation is a dict of settings, checked
when the study resolves it (`batches.py`)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import LwrsimError
from ..model.robot import Robot
from ..scenario import Scenario

# The most runs one study may hold (a grid of 10^9 is refused before anything runs).
MAX_RUNS = 1_000_000
# Prefixes of the robot-parameter keys: whose robot they change.
PARAM_PREFIXES = {"model": "the controller's model", "plant_robot": "the plant's robot"}


class BatchError(LwrsimError, ValueError):
    """A study refused before any run: names the variation, the key and the limit."""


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
        raise BatchError(
            f"grid: {' x '.join(f'{k} ({s})' for k, s in sizes.items())} = {total} runs, "
            f"more than the limit of {MAX_RUNS} runs per study"
        )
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
            raise BatchError(
                f"monte_carlo: '{key}': expected a distribution (uniform, normal, choice, "
                f"link_scale, identified), got {dist!r}"
            )
        if dist.kind in ("link_scale", "identified") and key not in PARAM_PREFIXES:
            raise BatchError(
                f"monte_carlo: '{key}': {dist.kind} draws a robot's parameters: use the key "
                f"{' or '.join(repr(p) for p in PARAM_PREFIXES)}"
            )
        names = dist.columns(key, None)
        if dist.kind == "identified":
            names = [f"{key}.{c}" for c in dist.args[0]]
        values = dist.draw(rng, int(n))
        for j, name in enumerate(names):
            cols[name] = values[:, j]
    return [{k: _plain(v[i]) for k, v in cols.items()} for i in range(int(n))]
