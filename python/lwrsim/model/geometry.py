"""Inverse geometric model and Cartesian motion (docs/model.md §12–§14).

>>> q, report = robot.igm([0.4, 0.1, 0.5, 0, 3.14, 0], q_seed)   # X = (p, Bryant angles)
>>> traj = CartesianTrajectory(poses, kv, ka, orientation="geodesic")
>>> ref = CartesianReference(robot, traj, q_seed)
>>> ref.sample(ts)["q"]                                             # q_d at every ts
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np

from .. import _core
from .._core import CartesianReference, CartesianTrajectory, IgmError
from ..errors import UsageError

__all__ = ["IgmError", "IgmReport", "CartesianTrajectory", "CartesianReference", "igm", "reach"]


class IgmReport(NamedTuple):
    """How a solve went: iterations (all attempts), restarts used, residuals at
    the returned q (m, rad), estimated smallest singular value of J there.
    (A named tuple: built at every solve, so it must be cheap.)"""

    success: bool
    reason: str
    iterations: int
    restarts: int
    residual_p: float
    residual_o: float
    sigma_min: float


def default_seed(robot) -> np.ndarray:
    """Where the IGM starts when no seed is given: out of the stretched singular
    q = 0, the 4th joint (the LWR's elbow) at +0.5 rad and the 6th (its wrist) at
    -0.5 rad, the rest 0, clipped to the joint limits."""
    seed = np.zeros(robot.dof)
    seed[3:4], seed[5:6] = 0.5, -0.5
    return np.clip(seed, robot.q_min, robot.q_max)


def igm(
    robot,
    target,
    q_seed=None,
    *,
    tol_p: float | None = None,
    tol_o: float | None = None,
    max_iter: int | None = None,
    damping: float | None = None,
    sigma_threshold: float | None = None,
    null_gain: float | None = None,
    objective: Literal["seed", "limits"] | None = None,
    restarts: int | None = None,
) -> tuple[np.ndarray, IgmReport]:
    """Joint values reaching `target` (4x4 world -> tool, or X = (x, y, z, θ1, θ2, θ3)),
    nearest `q_seed` in the null space (objective="seed") or mid-range
    (objective="limits"); no seed: `default_seed(robot)`. A setting left None takes the core's default
    (``_core.IGM_DEFAULTS``, docs/model.md §13). Raises IgmError (a ValueError)
    with the pose, the residual reached and the reason when there is no valid solution."""
    target = _real("target", target)
    q_seed = default_seed(robot) if q_seed is None else _real("q_seed", q_seed)
    if target.shape == (4, 4) and not np.array_equal(target[3], [0.0, 0.0, 0.0, 1.0]):
        raise UsageError(f"target: a 4x4 transform's last row must be [0 0 0 1], got {target[3].tolist()}")
    for name, v, lo in (("max_iter", max_iter, 0), ("restarts", restarts, 0)):
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= 1_000_000:
            raise UsageError(f"{name}: expected an integer in [{lo}, 1000000], got {v!r}")
    q, rep = _core.igm(
        robot,
        target,
        q_seed,
        tol_p=tol_p,
        tol_o=tol_o,
        max_iter=max_iter,
        damping=damping,
        sigma_threshold=sigma_threshold,
        null_gain=null_gain,
        objective=objective,
        restarts=restarts,
    )
    return q, IgmReport(**rep)


def _real(name: str, x) -> np.ndarray:
    """x as a float array; complex input is refused, not truncated to its real part."""
    a = np.asarray(x)
    if np.iscomplexobj(a):
        raise UsageError(f"{name}: expected real numbers, got a complex array")
    return a.astype(float, copy=False)


def reach(robot) -> tuple[np.ndarray, float]:
    """Centre (world frame) and radius of a ball holding every reachable tool
    position (0.79 m about the shoulder for the LWR, plus the tool offset)."""
    return _core.reach(robot)
