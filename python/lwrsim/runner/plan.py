"""Running a scenario: the one description of a run (`RunPlan`, made by
`plan_run` from a checked scenario with the builders of `build.py`), the loop run
in the core, and what it logged wrapped as a `Result` (`finish_run`); `run`,
`run_plan` and `reference`, the ways in."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..model.robot import Robot
from ..output.result import Result, summarize
from ..output.writer import check_target
from ..protocols import NativePlant
from ..scenario import Scenario, ScenarioError
from .build import (
    build_controller,
    build_plant,
    build_reference,
    check_joint_rates,
    controller_name,
    core_sensors,
    sample_times,
)
from .controllers import describe
from .tracking import cartesian_tracking, desired_pose, phase_errors, reference_summary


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
        return isinstance(self.reference, CORE_REFERENCES) and isinstance(
            self.controller, (_core.Pid, _core.ComputedTorque)
        )

    def core_spec(self, model_parameters=None, plant_parameters=None) -> _core.RunSpec:
        """The run as the core's batch takes it (plant None: a plant of the MuJoCo pool)."""
        plant = self.plant if isinstance(self.plant, _core.AnalyticPlant) else None
        return _core.RunSpec(
            reference=self.reference,
            controller=self.controller,
            plant=plant,
            ts=self.ts,
            duration=self.duration,
            delay_samples=self.delay_samples,
            sensors=self.sensors,
            model_parameters=model_parameters,
            plant_parameters=plant_parameters,
        )

    def simulate(self, plant=None, progress=None) -> dict:
        """The run's loop in the core, on this thread (plant: another plant of the
        same run, e.g. one rebuilt on a study's parameters)."""
        plant = self.plant if plant is None else plant
        # The MuJoCo plant steps from Rust through MuJoCo's C API (no Python call per step).
        stepped = plant.native() if isinstance(plant, NativePlant) else plant
        return dict(
            _core.simulate(
                self.reference,
                self.controller,
                stepped,
                self.ts,
                self.duration,
                delay_samples=self.delay_samples,
                sensors=self.sensors,
                progress=progress,
            )
        )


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
    model_chi = sc.controller_model(robot).parameters() if isinstance(controller, _core.ComputedTorque) else None
    extra = {
        "scenario": sc.name,
        "plant": p["type"],
        "controller": controller_name(sc, user_controller),
        "reference": reference_summary(sc, robot, reference),
    }
    return RunPlan(
        sc,
        robot,
        reference,
        controller,
        plant,
        float(timing["ts"]),
        float(duration),
        int(timing["delay_samples"]),
        core_sensors(sc, robot),
        model_chi,
        model_payload,
        payload_increment(sc, robot),
        extra,
        user_controller,
    )


def run_plan(scenario: str | Path | Scenario, plant: str | None = None, controller=None, **settings: Any) -> RunPlan:
    """The RunPlan of a scenario with the same arguments as `run` (nothing run):
    the reference, controller and plant objects the core would be given."""
    return plan_run(apply_overrides(as_scenario(scenario), plant, settings), controller)


def finish_run(plan: RunPlan, log: dict, wall: float, extra: dict | None = None, cartesian: bool = True) -> Result:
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
    return Result(
        scenario=sc,
        robot=robot,
        arrays=arrays,
        summary=summarize(arrays, robot, wall, extra),
        mjcf=getattr(plan.plant, "mjcf", None),
    )


def run(
    scenario: str | Path | Scenario,
    plant: str | None = None,
    out: str | Path | None = None,
    controller=None,
    force: bool = False,
    progress=None,
    **settings: Any,
) -> Result:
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


def reference(
    scenario: str | Path | Scenario, out: str | Path | None = None, force: bool = False, **settings: Any
) -> dict:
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
        arrays = {"t": t, "q_d": s["q"], "qd_d": s["qd"], "qdd_d": s["qdd"], "x_d": desired_pose(robot, ref, t, s["q"])}
    if out is not None:
        from ..output.result import write_reference
        from ..viz.plots import reference_figures

        write_reference(
            Path(out),
            arrays,
            robot,
            reference_figures(arrays, robot, sc) if sc["output"]["figures"] else {},
            sc["output"]["dpi"],
            force,
        )
    return arrays


__all__ = ["run", "reference", "run_plan", "plan_run", "RunPlan", "Scenario", "ScenarioError", "Result"]
