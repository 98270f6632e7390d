"""Cartesian tracking read from a run's log: the desired tool pose, the pose errors,
the joint errors per phase, and what the reference says of itself."""

from __future__ import annotations

import numpy as np

from .._core import rotation_to_bryant
from ..model.robot import Robot
from ..scenario import Scenario


def reference_summary(scenario: Scenario, robot: Robot, reference) -> dict:
    kind = scenario["reference"]["type"]
    if kind == "joint":
        return {
            "type": kind,
            "duration": float(reference.duration),
            "segment_durations": [float(x) for x in reference.segment_durations],
            "limiting_joints": [robot.joint_names[j] if j >= 0 else None for j in reference.limiting_joints],
            "limiting_kinds": list(reference.limiting_kinds),
        }
    if kind == "fourier":
        return {
            "type": kind,
            "duration": float(reference.duration),
            "period": float(reference.period),
            "segment_durations": [float(reference.period)] * reference.periods,
            "limiting_joints": [None] * reference.periods,
            "limiting_kinds": ["period"] * reference.periods,
        }
    seg = reference.trajectory.segment_times()
    return {
        "type": kind,
        "duration": float(reference.duration),
        "cartesian_start": float(reference.cartesian_start),
        "q_start": reference.q_start.tolist(),
        "segment_durations": [float(x) for x in seg[:, 1]],
    }


def desired_pose(robot: Robot, reference, t: np.ndarray, q_d: np.ndarray, cart: dict | None = None) -> np.ndarray:
    """X_d (N, 6) of a Cartesian reference: the Cartesian law in its phase; before
    it, during the joint approach, the pose the approach asks for, DGM(q_d). The
    one definition for a run and for `reference` alone."""
    if cart is None:
        cart = reference.trajectory.sample(np.clip(t - reference.cartesian_start, 0.0, None))
    x_d = np.array(cart["x"], dtype=float)
    for k in np.nonzero(t < reference.cartesian_start)[0]:
        x_d[k] = robot.pose(q_d[k])
    return x_d


def phase_errors(arrays: dict, robot: Robot, t0: float) -> dict:
    """Joint errors per phase of a Cartesian run: the joint approach [0, t0) and the
    Cartesian motion from t0. An error the Cartesian phase inherits from the
    approach (joints that were to stay still and crept) shows in both."""
    t = arrays["t"]
    out = {}
    for name, mask in (("approach", t < t0), ("cartesian", t >= t0)):
        if not mask.any():
            continue
        e = np.abs(arrays["e"][mask])
        out[name] = {
            "start": float(t[mask][0]),
            "end": float(t[mask][-1]),
            "max_position_error": {j: float(e[:, k].max()) for k, j in enumerate(robot.joint_names)},
            "max_velocity_error": float(np.abs(arrays["ed"][mask]).max()),
        }
    return out


def cartesian_tracking(robot: Robot, reference, arrays: dict) -> tuple[dict, dict]:
    """X_d and X = DGM(q) over the run, the pose error, and the Cartesian errors and
    IGM statistics of the Cartesian phase. Computed afresh from the logged q and
    q_d (not from the reference's own bookkeeping)."""
    from scipy.spatial.transform import Rotation

    t = arrays["t"]
    t0 = reference.cartesian_start
    cart = reference.trajectory.sample(np.clip(t - t0, 0.0, None))
    n_s = len(t)
    tf = np.empty((n_s, 4, 4))
    tf_d = np.empty((n_s, 4, 4))
    jac = np.empty((n_s, 6, robot.dof))
    for k in range(n_s):
        tf[k] = robot.dgm(arrays["q"][k])
        tf_d[k] = robot.dgm(arrays["q_d"][k])
        jac[k] = robot.jacobian(arrays["q_d"][k])
    phase = t >= t0
    # Desired pose: the Cartesian law in its phase; before it, the joint approach's DGM.
    p_d = np.where(phase[:, None], cart["p"], tf_d[:, :3, 3])
    rot_d = np.where(phase[:, None, None], cart["rotation"], tf_d[:, :3, :3])

    def bryant(rot):
        return np.array([rotation_to_bryant(r) for r in rot])

    x_d = desired_pose(robot, reference, t, arrays["q_d"], cart)
    # Measured Bryant angles unwrapped next to the desired ones (same rotation, no 2π jumps).
    th = bryant(tf[:, :3, :3])
    th = x_d[:, 3:] + np.angle(np.exp(1j * (th - x_d[:, 3:])))
    x = np.hstack([tf[:, :3, 3], th])
    # Pose error: position, and the rotation vector of R_d Rᵀ (world frame).
    rot_err = Rotation.from_matrix(rot_d @ np.transpose(tf[:, :3, :3], (0, 2, 1))).as_rotvec()
    x_err = np.hstack([p_d - tf[:, :3, 3], rot_err])
    res_o = np.linalg.norm(Rotation.from_matrix(rot_d @ np.transpose(tf_d[:, :3, :3], (0, 2, 1))).as_rotvec(), axis=1)
    res_p = np.linalg.norm(p_d - tf_d[:, :3, 3], axis=1)
    e_p = np.linalg.norm(x_err[:, :3], axis=1)
    e_o = np.linalg.norm(rot_err, axis=1)
    sigma = np.linalg.svd(jac, compute_uv=False)[:, -1]
    dq = np.abs(np.diff(arrays["q_d"], axis=0)).max(axis=1) if n_s > 1 else np.zeros(1)
    if not phase.any():  # a run shorter than the joint approach (timing.duration)
        return {"x_d": x_d, "x": x, "x_err": x_err}, {
            "note": f"the run ends before the Cartesian phase starts at t = {t0:.3f} s: no Cartesian errors",
            "igm": {"min_sigma_whole_run": float(sigma.min()), "max_joint_step_per_sample": float(dq.max())},
        }
    stats = {
        "t_max_position_error": float(t[phase][np.argmax(e_p[phase])]),
        "t_max_orientation_error": float(t[phase][np.argmax(e_o[phase])]),
        "max_position_error": float(e_p[phase].max()),
        "rms_position_error": float(np.sqrt(np.mean(e_p[phase] ** 2))),
        "max_orientation_error": float(e_o[phase].max()),
        "rms_orientation_error": float(np.sqrt(np.mean(e_o[phase] ** 2))),
        "units": "m, rad (orientation error: angle of R_d R^T)",
        "igm": {
            "worst_position_residual": float(res_p[phase].max()),
            "worst_orientation_residual": float(res_o[phase].max()),
            "min_sigma_cartesian_phase": float(sigma[phase].min()),
            "min_sigma_whole_run": float(sigma.min()),
            "max_joint_step_per_sample": float(dq.max()),
        },
    }
    return {"x_d": x_d, "x": x, "x_err": x_err}, stats
