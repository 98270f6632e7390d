"""Scenario files → checked scenarios.

A scenario is one experiment: the robot, the plant that simulates it, the timing,
the reference, the controller, an optional model error and what to write. It is
TOML (docs/scenario-file.md); every field is checked and every default is filled
in, so the resolved scenario written with each run reproduces it exactly.

One job to a module: `scenario` (the Scenario: load, with_settings, its robots),
`check` (a document checked as a whole), `section` (reading one table), the
sections' checks (`plant`, `reference`, `controller`, `extras`), `stability` (the
sampled-loop gain check), `files` (where scenario and robot files are found) and
`errors` (ScenarioError).
"""

from __future__ import annotations

from .controller import CONTROLLER_FIELDS, CONTROLLER_KINDS, CONTROLLERS, FRICTION_COMPENSATION
from .errors import ScenarioError
from .extras import VELOCITY_ESTIMATES, WRENCH_PROFILES
from .files import builtin_scenarios
from .plant import INTEGRATORS, PLANTS
from .reference import CARTESIAN_FIELDS, ORIENTATION_MODES, REFERENCES
from .scenario import Scenario
from .stability import ctc_spectral_radius, hold_gain, pid_spectral_radius

__all__ = [
    "CARTESIAN_FIELDS",
    "CONTROLLERS",
    "CONTROLLER_FIELDS",
    "CONTROLLER_KINDS",
    "FRICTION_COMPENSATION",
    "INTEGRATORS",
    "ORIENTATION_MODES",
    "PLANTS",
    "REFERENCES",
    "VELOCITY_ESTIMATES",
    "WRENCH_PROFILES",
    "Scenario",
    "ScenarioError",
    "builtin_scenarios",
    "ctc_spectral_radius",
    "hold_gain",
    "pid_spectral_radius",
]
