"""lwrsim: a fast, faithful simulator of a controlled KUKA LWR 4 and of any serial
arm given by a modified Denavit–Hartenberg table.

>>> import lwrsim
>>> robot = lwrsim.Robot.load()          # the default KUKA LWR 4
>>> robot.idm(q, qd, qdd)                 # motor torques (N·m)
>>> result = lwrsim.run("joint", plant="analytic", controller__omega=40.0)

The public API is this module's `__all__` and the namespaces `lwrsim.blocks`
(references, controllers, plants and the loop, to compose by hand) and
`lwrsim.study` (variations and studies); docs/api.md lists every name.

Importing lwrsim has one side effect: where there is no display and MUJOCO_GL is
not set, it sets MUJOCO_GL (and PYOPENGL_PLATFORM) to a headless OpenGL (EGL, or
OSMesa), before anything imports MuJoCo, so that rendering works on a server.
"""

import importlib as _importlib
import warnings as _warnings
from typing import TYPE_CHECKING as _TYPE_CHECKING
from typing import Any as _Any

from .viz.gl import choose_gl as _choose_gl

_choose_gl()  # a headless OpenGL for MuJoCo where there is no display, before anything imports mujoco
from ._core import (
    ConfigError,
    ControlError,
    IgmError,
    LimitError,
    ModelError,
    PlantError,
    SimulationError,
    SingularInertiaError,
    TrajectoryError,
    __version__,
    bryant_rate_matrix,
    bryant_to_rotation,
    rotation_to_bryant,
)
from .errors import LwrsimError, MissingExtraError

# The rest is imported on first use (PEP 562): `import lwrsim` loads the core and
# the error classes only, so a command, a figure process or a script that needs
# one part does not pay for every other (the identification, the studies, URDF).
_LAZY = {
    ".identification": ("ExtrapolationWarning", "Identification", "IdentificationError", "Measurements", "identify"),
    ".model": (
        "PARAM_NAMES",
        "PARAMS_PER_JOINT",
        "BaseParameters",
        "IgmReport",
        "InertiaCheck",
        "Robot",
        "RobotFileError",
        "UrdfError",
        "UrdfWarning",
        "builtin_robots",
        "reach",
    ),
    ".output": ("Result", "RunDirError", "load_run"),
    ".runner": ("Comparison", "RunPlan", "compare", "reference", "run", "run_plan"),
    ".scenario": ("Scenario", "ScenarioError", "builtin_scenarios"),
    ".study": ("Batch", "BatchError", "BatchInterrupted", "batch"),
}
_HOME = {name: module for module, names in _LAZY.items() for name in names}
_SUBPACKAGES = ("blocks", "study")

if _TYPE_CHECKING:
    from . import blocks, study
    from .identification import ExtrapolationWarning, Identification, IdentificationError, Measurements, identify
    from .model import (
        PARAM_NAMES,
        PARAMS_PER_JOINT,
        BaseParameters,
        IgmReport,
        InertiaCheck,
        Robot,
        RobotFileError,
        UrdfError,
        UrdfWarning,
        builtin_robots,
        reach,
    )
    from .output import Result, RunDirError, load_run
    from .runner import Comparison, RunPlan, compare, reference, run, run_plan
    from .scenario import Scenario, ScenarioError, builtin_scenarios
    from .study import Batch, BatchError, BatchInterrupted, batch

__all__ = [
    "__version__",
    # errors
    "LwrsimError",
    "MissingExtraError",
    "RobotFileError",
    "ScenarioError",
    "UrdfError",
    "UrdfWarning",
    "RunDirError",
    "BatchError",
    "BatchInterrupted",
    "IdentificationError",
    "ExtrapolationWarning",
    "IgmError",
    "ModelError",
    "TrajectoryError",
    "ControlError",
    "PlantError",
    "ConfigError",
    "LimitError",
    "SingularInertiaError",
    "SimulationError",
    # the model
    "Robot",
    "builtin_robots",
    "BaseParameters",
    "InertiaCheck",
    "PARAM_NAMES",
    "PARAMS_PER_JOINT",
    "IgmReport",
    "reach",
    "bryant_to_rotation",
    "rotation_to_bryant",
    "bryant_rate_matrix",
    # scenarios and runs
    "Scenario",
    "builtin_scenarios",
    "run",
    "run_plan",
    "RunPlan",
    "reference",
    "compare",
    "Comparison",
    "Result",
    "load_run",
    # studies
    "batch",
    "Batch",
    "study",
    # identification
    "identify",
    "Identification",
    "Measurements",
    # the building blocks
    "blocks",
]

# Old spellings, kept for one release: the name, where it lives now.
_MOVED = {
    "grid": "lwrsim.study.grid",
    "monte_carlo": "lwrsim.study.monte_carlo",
    "uniform": "lwrsim.study.uniform",
    "normal": "lwrsim.study.normal",
    "choice": "lwrsim.study.choice",
    "link_scale": "lwrsim.study.link_scale",
    "identified": "lwrsim.study.identified",
    "CartesianTrajectory": "lwrsim.blocks.CartesianTrajectory",
    "CartesianReference": "lwrsim.blocks.CartesianReference",
}


def __getattr__(name: str) -> _Any:
    if name in _HOME:
        value = getattr(_importlib.import_module(_HOME[name], __name__), name)
        globals()[name] = value  # looked up once
        return value
    if name in _SUBPACKAGES:
        return _importlib.import_module(f".{name}", __name__)
    if name in _MOVED:
        new = _MOVED[name]
        _warnings.warn(
            f"lwrsim.{name} is deprecated and goes in the next release: use {new}", DeprecationWarning, stacklevel=2
        )
        namespace = __getattr__("study") if new.startswith("lwrsim.study.") else __getattr__("blocks")
        return getattr(namespace, name)
    raise AttributeError(f"module 'lwrsim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
