"""Controllers written in Python (docs/controllers.md).

A controller is either an object with (`lwrsim.protocols.Controller`,
`ResettableController`)

    reset(ts, model)                        # optional: once before the first sample
    command(t, measurement, reference) -> tau

or a plain function ``f(t, measurement, reference) -> tau``
(`lwrsim.protocols.ControllerFunction`). The Rust loop calls
it once per sample: ``t`` in seconds, ``measurement.q``, ``.qd``, ``.qdd``,
``.tau_s`` what the sensors report, ``reference.q``, ``.qd``, ``.qdd`` the desired
motion (read-only float64 arrays, overwritten in place at each sample: copy what you
keep), ``ts`` the sampling period and ``model`` the controller's own Robot (the
plant's robot, or what ``model_error`` and ``payload.in_model`` make of it).
``tau`` is a float64 numpy array of ``dof`` motor torques (N·m).

Use it with ``lwrsim.run(scenario, controller=obj)``, or name it in a scenario::

    [controller]
    type = "python"
    object = "my_controllers:PDGravity"       # module:attribute, or path/to/file.py:attribute
    params = { kp = 400.0, kd = 40.0 }        # keyword arguments when the attribute is a class
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import sys
from pathlib import Path
from typing import Any

from . import _core
from .protocols import Controller, ControllerFunction


def load_object(spec: str, base_dir: Path | None = None) -> Any:
    """The attribute named by "module:attr" (a dotted module name, or a path to a
    .py file, relative to `base_dir`). Raises ValueError naming what is missing."""
    if not isinstance(spec, str) or spec.count(":") != 1 or not all(spec.split(":")):
        raise ValueError(f"expected \"module:attribute\" or \"path/to/file.py:attribute\", got {spec!r}")
    module_name, attr = spec.split(":")
    if module_name.endswith(".py"):
        path = Path(module_name)
        if not path.is_absolute():
            path = (base_dir or Path.cwd()) / path
        if not path.is_file():
            raise ValueError(f"no such file {path}")
        name = f"lwrsim_user_{path.stem}_{abs(hash(str(path.resolve())))}"
        module = sys.modules.get(name)
        if module is None:
            module_spec = importlib.util.spec_from_file_location(name, path)
            if module_spec is None or module_spec.loader is None:
                raise ValueError(f"{path} cannot be loaded as a Python module")
            loader = module_spec.loader
            module = importlib.util.module_from_spec(module_spec)
            sys.modules[name] = module
            try:
                loader.exec_module(module)
            except Exception as e:
                del sys.modules[name]
                raise ValueError(f"importing {path} failed: {type(e).__name__}: {e}") from e
    else:
        try:
            module = importlib.import_module(module_name)
        except Exception as e:
            raise ValueError(f"cannot import module {module_name!r}: {type(e).__name__}: {e}") from e
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"{module_name} has no attribute {attr!r}")
        obj = getattr(obj, part)
    return obj


def instantiate(obj: Any, params: dict | None = None) -> Any:
    """A class is called with `params` as keyword arguments; anything else is used as it is."""
    if inspect.isclass(obj):
        return obj(**(params or {}))
    if params:
        raise ValueError("params are for a class; this object is not one")
    return obj


def wrap(obj: Controller | ControllerFunction | _core.PythonController, dof: int,
         model=None) -> _core.PythonController:
    """The core's adapter around a controller object or function."""
    if isinstance(obj, _core.PythonController):
        return obj
    return _core.PythonController(obj, dof, model)


def describe(obj: Any) -> str:
    """A name for the summary: module.qualname of the object or of its class."""
    target = obj if (inspect.isfunction(obj) or inspect.isclass(obj)) else type(obj)
    return f"{getattr(target, '__module__', '?')}.{getattr(target, '__qualname__', repr(target))}"
