"""The robot model: a robot file read and checked into a `Robot` (the MDH chain,
the standard parameters, limits; robot.py), its base parameters, payloads and
wrenches (loads.py), the IGM's wrapper and the reach (geometry.py), URDF read and
written (urdf.py), a robot as text (report.py)."""

from .geometry import IgmReport, reach
from .robot import PARAM_NAMES, PARAMS_PER_JOINT, BaseParameters, InertiaCheck, Robot, RobotFileError, builtin_robots
from .urdf import UrdfError, UrdfWarning

__all__ = [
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
]
