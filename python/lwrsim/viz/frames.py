"""What the drawings of a run need: the arm's frame origins (from the core's
DGM), the video frame times, and a continuous orientation."""

from __future__ import annotations

import numpy as np


def frame_origins(robot, q: np.ndarray) -> np.ndarray:
    """(N, n + 2, 3) world positions: frame 0 (base), frames 1..n, tool point,
    for the N joint vectors q (N, n), by the core's DGM (one MDH chain for
    the model, the figures and the replay)."""
    return robot.frame_origins(np.atleast_2d(np.asarray(q, dtype=float)))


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
