"""What the commands share: a scenario command's arguments (--set, --out, --no-figures), the default output folder, numbers printed without negative zeros."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

import numpy as np

from ..scenario import Scenario, ScenarioError


def _clean(a, digits: int = 6):
    """Rounded to what is printed, without negative zeros (-1e-17 prints as 0.000000)."""
    return np.round(np.asarray(a, dtype=float), digits) + 0.0


def _parse_settings(items: list[str]) -> dict:
    """--set key=value pairs; values are read as TOML values (numbers, lists, true),
    anything else as a string."""
    from ..tomlread import tomllib

    out = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ScenarioError(f"--set {item!r}: expected section.field=value, e.g. controller.omega=20")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        out[key.strip()] = value
    return out


def _scenario_args(args, suffix: str) -> tuple[Scenario, Path, dict]:
    """The scenario, the output folder (default runs/NAME{suffix}-TIMESTAMP) and the
    --set / --no-figures overrides of a scenario command."""
    settings = _parse_settings(args.set or [])
    if args.no_figures:
        settings["output.figures"] = False
    if getattr(args, "format", None) == "mat":  # written inside the output, with it or not at all
        settings["output.mat"] = True
    scenario = Scenario.load(args.scenario)
    out = Path(args.out) if args.out else _default_out(scenario.name + suffix)
    return scenario, out, settings


def _default_out(name: str) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{name}-{stamp}"
