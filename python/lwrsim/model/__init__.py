"""The robot model: a robot file read and checked into a `Robot` (the MDH chain,
the standard parameters, limits; robot.py), its base parameters, payloads and
wrenches (loads.py), the IGM's wrapper and the reach (geometry.py); URDF read and
written (lwrsim.urdf)."""

from .geometry import IgmReport, reach
from .robot import PARAM_NAMES, PARAMS_PER_JOINT, BaseParameters, InertiaCheck, Robot, RobotFileError, builtin_robots

__all__ = ["PARAM_NAMES", "PARAMS_PER_JOINT", "BaseParameters", "IgmReport", "InertiaCheck", "Robot",
           "RobotFileError", "builtin_robots", "reach"]
