"""Plants: what the closed loop drives (docs/model.md §19).

A plant is any object with ``reset(q0, qd0)``, ``step(tau, dt)`` (advance by dt
under the held motor torque tau) and ``measurement() -> (q, qd, qdd, tau_s)``.

- :mod:`lwrsim.plants.mjcf`: the robot written out as an MJCF model
  (:func:`to_mjcf`, :func:`load_model`, :func:`write_mjcf`).
- :mod:`lwrsim.plants.mujoco`: that model simulated by MuJoCo, an independent
  multibody engine (:class:`MujocoPlant`; the MJCF names are importable from
  here too).

Submodules are imported on first use, so ``import lwrsim`` does not load MuJoCo.
"""

from __future__ import annotations

import importlib

_LAZY = {
    "MujocoPlant": "mujoco",
    "MujocoPlantError": "mujoco",
    "MjcfError": "mjcf",
    "to_mjcf": "mjcf",
    "load_model": "mjcf",
    "write_mjcf": "mjcf",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        module = importlib.import_module(f".{_LAZY[name]}", __name__)
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
