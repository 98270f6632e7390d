"""Plants: what the closed loop drives (docs/model.md §19).

A plant is any object with ``reset(q0, qd0)``, ``step(tau, dt)`` (advance by dt
under the held motor torque tau) and ``measurement() -> (q, qd, qdd, tau_s)``.

- :mod:`lwrsim.plants.mujoco`: the robot written out as an MJCF model and
  simulated by MuJoCo, an independent multibody engine (:class:`MujocoPlant`,
  :func:`to_mjcf`, :func:`load_model`, :func:`write_mjcf`).

Submodules are imported on first use, so ``import lwrsim`` does not load MuJoCo.
"""

from __future__ import annotations

import importlib

_LAZY = {
    "MujocoPlant": "mujoco",
    "MujocoPlantError": "mujoco",
    "MjcfError": "mujoco",
    "to_mjcf": "mujoco",
    "load_model": "mujoco",
    "write_mjcf": "mujoco",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        module = importlib.import_module(f".{_LAZY[name]}", __name__)
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
