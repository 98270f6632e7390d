"""Running a scenario: build the reference, the controller and the plant from a
checked scenario, run the closed loop in the core, and wrap what it logged."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from .._core import rotation_to_bryant
from ..model.robot import Robot
from ..output.result import Result, summarize
from ..output.writer import check_target
from ..protocols import NativePlant
from ..scenario import Scenario, ScenarioError
from . import extras
from .controllers import describe


def as_scenario(scenario: str | Path | Scenario) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else Scenario.load(scenario)


def apply_overrides(scenario: Scenario, plant: str | None = None, settings: dict[str, Any] | None = None) -> Scenario:
    """The scenario with the plant switched and fields overridden. Settings use
    dotted keys ("controller.omega") or, as keyword arguments, double underscores
    (controller__omega)."""
    merged = {k.replace("__", "."): v for k, v in (settings or {}).items()}
    if plant is not None:
        merged["plant.type"] = plant
    return scenario.with_settings(merged) if merged else scenario


def build_reference(scenario: Scenario, robot: Robot):
    ref = scenario["reference"]
    if ref["type"] == "joint":
        return _core.JointTrajectory(np.array(ref["points"]), np.array(ref["kv"]), np.array(ref["ka"]), ref["dwell"])
    if ref["type"] == "fourier":
        from ..identification.excitation import FourierTrajectory

        return FourierTrajectory.from_table(ref).core
    return build_cartesian_reference(scenario, robot)


def build_cartesian_reference(scenario: Scenario, robot: Robot):
    """Joint move from `start` to the IGM solution of the first pose, then the
    Cartesian degree-5 motion tracked through the IGM (docs/model.md §14, §22 scenario 3)."""
    ref = scenario["reference"]
    poses = np.hstack([np.array(ref["positions"]), np.array(ref["orientations"])])
    kv = np.concatenate([ref["kv_linear"], ref["kv_angular"]])
    ka = np.concatenate([ref["ka_linear"], ref["ka_angular"]])
    if ref["orientation"] == "geodesic":  # one limit on the rotation angle
        kv = np.append(kv[:3], min(ref["kv_angular"]))
        ka = np.append(ka[:3], min(ref["ka_angular"]))
    traj = _core.CartesianTrajectory(poses, kv, ka, dwell=ref["dwell"], orientation=ref["orientation"])
    tol = ref["igm_tolerance"]
    return _core.CartesianReference(
        robot, traj, np.array(ref["seed"]), q_from=np.array(ref["start"]),
        kv_joint=np.array(ref["joint_kv"]), ka_joint=np.array(ref["joint_ka"]),
        approach_dwell=ref["approach_dwell"], tol_p=tol, tol_o=tol,
        damping=ref["igm_damping"], sigma_threshold=ref["igm_sigma_threshold"],
    )


def sample_times(duration: float, ts: float, robot: Robot) -> np.ndarray:
    """0, ts, ..., floor(duration / ts) ts: counted by the core's checked rule (a
    ScenarioError naming the field when the count is not finite or over the limit),
    before anything of that size is allocated."""
    try:
        count = _core.sample_count(float(duration), float(ts), robot.dof)
    except _core.LimitError as e:
        raise ScenarioError(f"the run lasts {duration:.6g} s (the reference and timing.settle, or timing.duration): "
                            f"{e}") from None
    return np.arange(count) * ts


def check_joint_rates(robot: Robot, reference, ts: float) -> None:
    """A Cartesian path can ask more joint velocity than the robot has (near a
    singularity above all): refuse it before running, naming the time and joint."""
    t = sample_times(reference.duration, ts, robot)
    qd = reference.sample(t)["qd"]
    ratio = np.abs(qd) / robot.qd_max
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    if ratio[k, j] > 1.0:
        raise ScenarioError(
            f"the Cartesian reference asks joint {j + 1} ({robot.joint_names[j]}) for {qd[k, j]:.3f} rad/s at "
            f"t = {t[k]:.3f} s, beyond its velocity limit {robot.qd_max[j]:.3f} rad/s: slow the motion "
            f"(reference.kv_linear, kv_angular) or move the path away from singular poses"
        )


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
        return {"type": kind, "duration": float(reference.duration), "period": float(reference.period),
                "segment_durations": [float(reference.period)] * reference.periods,
                "limiting_joints": [None] * reference.periods, "limiting_kinds": ["period"] * reference.periods}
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
            "start": float(t[mask][0]), "end": float(t[mask][-1]),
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


def build_controller(scenario: Scenario, plant_robot: Robot, user=None):
    c = scenario["controller"]
    n = plant_robot.dof
    model = extras.controller_model(scenario, plant_robot)
    if user is not None or c["type"] == "python":
        return extras.python_controller(scenario, model, user)
    if c["type"] == "pid":
        return _core.Pid(
            np.array(c["kp"]), np.array(c["ki"]), np.array(c["kd"]), fc=c["fc"],
            i_max=np.array(c["i_max"]) if "i_max" in c else None,
            gravity_model=model if c["gravity_compensation"] else None,
        )
    if "omega" in c:
        kp, kv = _core.gains_from_omega(np.array(c["omega"], dtype=float), np.array(c["zeta"], dtype=float))
    else:
        kp, kv = np.array(c["kp"]), np.array(c["kv"])
    assert kp.shape == (n,)
    return _core.ComputedTorque(model, kp, kv, friction=c["friction"])


def _check_rk4_substeps(scenario: Scenario, plant, ts: float) -> None:
    """RK4 on the regularised friction tanh(q̇/ε) is explicit: with too few
    sub-steps it chatters and blows up. Refuse that before running."""
    ref = scenario["reference"]
    configs = ref["points"] if ref["type"] == "joint" else [ref["start"], ref["seed"]] if ref["type"] == "cartesian" \
        else build_reference(scenario, plant.robot).sample(np.linspace(0.0, ref["period"], 10))[0]
    needed = max(plant.rk4_substeps_needed(ts, np.array(q)) for q in configs)
    if scenario["plant"]["substeps"] < needed:
        raise ScenarioError(
            f"{scenario.source}: field 'plant.substeps': the rk4 integrator with friction_epsilon = "
            f"{scenario['plant']['friction_epsilon']:g} needs at least {needed} sub-steps per period of {ts:g} s "
            f"to stay stable on this robot's friction (got {scenario['plant']['substeps']}): raise plant.substeps "
            f"or plant.friction_epsilon, or use the time_stepping integrator"
        )


def build_plant(scenario: Scenario, robot: Robot):
    p = scenario["plant"]
    ts = scenario["timing"]["ts"]
    if p["type"] == "analytic":
        plant = _core.AnalyticPlant(extras.plant_robot(scenario, robot), integrator=p["integrator"],
                                    substeps=p["substeps"], friction_epsilon=p["friction_epsilon"])
        extras.add_wrenches(scenario, plant)
        if p["integrator"] == "rk4":
            _check_rk4_substeps(scenario, plant, ts)
        return plant
    from ..plants.mujoco import MujocoPlant

    return MujocoPlant(robot, timestep=ts / p["substeps"], integrator=p["integrator"],
                       substeps=p["substeps"], friction=p["friction"],
                       friction_solref=p.get("friction_solref"), friction_solimp=p.get("friction_solimp"),
                       **extras.mujoco_loads(scenario))


# The references the core holds itself (a batch runs them on its pool).
CORE_REFERENCES = (_core.JointTrajectory, _core.CartesianReference, _core.FourierTrajectory)


@dataclass
class RunPlan:
    """Everything one run is, built from a checked scenario by `plan_run`: the one
    description that `lwrsim.run` and every run of `lwrsim.batch` (local or Ray,
    `lwrsim sweep`, `lwrsim compare`) hand to the core, so that a run is the same
    run whichever way it came in."""

    scenario: Scenario
    robot: Robot  # the scenario's robot, before any payload
    reference: Any  # JointTrajectory | CartesianReference | FourierTrajectory
    controller: Any  # Pid | ComputedTorque | a controller written in Python, wrapped
    plant: Any  # AnalyticPlant | MujocoPlant | None (MuJoCo, left to a batch's pool)
    ts: float
    duration: float
    delay_samples: int
    sensors: dict | None  # the core's sensor settings (None: exact measurements)
    model_chi: np.ndarray | None  # the computed-torque model's parameters before any payload
    model_payload: bool  # whether the payload is merged into the controller's model
    payload_increment: np.ndarray | None  # what the payload adds to a robot's parameters
    extra: dict  # what the summary says of the run besides its figures
    user_controller: Any = None  # a controller handed over as a Python object (not named by the scenario)

    @property
    def in_core_batch(self) -> bool:
        """Whether every part is the core's own (a batch then runs it on its pool);
        a run with a part written in Python runs on the calling thread, alone."""
        return (isinstance(self.reference, CORE_REFERENCES)
                and isinstance(self.controller, (_core.Pid, _core.ComputedTorque)))

    def core_spec(self, model_parameters=None, plant_parameters=None) -> _core.RunSpec:
        """The run as the core's batch takes it (plant None: a plant of the MuJoCo pool)."""
        plant = self.plant if isinstance(self.plant, _core.AnalyticPlant) else None
        return _core.RunSpec(reference=self.reference, controller=self.controller, plant=plant, ts=self.ts,
                             duration=self.duration, delay_samples=self.delay_samples, sensors=self.sensors,
                             model_parameters=model_parameters, plant_parameters=plant_parameters)

    def simulate(self, plant=None, progress=None) -> dict:
        """The run's loop in the core, on this thread (plant: another plant of the
        same run, e.g. one rebuilt on a study's parameters)."""
        plant = self.plant if plant is None else plant
        # The MuJoCo plant steps from Rust through MuJoCo's C API (no Python call per step).
        stepped = plant.native() if isinstance(plant, NativePlant) else plant
        return dict(_core.simulate(self.reference, self.controller, stepped, self.ts, self.duration,
                                   delay_samples=self.delay_samples, sensors=self.sensors, progress=progress))


def payload_increment(scenario: Scenario, robot: Robot) -> np.ndarray | None:
    """What the scenario's payload adds to `robot`'s parameters (None: no payload)."""
    from ..model.loads import payload_increment as increment

    payload = scenario.resolved.get("payload")
    return increment(robot, payload) if payload else None


def plan_run(sc: Scenario, user_controller=None, build_mujoco: bool = True) -> RunPlan:
    """The one builder of a run: the reference, the controller and the plant from
    a checked scenario, with its timing, sensors and loads (build_mujoco=False
    leaves the MuJoCo plant to a batch's pool)."""
    robot = sc.robot()
    reference = build_reference(sc, robot)
    timing = sc["timing"]
    duration = timing.get("duration", reference.duration + timing["settle"])
    sample_times(duration, timing["ts"], robot)
    if sc["reference"]["type"] == "cartesian":
        check_joint_rates(robot, reference, timing["ts"])
    controller = build_controller(sc, robot, user_controller)
    p = sc["plant"]
    plant = build_plant(sc, robot) if p["type"] == "analytic" or build_mujoco else None
    payload = sc.resolved.get("payload")
    model_payload = bool(payload and payload["in_model"])
    model_chi = (sc.controller_model(robot).parameters()
                 if isinstance(controller, _core.ComputedTorque) else None)
    extra = {
        "scenario": sc.name,
        "plant": p["type"],
        "controller": extras.controller_name(sc, user_controller),
        "reference": reference_summary(sc, robot, reference),
    }
    return RunPlan(sc, robot, reference, controller, plant, float(timing["ts"]), float(duration),
                   int(timing["delay_samples"]), extras.core_sensors(sc, robot), model_chi, model_payload,
                   payload_increment(sc, robot), extra, user_controller)


def run_plan(scenario: str | Path | Scenario, plant: str | None = None, controller=None,
             **settings: Any) -> RunPlan:
    """The RunPlan of a scenario with the same arguments as `run` (nothing run):
    the reference, controller and plant objects the core would be given."""
    return plan_run(apply_overrides(as_scenario(scenario), plant, settings), controller)


def finish_run(plan: RunPlan, log: dict, wall: float, extra: dict | None = None,
               cartesian: bool = True) -> Result:
    """A run's Result from its log: the Cartesian errors recomputed from the logged
    q and q_d, the summary (the one way a run's figures are made)."""
    sc, robot, reference = plan.scenario, plan.robot, plan.reference
    arrays = {k: np.asarray(v) for k, v in log.items()}
    extra = {**plan.extra, **(extra or {})}
    if sc["reference"]["type"] == "cartesian" and cartesian and len(arrays["t"]):
        cart_arrays, extra["cartesian"] = cartesian_tracking(robot, reference, arrays)
        arrays.update(cart_arrays)
        extra["phases"] = phase_errors(arrays, robot, reference.cartesian_start)
    if plan.user_controller is not None:  # the saved scenario describes the run that ran
        sc = sc.with_given_controller(describe(plan.user_controller))
    return Result(scenario=sc, robot=robot, arrays=arrays, summary=summarize(arrays, robot, wall, extra),
                  mjcf=getattr(plan.plant, "mjcf", None))


def run(scenario: str | Path | Scenario, plant: str | None = None, out: str | Path | None = None,
        controller=None, force: bool = False, progress=None, **settings: Any) -> Result:
    """Runs a scenario (a built-in name, a path or a Scenario) and returns its Result.

    plant: "analytic" or "mujoco" overrides the scenario's plant. Settings override
    fields, e.g. ``run("joint", controller__omega=20)``. Nothing is written unless
    `out` is given (a run directory, written whole or not at all; a previous run
    there is replaced only with force=True). controller: a controller written in
    Python (an object with command(t, measurement, reference), or such a function;
    see docs/controllers.md) in place of the scenario's. progress: a callable
    (k, samples) called every few thousand samples.
    """
    sc = apply_overrides(as_scenario(scenario), plant, settings)
    if out is not None:
        check_target(out, force)  # an unusable output is refused before the run
    plan = plan_run(sc, controller)
    start = time.perf_counter()
    log = plan.simulate(progress=progress)
    result = finish_run(plan, log, time.perf_counter() - start)
    if out is not None:
        result.save(out, force)
    return result


def reference(scenario: str | Path | Scenario, out: str | Path | None = None, force: bool = False,
              **settings: Any) -> dict:
    """The scenario's reference on its own, without the loop (as the lab isolated
    its trajectory subsystem to look at q_d): a dict of arrays t, q_d, qd_d, qdd_d
    (and x_d, the desired tool pose, for a Cartesian reference) at the scenario's
    period. With `out`, writes reference.csv, reference.npz and figures there."""
    sc = apply_overrides(as_scenario(scenario), None, settings)
    if out is not None:
        check_target(out, force)
    robot = sc.robot()
    ref = build_reference(sc, robot)
    ts = sc["timing"]["ts"]
    t = sample_times(ref.duration, ts, robot)
    if sc["reference"]["type"] == "joint":
        _, q, qd, qdd = ref.sample(ts, t_end=float(t[-1]))
        arrays = {"t": t, "q_d": q, "qd_d": qd, "qdd_d": qdd}
    elif sc["reference"]["type"] == "fourier":
        q, qd, qdd = ref.sample(t)
        arrays = {"t": t, "q_d": q, "qd_d": qd, "qdd_d": qdd}
    else:
        s = ref.sample(t)
        arrays = {"t": t, "q_d": s["q"], "qd_d": s["qd"], "qdd_d": s["qdd"],
                  "x_d": desired_pose(robot, ref, t, s["q"])}
    if out is not None:
        from ..output.result import write_reference
        from ..viz.plots import reference_figures

        write_reference(Path(out), arrays, robot, reference_figures(arrays, robot, sc) if sc["output"]["figures"] else {},
                        sc["output"]["dpi"], force)
    return arrays


__all__ = ["run", "reference", "run_plan", "plan_run", "RunPlan", "Scenario", "ScenarioError", "Result"]
