"""The arm's joint frames over a run, from the MDH table (the DGM link by link),
for drawing the arm: origins of the base, frames 1..n and the tool point."""

from __future__ import annotations

import numpy as np


def frame_origins(robot, q: np.ndarray) -> np.ndarray:
    """(N, n + 2, 3) world positions: frame 0 (base), frames 1..n, tool point,
    for the N joint vectors q (N, n). Vectorised over samples."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    n_s = len(q)
    mdh = robot.mdh
    t = np.broadcast_to(robot.base, (n_s, 4, 4)).copy()
    out = np.empty((n_s, robot.dof + 2, 3))
    out[:, 0] = t[:, :3, 3]
    for j, (sigma, alpha, d, theta0, r) in enumerate(mdh):
        theta = np.full(n_s, theta0) + (q[:, j] if sigma == 0 else 0.0)
        rr = np.full(n_s, r) + (q[:, j] if sigma == 1 else 0.0)
        ca, sa = np.cos(alpha), np.sin(alpha)
        ct, st = np.cos(theta), np.sin(theta)
        a = np.zeros((n_s, 4, 4))
        a[:, 0, 0], a[:, 0, 1], a[:, 0, 3] = ct, -st, d
        a[:, 1, 0], a[:, 1, 1], a[:, 1, 2], a[:, 1, 3] = ca * st, ca * ct, -sa, -rr * sa
        a[:, 2, 0], a[:, 2, 1], a[:, 2, 2], a[:, 2, 3] = sa * st, sa * ct, ca, rr * ca
        a[:, 3, 3] = 1.0
        t = t @ a
        out[:, j + 1] = t[:, :3, 3]
    out[:, -1] = (t @ robot.tool)[:, :3, 3]
    return out


def sample_times(t: np.ndarray, fps: float, speed: float = 1.0) -> np.ndarray:
    """Indices of the samples shown at `fps` frames per second of video, the run
    played `speed` times faster than real time (the nearest sample at or before)."""
    duration = float(t[-1] - t[0])
    n_frames = max(int(np.floor(duration / speed * fps + 1e-9)) + 1, 1)
    times = t[0] + np.arange(n_frames) * speed / fps
    return np.clip(np.searchsorted(t, times + 1e-12, side="right") - 1, 0, len(t) - 1)


def relative_rotvec(t, t0: float, *poses: np.ndarray) -> list[np.ndarray]:
    """Poses (N, 6: x y z and Bryant angles) with the angles replaced by the
    rotation vector of R R₀ᵀ (rad, world frame), R₀ the first pose's orientation
    at time t0 (the start of a Cartesian motion): continuous where Bryant
    angles jump (θ2 through ±90°, wrapping at ±180°)."""
    from scipy.spatial.transform import Rotation

    # Bryant angles are Rot(x) Rot(y) Rot(z): scipy's intrinsic "XYZ".
    k0 = min(int(np.searchsorted(t, t0)), len(t) - 1)
    r0_inv = Rotation.from_euler("XYZ", poses[0][k0, 3:]).inv()
    return [np.hstack([p[:, :3], (Rotation.from_euler("XYZ", p[:, 3:]) * r0_inv).as_rotvec()]) for p in poses]
