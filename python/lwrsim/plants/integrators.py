"""MuJoCo's integrators: the names lwrsim takes (case-insensitive) and MuJoCo's
spelling of each. Apart from the MJCF writer so that a scenario check can list
them without importing MuJoCo."""

from __future__ import annotations

INTEGRATORS = {"euler": "Euler", "rk4": "RK4", "implicit": "implicit", "implicitfast": "implicitfast"}
DEFAULT_INTEGRATOR = "implicitfast"
