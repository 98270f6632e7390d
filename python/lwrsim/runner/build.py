"""The objects of a run, built from a checked scenario: the reference (joint,
Cartesian through the IGM, or the Fourier excitation) and its sample times, the
controller (PID, computed torque, or one written in Python), the plant (analytic
or MuJoCo) with the payload and external wrenches, and the sensors (the scenario
check has already checked every field; docs/controllers.md, docs/sensors.md)."""

from __future__ import annotations

import math

import numpy as np

from .. import _core
from ..errors import ControllerObjectError
from ..model.loads import core_wrenches, with_payload
from ..model.robot import Robot
from ..scenario import Scenario, ScenarioError
from .controllers import describe, load_controller, wrap


def plant_robot(scenario: Scenario, robot: Robot) -> Robot:
    """The robot the analytic plant integrates: with the payload, if any."""
    return with_payload(robot, scenario.resolved.get("payload"))


def controller_model(scenario: Scenario, robot: Robot) -> Robot:
    """The controller's model, carrying the payload unless payload.in_model is false."""
    model = scenario.controller_model(robot)
    payload = scenario.resolved.get("payload")
    return with_payload(model, payload) if payload and payload["in_model"] else model


def python_controller(scenario: Scenario, model: Robot, user=None):
    c = scenario["controller"]
    if user is None and "given_as_object" in c:
        raise ScenarioError(
            f"{scenario.source}: field 'controller.given_as_object': this run's controller was handed to "
            f"lwrsim.run as a Python object ({c['given_as_object']}), which a file cannot name: rerun it with "
            "lwrsim.run(scenario, controller=...), or name the controller in the scenario "
            '(controller.object = "module:attribute" or "file.py:attribute")'
        )
    if user is None:
        # The one place a scenario's code is imported: when a run starts.
        try:
            user = load_controller(c["object"], c.get("params"), scenario.base_dir)
        except ControllerObjectError as e:
            raise ScenarioError(f"{scenario.source}: field 'controller.object': {e}") from None
    return wrap(user, model.dof, model)


def controller_name(scenario: Scenario, user) -> str:
    if user is not None:
        return f"python ({describe(user)})"
    c = scenario["controller"]
    if c["type"] != "python":
        return c["type"]
    return f"python ({c.get('object') or c.get('given_as_object')})"


def add_wrenches(scenario: Scenario, plant) -> None:
    wrenches = core_wrenches(scenario.resolved.get("external_wrench"))
    if wrenches:
        _core.set_external_wrenches(plant, wrenches)


def mujoco_loads(scenario: Scenario) -> dict:
    """Keyword arguments of MujocoPlant for the payload and the wrenches."""
    return {
        "payload": scenario.resolved.get("payload"),
        "external_wrench": core_wrenches(scenario.resolved.get("external_wrench")),
    }


def core_sensors(scenario: Scenario, robot: Robot) -> dict | None:
    """The core's sensor settings (None: exact measurements, nothing added to the loop)."""
    s = scenario.resolved.get("sensors")
    if not s:
        return None
    exact = (
        "encoder_counts" not in s
        and s["velocity"] == "exact"
        and not any(s["torque_noise"])
        and not any(s["torque_bias"])
        and "torque_fc" not in s
    )
    if exact:
        return None
    out = {
        "velocity": s["velocity"],
        "torque_noise": s["torque_noise"],
        "torque_bias": s["torque_bias"],
        "seed": s["seed"],
    }
    if "encoder_counts" in s:
        # One count: 2π / counts rad on a revolute joint, 1 / counts m on a prismatic one.
        out["encoder_step"] = [(2 * math.pi if rev else 1.0) / c for c, rev in zip(s["encoder_counts"], robot.revolute)]
    for key in ("velocity_fc", "torque_fc"):
        if key in s:
            out[key] = s[key]
    return out


def build_reference(scenario: Scenario, robot: Robot):
    ref = scenario["reference"]
    if ref["type"] == "joint":
        return _core.JointTrajectory(
            np.array(ref["points"]), np.array(ref["qd_max"]), np.array(ref["qdd_max"]), ref["dwell"]
        )
    if ref["type"] == "fourier":
        from ..identification.excitation import FourierTrajectory

        return FourierTrajectory.from_table(ref).core
    return build_cartesian_reference(scenario, robot)


def build_cartesian_reference(scenario: Scenario, robot: Robot):
    """Joint move from `start` to the IGM solution of the first pose, then the
    Cartesian degree-5 motion tracked through the IGM (docs/model.md §14, §22 scenario 3)."""
    ref = scenario["reference"]
    poses = np.hstack([np.array(ref["positions"]), np.array(ref["orientations"])])
    kv = np.concatenate([ref["v_max"], ref["w_max"]])
    ka = np.concatenate([ref["a_max"], ref["wd_max"]])
    if ref["orientation"] == "geodesic":  # one limit on the rotation angle
        kv = np.append(kv[:3], min(ref["w_max"]))
        ka = np.append(ka[:3], min(ref["wd_max"]))
    traj = _core.CartesianTrajectory(poses, kv, ka, dwell=ref["dwell"], orientation=ref["orientation"])
    return _core.CartesianReference(
        robot,
        traj,
        np.array(ref["seed"]),
        q_from=np.array(ref["start"]),
        kv_joint=np.array(ref["joint_qd_max"]),
        ka_joint=np.array(ref["joint_qdd_max"]),
        approach_dwell=ref["approach_dwell"],
        tol_p=ref["igm_position_tolerance"],
        tol_o=ref["igm_orientation_tolerance"],
        damping=ref["igm_damping"],
        sigma_threshold=ref["igm_sigma_threshold"],
    )


def sample_times(duration: float, ts: float, robot: Robot) -> np.ndarray:
    """0, ts, ..., floor(duration / ts) ts: counted by the core's checked rule (a
    ScenarioError naming the field when the count is not finite or over the limit),
    before anything of that size is allocated."""
    try:
        count = _core.sample_count(float(duration), float(ts), robot.dof)
    except _core.LimitError as e:
        raise ScenarioError(
            f"the run lasts {duration:.6g} s (the reference and timing.settle, or timing.duration): {e}"
        ) from None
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
            f"(reference.v_max, w_max) or move the path away from singular poses"
        )


def build_controller(scenario: Scenario, plant_robot: Robot, user=None):
    c = scenario["controller"]
    n = plant_robot.dof
    model = controller_model(scenario, plant_robot)
    if user is not None or c["type"] == "python":
        return python_controller(scenario, model, user)
    if c["type"] == "pid":
        return _core.Pid(
            np.array(c["kp"]),
            np.array(c["ki"]),
            np.array(c["kd"]),
            fc=c["fc"],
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
    configs = (
        ref["points"]
        if ref["type"] == "joint"
        else [ref["start"], ref["seed"]]
        if ref["type"] == "cartesian"
        else build_reference(scenario, plant.robot).sample(np.linspace(0.0, ref["period"], 10))[0]
    )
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
        plant = _core.AnalyticPlant(
            plant_robot(scenario, robot),
            integrator=p["integrator"],
            substeps=p["substeps"],
            friction_epsilon=p["friction_epsilon"],
        )
        add_wrenches(scenario, plant)
        if p["integrator"] == "rk4":
            _check_rk4_substeps(scenario, plant, ts)
        return plant
    from ..plants.mujoco import MujocoPlant

    return MujocoPlant(
        robot,
        timestep=ts / p["substeps"],
        integrator=p["integrator"],
        substeps=p["substeps"],
        friction=p["friction"],
        friction_solref=p.get("friction_solref"),
        friction_solimp=p.get("friction_solimp"),
        **mujoco_loads(scenario),
    )
