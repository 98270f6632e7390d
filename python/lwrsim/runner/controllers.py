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

from .. import _core
from ..errors import ControllerObjectError
from ..protocols import Controller, ControllerFunction


def _split(spec: Any) -> tuple[str, str]:
    """The module (a dotted name or a .py path) and the attribute of a
    "module:attribute" name, checked as text only (nothing is imported)."""
    if not isinstance(spec, str) or spec.count(":") != 1 or not all(spec.split(":")):
        raise ControllerObjectError(f'expected "module:attribute" or "path/to/file.py:attribute", got {spec!r}')
    module_name, attr = spec.split(":")
    if not all(part.isidentifier() for part in attr.split(".")):
        raise ControllerObjectError(f"{spec!r}: the attribute {attr!r} is not a Python name (e.g. MyController)")
    if not module_name.endswith(".py") and not all(part.isidentifier() for part in module_name.split(".")):
        raise ControllerObjectError(
            f"{spec!r}: {module_name!r} is neither a module name (e.g. my_package.controllers) nor a path to a .py file"
        )
    return module_name, attr


def _file(module_name: str, base_dir: Path | None) -> Path:
    path = Path(module_name)
    if not path.is_absolute():
        path = (base_dir or Path.cwd()) / path
    if not path.is_file():
        raise ControllerObjectError(f"no such file {path}")
    return path


def check_spec(spec: Any, base_dir: Path | None = None) -> None:
    """Checks a "module:attribute" name without importing anything (what the
    scenario check does: reading a scenario never runs its code): the form, the
    names, and that a .py file exists. The import, and the check that the object
    is a controller, happen when a run starts (`load_controller`)."""
    module_name, _ = _split(spec)
    if module_name.endswith(".py"):
        _file(module_name, base_dir)


def code_location(spec: str, base_dir: Path | None = None) -> str:
    """Where the code `spec` names is: the .py file's absolute path, or the module's name."""
    module_name, _ = _split(spec)
    return str(_file(module_name, base_dir).resolve()) if module_name.endswith(".py") else f"module {module_name}"


def load_object(spec: str, base_dir: Path | None = None) -> Any:
    """The attribute named by "module:attr" (a dotted module name, or a path to a
    .py file, relative to `base_dir`): IMPORTS that code (runs it). Raises
    ControllerObjectError naming what is missing."""
    module_name, attr = _split(spec)
    if module_name.endswith(".py"):
        path = _file(module_name, base_dir)
        name = f"lwrsim_user_{path.stem}_{abs(hash(str(path.resolve())))}"
        module = sys.modules.get(name)
        if module is None:
            module_spec = importlib.util.spec_from_file_location(name, path)
            if module_spec is None or module_spec.loader is None:
                raise ControllerObjectError(f"{path} cannot be loaded as a Python module")
            loader = module_spec.loader
            module = importlib.util.module_from_spec(module_spec)
            sys.modules[name] = module
            try:
                loader.exec_module(module)
            except Exception as e:
                del sys.modules[name]
                raise ControllerObjectError(f"importing {path} failed: {type(e).__name__}: {e}") from e
    else:
        try:
            module = importlib.import_module(module_name)
        except Exception as e:
            raise ControllerObjectError(f"cannot import module {module_name!r}: {type(e).__name__}: {e}") from e
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ControllerObjectError(f"{module_name} has no attribute {attr!r}")
        obj = getattr(obj, part)
    return obj


def check_controller(obj: Any, spec: str, params: dict | None = None) -> None:
    """Refuses, before anything is called, an object that is not a controller: a
    class must define command(t, measurement, reference); otherwise a plain
    function, or an object with a command method. (So "subprocess:Popen", a class
    without command, is never instantiated.)"""
    if inspect.isclass(obj):
        if not callable(getattr(obj, "command", None)):
            raise ControllerObjectError(
                f"{spec} is a class without a command(t, measurement, reference) method: not a controller"
            )
        return
    if params:
        raise ControllerObjectError(f"{spec} is not a class: params are the keyword arguments of a class")
    if inspect.ismodule(obj) or not (inspect.isfunction(obj) or callable(getattr(obj, "command", None))):
        raise ControllerObjectError(f"{spec} has no command(t, measurement, reference) and is not a function")


def load_controller(spec: str, params: dict | None = None, base_dir: Path | None = None, announce: bool = True) -> Any:
    """The controller a scenario names, ready to run: says on stderr which code
    it loads (a scenario naming Python code is code), imports it, checks that it
    is a controller, and only then instantiates a class with `params`."""
    if announce:
        print(
            f"lwrsim: loading Python controller code: {code_location(spec, base_dir)} ({spec})",
            file=sys.stderr,
            flush=True,
        )
    obj = load_object(spec, base_dir)
    check_controller(obj, spec, params)
    return instantiate(obj, params)


def instantiate(obj: Any, params: dict | None = None) -> Any:
    """A class is called with `params` as keyword arguments; anything else is used as it is."""
    if inspect.isclass(obj):
        return obj(**(params or {}))
    if params:
        raise ControllerObjectError("params are for a class; this object is not one")
    return obj


def wrap(obj: Controller | ControllerFunction | _core.PythonController, dof: int, model=None) -> _core.PythonController:
    """The core's adapter around a controller object or function."""
    if isinstance(obj, _core.PythonController):
        return obj
    return _core.PythonController(obj, dof, model)


def describe(obj: Any) -> str:
    """A name for the summary: module.qualname of the object or of its class."""
    target = obj if (inspect.isfunction(obj) or inspect.isclass(obj)) else type(obj)
    return f"{getattr(target, '__module__', '?')}.{getattr(target, '__qualname__', repr(target))}"
