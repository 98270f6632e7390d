"""The building blocks of a run, to compose by hand what a scenario describes:
references, controllers, plants and the closed loop that drives them. They are
the core's own objects (typed in `lwrsim._core`'s stub), given a public home.

    import numpy as np
    from lwrsim import Robot, blocks

    robot = Robot.load()
    points = np.array([np.zeros(7), np.full(7, 0.5)])
    ref = blocks.JointTrajectory(points, robot.qd_max, 5.0 * np.asarray(robot.qd_max))
    kp, kv = blocks.gains_from_omega(np.full(7, 40.0), np.ones(7))
    log = blocks.simulate(ref, blocks.ComputedTorque(robot, kp, kv), blocks.AnalyticPlant(robot),
                          1e-3, ref.duration)
    log["q"]                                 # (N, 7) measured positions

`MujocoPlant` (MuJoCo as the plant: `plant.native()` for the Rust loop) is
imported on first use, so `import lwrsim` does not load MuJoCo.
"""

from __future__ import annotations

from typing import TYPE_CHECKING as _TYPE_CHECKING
from typing import Any as _Any

from ._core import (
    AnalyticPlant,
    CartesianReference,
    CartesianTrajectory,
    ComputedTorque,
    ControllerMeasurement,
    ControllerReference,
    FourierTrajectory,
    JointTrajectory,
    Pid,
    PolicyObservations,
    PythonController,
    SimulationError,
    external_torques,
    gains_from_omega,
    set_external_wrenches,
    simulate,
    simulate_lockstep,
)
from .model.geometry import igm

if _TYPE_CHECKING:
    from .plants.mujoco import MujocoPlant

__all__ = [
    "AnalyticPlant",
    "CartesianReference",
    "CartesianTrajectory",
    "ComputedTorque",
    "ControllerMeasurement",
    "ControllerReference",
    "FourierTrajectory",
    "JointTrajectory",
    "MujocoPlant",
    "Pid",
    "PolicyObservations",
    "PythonController",
    "SimulationError",
    "external_torques",
    "gains_from_omega",
    "igm",
    "set_external_wrenches",
    "simulate",
    "simulate_lockstep",
]


def __getattr__(name: str) -> _Any:
    if name == "MujocoPlant":
        from .plants.mujoco import MujocoPlant

        return MujocoPlant
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
