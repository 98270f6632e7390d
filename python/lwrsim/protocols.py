"""The interfaces of the parts of a run written in Python, as typed protocols
(docs/controllers.md): a plant, a reference and a controller. `_core.simulate`
accepts any object that satisfies them; the checks that refuse other objects
(here, in run.py and in the binding) ask these classes, so each interface is
written once.

>>> isinstance(my_plant, Plant)        # has reset, step and measurement
>>> missing(my_plant, Plant)           # the members it lacks, e.g. ["step"]
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

__all__ = [
    "Plant",
    "NativePlant",
    "Reference",
    "Measurement",
    "DesiredMotion",
    "Controller",
    "ResettableController",
    "ControllerFunction",
    "is_controller",
    "missing",
]


@runtime_checkable
class Plant(Protocol):
    """A plant the Rust loop drives (the GIL taken for each call): reset once
    before sample 0, then measurement and step once per sample. Optional: a
    `robot` attribute (a Robot) or `tau_max` (and `qd_max`) per-joint arrays
    give the run's limits (else the controller's model does)."""

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        """Put the plant in the state q0, qd0 (one entry per joint each)."""

    def step(self, tau: np.ndarray, dt: float) -> None:
        """Advance by dt (s) under the held motor torque tau (N·m per joint)."""

    def measurement(self) -> tuple[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike, npt.ArrayLike]:
        """(q, qd, qdd, tau_s) of the current state, one entry per joint each."""


@runtime_checkable
class NativePlant(Protocol):
    """A plant that Rust can step without calling Python (the MuJoCo plant):
    native() returns the form `_core.simulate` runs instead."""

    def native(self) -> Any:
        """The Rust-stepped form of this plant."""


@runtime_checkable
class Reference(Protocol):
    """A desired joint motion: evaluate(t) at increasing t, and its duration (s)."""

    @property
    def duration(self) -> float:
        """Length of the motion (s)."""

    def evaluate(self, t: float) -> tuple[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike]:
        """(q, qd, qdd) at time t, one entry per joint each."""


class Measurement(Protocol):
    """What a Python controller is given of the plant: read-only float64 arrays,
    overwritten in place at every sample (copy what you keep)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau_s: np.ndarray


class DesiredMotion(Protocol):
    """The desired motion at t given to a Python controller (read-only, reused)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


@runtime_checkable
class Controller(Protocol):
    """A controller written in Python (docs/controllers.md)."""

    def command(self, t: float, measurement: Measurement, reference: DesiredMotion) -> np.ndarray:
        """The motor torque (N·m, float64, one per joint) at sample time t."""


@runtime_checkable
class ResettableController(Controller, Protocol):
    """A controller with the optional reset, called once before the first sample."""

    def reset(self, ts: float, model: Any) -> None:
        """ts: the sampling period (s); model: the controller's own Robot."""


#: A controller may also be a plain function of (t, measurement, reference).
ControllerFunction = Callable[[float, Measurement, DesiredMotion], np.ndarray]


def is_controller(obj: Any) -> bool:
    """True for a Controller (an object or class with command) or a function."""
    return isinstance(obj, Controller) or callable(obj)


def missing(obj: Any, protocol: type) -> list[str]:
    """The members of `protocol` that `obj` lacks, in the protocol's order."""
    names = [n for n, v in vars(protocol).items() if not n.startswith("_") and (callable(v) or isinstance(v, property))]
    names += [n for n in vars(protocol).get("__annotations__", {}) if n not in names]
    return [n for n in names if not hasattr(obj, n)]
