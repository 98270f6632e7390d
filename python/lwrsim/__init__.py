"""lwrsim: a fast, faithful simulator of a controlled KUKA LWR 4 and of any serial
arm given by a modified Denavit–Hartenberg table.

>>> import lwrsim
>>> robot = lwrsim.Robot.load()          # the default KUKA LWR 4
>>> robot.idm(q, qd, qdd)                 # motor torques (N·m)
"""

from .viz.gl import choose_gl as _choose_gl

_choose_gl()  # a headless OpenGL for MuJoCo where there is no display, before anything imports mujoco
from ._core import (
    ConfigError,
    ControlError,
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
from .errors import LwrsimError
from .identification.procedure import Identification, IdentificationError, Measurements, identify
from .model.geometry import CartesianReference, CartesianTrajectory, IgmError, IgmReport, reach
from .model.robot import (
    PARAM_NAMES,
    PARAMS_PER_JOINT,
    BaseParameters,
    InertiaCheck,
    Robot,
    RobotFileError,
    builtin_robots,
)
from .output.result import Result
from .runner.comparison import Comparison, compare
from .runner.plan import RunPlan, reference, run, run_plan
from .scenario import Scenario, ScenarioError, builtin_scenarios
from .study.batches import (
    Batch,
    BatchError,
    BatchInterrupted,
    batch,
    choice,
    grid,
    identified,
    link_scale,
    monte_carlo,
    normal,
    uniform,
)
from .urdf import UrdfError, UrdfWarning
from .viz import RunDirError, load_run

__all__ = [
    "__version__",
    "LwrsimError",
    "Robot",
    "RobotFileError",
    "UrdfError",
    "UrdfWarning",
    "BaseParameters",
    "InertiaCheck",
    "PARAM_NAMES",
    "PARAMS_PER_JOINT",
    "builtin_robots",
    "Scenario",
    "ScenarioError",
    "builtin_scenarios",
    "Result",
    "run",
    "run_plan",
    "RunPlan",
    "reference",
    "compare",
    "Comparison",
    "bryant_to_rotation",
    "rotation_to_bryant",
    "bryant_rate_matrix",
    "IgmError",
    "IgmReport",
    "CartesianTrajectory",
    "CartesianReference",
    "reach",
    "identify",
    "Identification",
    "IdentificationError",
    "Measurements",
    "load_run",
    "RunDirError",
    "batch",
    "Batch",
    "BatchError",
    "BatchInterrupted",
    "grid",
    "monte_carlo",
    "uniform",
    "normal",
    "choice",
    "link_scale",
    "identified",
    "ModelError",
    "TrajectoryError",
    "ControlError",
    "PlantError",
    "ConfigError",
    "LimitError",
    "SingularInertiaError",
    "SimulationError",
]
