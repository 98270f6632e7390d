"""The [plant] section: the plant kinds, their integrators, and MuJoCo's friction constraint."""

from __future__ import annotations

import math
from typing import Any

from .. import _core
from ..limits import quote
from ..plants.integrators import DEFAULT_INTEGRATOR as MUJOCO_DEFAULT
from ..plants.integrators import INTEGRATORS as MUJOCO_INTEGRATORS
from .section import _Section

PLANTS = ("analytic", "mujoco")


INTEGRATORS = {  # the first of each is the default
    "analytic": tuple(_core.NAMES["integrator"]),  # the core's plant
    "mujoco": (MUJOCO_DEFAULT, *(k for k in MUJOCO_INTEGRATORS if k != MUJOCO_DEFAULT)),
}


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
        if (
            not isinstance(v, list)
            or len(v) not in sizes
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in v)
        ):
            raise sec.error(key, f"expected a list of {' or '.join(map(str, sizes))} finite numbers, got {quote(v)}")
        v = [float(x) for x in v]
        if key == "friction_solref":
            step = (float(ts) if isinstance(ts, (int, float)) else 1e-3) / sec.out["substeps"]
            if v[0] < 2 * step or v[1] <= 0:
                raise sec.error(
                    key, f"time constant must be >= 2 MuJoCo steps ({2 * step:g} s) and the damping ratio > 0, got {v}"
                )
        elif not (0 < v[0] <= v[1] < 1 and v[2] > 0):
            raise sec.error(key, f"expected 0 < d0 <= d_width < 1 and width > 0, got {v}")
        sec.out[key] = v
