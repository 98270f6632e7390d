"""Payloads and external wrenches of a scenario (docs/scenario-file.md).

A payload is a rigid body fixed to the tool: mass m, centre of mass c and
inertia I_c about it, both in the tool frame. The plant carries it: its last
link's standard parameters become those of the link and the payload together,
exactly (the inertia moved to frame n and to its origin by the parallel-axis
rule). The controller's model carries it too unless ``payload.in_model = false``.
On MuJoCo the payload is its own body welded to the last link, so MuJoCo adds
the inertias itself.

External wrenches are evaluated in the plants (the analytic plant in the core,
crates/lwrsim-core/src/load.rs; MuJoCo through ``xfrc_applied``): here they are
only converted to the form the plants take.
"""

from __future__ import annotations

import numpy as np

from .. import _core
from .robot import Robot


def inertia_matrix(six) -> np.ndarray:
    """[Ixx, Iyy, Izz, Ixy, Ixz, Iyz] → the symmetric 3 × 3 tensor."""
    xx, yy, zz, xy, xz, yz = (float(v) for v in six)
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def inertia_problem(six) -> str | None:
    """Why an inertia about a centre of mass is not physical, or None (zero, a
    point mass, is allowed)."""
    ev = np.linalg.eigvalsh(inertia_matrix(six))
    scale = max(abs(ev).max(), 1e-300)
    if ev[0] < -1e-12 * scale:
        return f"not positive semi-definite (principal moments {np.array2string(ev, precision=6)} kg*m^2)"
    if min(ev.sum() - 2 * ev[k] for k in range(3)) < -1e-12 * scale:
        return f"violates the triangle inequality (principal moments {np.array2string(ev, precision=6)} kg*m^2)"
    return None


def payload_in_last_frame(robot: Robot, payload: dict) -> tuple[float, np.ndarray, np.ndarray]:
    """(m, c, I_c) of the payload in the last link's frame n."""
    tool = robot.tool
    rot, pos = tool[:3, :3], tool[:3, 3]
    c = pos + rot @ np.asarray(payload.get("com", [0.0, 0.0, 0.0]), dtype=float)
    i_c = rot @ inertia_matrix(payload.get("inertia", [0.0] * 6)) @ rot.T
    return float(payload["mass"]), c, i_c


def payload_increment(robot: Robot, payload: dict) -> np.ndarray:
    """What the payload adds to the robot's standard parameters (the core's exact
    merge into the last link; zero elsewhere)."""
    m = float(payload["mass"])
    com = np.asarray(payload.get("com", [0.0, 0.0, 0.0]), dtype=float)
    return robot.payload_increment(m, com, inertia_matrix(payload.get("inertia", [0.0] * 6)))


def with_payload(robot: Robot, payload: dict | None) -> Robot:
    """The robot whose last link carries the payload (None: the robot itself)."""
    if not payload:
        return robot
    return robot.with_parameters(robot.parameters() + payload_increment(robot, payload), check_consistency=False)


def core_wrenches(items: list | None) -> list[dict]:
    """The scenario's [[external_wrench]] tables in the plants' form: body "tool"
    or a 0-based link index."""
    out = []
    for w in items or []:
        profile = w.get("profile", _core.NAMES["profile"][0])
        body = "tool" if w.get("link", "tool") == "tool" else int(w["link"]) - 1
        out.append(
            {
                "body": body,
                "point": list(w.get("point", [0.0] * 3)),
                "force": list(w.get("force", [0.0] * 3)),
                "moment": list(w.get("moment", [0.0] * 3)),
                "profile": profile,
                **{k: w[k] for k in _core.WRENCH_PROFILE_FIELDS[profile] if k in w},
            }
        )
    return out
