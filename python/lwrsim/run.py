"""Running a scenario: build the reference, the controller and the plant from a
checked scenario, run the closed loop in the core, and wrap what it logged."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from .results import Result, summarize
from .robot import Robot
from .scenario import Scenario, ScenarioError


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
    return _core.JointTrajectory(np.array(ref["points"]), np.array(ref["kv"]), np.array(ref["ka"]), ref["dwell"])


def build_controller(scenario: Scenario, plant_robot: Robot):
    c = scenario["controller"]
    n = plant_robot.dof
    model = scenario.controller_model(plant_robot)
    if c["type"] == "pid":
        return _core.Pid(
            np.array(c["kp"]), np.array(c["ki"]), np.array(c["kd"]), fc=c["fc"],
            i_max=np.array(c["i_max"]) if "i_max" in c else None,
            gravity_model=model if c["gravity_compensation"] else None,
        )
    if "omega" in c:
        omega, zeta = np.array(c["omega"]), np.array(c["zeta"])
        kp, kv = omega**2, 2 * zeta * omega
    else:
        kp, kv = np.array(c["kp"]), np.array(c["kv"])
    assert kp.shape == (n,)
    return _core.ComputedTorque(model, kp, kv, friction=c["friction"])


def build_plant(scenario: Scenario, robot: Robot):
    p = scenario["plant"]
    ts = scenario["timing"]["ts"]
    if p["type"] == "analytic":
        return _core.AnalyticPlant(robot, integrator=p["integrator"], substeps=p["substeps"],
                                   friction_epsilon=p["friction_epsilon"])
    from .plants.mujoco import MujocoPlant

    return MujocoPlant(robot, timestep=ts / p["substeps"], integrator=p["integrator"],
                       substeps=p["substeps"], friction=p["friction"])


def run(scenario: str | Path | Scenario, plant: str | None = None, out: str | Path | None = None,
        **settings: Any) -> Result:
    """Runs a scenario (a built-in name, a path or a Scenario) and returns its Result.

    plant: "analytic" or "mujoco" overrides the scenario's plant. Settings override
    fields, e.g. ``run("joint", controller__omega=20)``. Nothing is written unless
    `out` is given (a run directory).
    """
    sc = apply_overrides(as_scenario(scenario), plant, settings)
    robot = sc.robot()
    reference = build_reference(sc, robot)
    controller = build_controller(sc, robot)
    plant_obj = build_plant(sc, robot)
    timing = sc["timing"]
    duration = timing.get("duration", reference.duration + timing["settle"])
    start = time.perf_counter()
    log = _core.simulate(reference, controller, plant_obj, timing["ts"], duration,
                         delay_samples=timing["delay_samples"])
    wall = time.perf_counter() - start
    arrays = {k: np.asarray(v) for k, v in log.items()}
    extra = {
        "scenario": sc.name,
        "plant": sc["plant"]["type"],
        "controller": sc["controller"]["type"],
        "reference": {
            "type": sc["reference"]["type"],
            "duration": float(reference.duration),
            "segment_durations": [float(x) for x in reference.segment_durations],
            "limiting_joints": [robot.joint_names[j] if j >= 0 else None for j in reference.limiting_joints],
            "limiting_kinds": list(reference.limiting_kinds),
        },
    }
    result = Result(scenario=sc, robot=robot, arrays=arrays, summary=summarize(arrays, robot, wall, extra),
                    mjcf=getattr(plant_obj, "mjcf", None))
    if out is not None:
        result.save(out)
    return result


__all__ = ["run", "Scenario", "ScenarioError", "Result"]
