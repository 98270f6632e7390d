"""Simulated recordings with a known truth, for the identification tests and
benchmarks: one robot (the a-priori LWR with every link's inertial parameters
scaled by 0.8-1.25, other friction and offsets), a slow periodic motion and
the same path twice as fast (twice the speeds, four times the accelerations),
link-side torques of the truth's IDM plus sensor noise (Gaussian, a level per
joint like the real LWR's residuals, low-pass filtered at 8 Hz like its
torque sensors), sampled at 100 Hz."""

from __future__ import annotations

import numpy as np

import lwrsim
from lwrsim.identification.excitation import FourierTrajectory
from lwrsim.identification.procedure import Measurements

P = lwrsim.PARAM_NAMES
NOISE = np.array([0.10, 0.10, 0.06, 0.10, 0.10, 0.07, 0.04])  # N·m, before the filter
RATE = 100.0  # Hz
CUTOFF = 8.0  # Hz, the torque filter (first order)


def truth_robot(apriori: lwrsim.Robot, seed: int = 7) -> lwrsim.Robot:
    rng = np.random.default_rng(seed)
    chi = apriori.parameters().reshape(apriori.dof, 17).copy()
    for j in range(apriori.dof):
        chi[j, 4:14] *= rng.uniform(0.8, 1.25)
        chi[j, P.index("Fvl")] = rng.uniform(0.0, 0.6)
        chi[j, P.index("Fcl")] = rng.uniform(0.1, 1.0)
        chi[j, P.index("offl")] = rng.uniform(-0.8, 0.8)
    return apriori.with_parameters(chi.ravel())


def slow_motion(
    robot: lwrsim.Robot, seed: int = 11, period: float = 12.5, harmonics: int = 3, speed: float = 0.5
) -> FourierTrajectory:
    """A periodic motion like the real recording's: each joint's fundamental
    with smaller harmonics, peak speed `speed` rad/s, positions inside the
    limits (the middle 70 % of each range)."""
    rng = np.random.default_rng(seed)
    n = robot.dof
    decay = 0.5 ** np.arange(harmonics)
    a = rng.normal(size=(n, harmonics)) * decay
    b = rng.normal(size=(n, harmonics)) * decay
    t = np.linspace(0.0, period, 2001)
    traj = FourierTrajectory(period, a, b, np.zeros(n))
    _, qd, _ = traj.sample(t)
    a *= speed / np.abs(qd).max(axis=0)[:, None]
    b *= speed / np.abs(qd).max(axis=0)[:, None]
    q = FourierTrajectory(period, a, b, np.zeros(n)).sample(t)[0]
    half = 0.35 * (robot.q_max - robot.q_min)
    amp = np.abs(q).max(axis=0)
    shrink = np.minimum(1.0, half / amp)
    a *= shrink[:, None]
    b *= shrink[:, None]
    return FourierTrajectory(period, a, b, 0.5 * (robot.q_max + robot.q_min), periods=2)


def faster(traj: FourierTrajectory, factor: float = 2.0) -> FourierTrajectory:
    """The same path `factor` times as fast."""
    return FourierTrajectory(traj.period / factor, traj.a * factor, traj.b * factor, traj.q0, traj.periods)


def _lowpass(x: np.ndarray) -> np.ndarray:
    alpha = 1.0 - np.exp(-2 * np.pi * CUTOFF / RATE)
    y = np.empty_like(x)
    acc = x[0] * 0.0
    for k in range(len(x)):
        acc = acc + alpha * (x[k] - acc)
        y[k] = acc
    return y


def record(truth: lwrsim.Robot, traj: FourierTrajectory, seed: int) -> tuple[Measurements, np.ndarray]:
    """(measurements, the noise added): the truth's link-side torques plus filtered noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, traj.duration, 1.0 / RATE)
    q, qd, qdd = traj.sample(t)
    tau = truth.idm_batch(q, qd, qdd, side="link")
    # White noise scaled so that after the filter its RMS is NOISE.
    white = rng.normal(size=(len(t) + 200, truth.dof))
    noise = _lowpass(white)[200:]
    noise *= NOISE / noise.std(axis=0)
    return Measurements(t, q, qd, qdd, tau + noise, source=f"simulated (seed {seed})"), noise


def recordings(apriori: lwrsim.Robot):
    """(truth, slow recording, fast recording, fast noise)."""
    truth = truth_robot(apriori)
    slow = slow_motion(apriori)
    slow_rec, _ = record(truth, slow, seed=1)
    fast_rec, fast_noise = record(truth, faster(slow), seed=2)
    return truth, slow_rec, fast_rec, fast_noise
