"""What a run builds for the scenario sections beyond the classic ones: a Python
controller, the sensors, the payload and the external wrenches (the scenario
checker has already checked them; docs/controllers.md, docs/sensors.md)."""

from __future__ import annotations

import math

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
            '(controller.object = "module:attribute" or "file.py:attribute")')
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
    return {"payload": scenario.resolved.get("payload"),
            "external_wrench": core_wrenches(scenario.resolved.get("external_wrench"))}


def core_sensors(scenario: Scenario, robot: Robot) -> dict | None:
    """The core's sensor settings (None: exact measurements, nothing added to the loop)."""
    s = scenario.resolved.get("sensors")
    if not s:
        return None
    exact = ("encoder_counts" not in s and s["velocity"] == "exact" and not any(s["torque_noise"])
             and not any(s["torque_bias"]) and "torque_fc" not in s)
    if exact:
        return None
    out = {"velocity": s["velocity"], "torque_noise": s["torque_noise"], "torque_bias": s["torque_bias"],
           "seed": s["seed"]}
    if "encoder_counts" in s:
        # One count: 2π / counts rad on a revolute joint, 1 / counts m on a prismatic one.
        out["encoder_step"] = [(2 * math.pi if rev else 1.0) / c for c, rev in zip(s["encoder_counts"], robot.revolute)]
    for key in ("velocity_fc", "torque_fc"):
        if key in s:
            out[key] = s[key]
    return out
