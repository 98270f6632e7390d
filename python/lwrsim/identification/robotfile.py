"""A robot as a robot file (TOML, docs/robot-file.md): what `lwrsim identify`
writes, loadable by `Robot.load` and usable as plant or controller model."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .._core import rotation_to_bryant
from ..model.robot import PARAM_NAMES, PARAMS_PER_JOINT, Robot


def robot_document(robot: Robot, name: str | None = None, description: str | None = None) -> dict:
    """The parsed-robot-file form of `robot` (SI units, angles in rad)."""

    def transform(t):
        return {
            "translation": [float(x) for x in t[:3, 3]],
            "bryant": [float(x) for x in rotation_to_bryant(np.ascontiguousarray(t[:3, :3]))],
        }

    chi = robot.parameters().reshape(robot.dof, PARAMS_PER_JOINT)
    joints = []
    for j, jname in enumerate(robot.joint_names):
        sigma, alpha, d, theta, r = robot.mdh[j]
        limits = {
            "q_min": float(robot.q_min[j]),
            "q_max": float(robot.q_max[j]),
            "qd_max": float(robot.qd_max[j]),
            "tau_max": float(robot.tau_max[j]),
        }
        if math.isfinite(robot.qdd_max[j]):
            limits["qdd_max"] = float(robot.qdd_max[j])
        joints.append(
            {
                "name": jname,
                "mdh": {
                    "sigma": int(sigma),
                    "alpha": float(alpha),
                    "d": float(d),
                    "theta_offset": float(theta),
                    "r": float(r),
                },
                "parameters": {k: float(v) for k, v in zip(PARAM_NAMES, chi[j])},
                "limits": limits,
            }
        )
    return {
        "name": name or robot.name,
        "description": robot.description if description is None else description,
        "gravity": [float(x) for x in robot.gravity_vector],
        "base": transform(robot.base),
        "tool": transform(robot.tool),
        "joints": joints,
    }


def write_robot(
    robot: Robot, path: str | Path, name: str | None = None, description: str | None = None, header: str = ""
) -> Path:
    """Writes `robot` as a robot file (with `header` as comment lines on top)."""
    import tomli_w

    path = Path(path)
    text = tomli_w.dumps(robot_document(robot, name, description))
    comments = "".join(f"# {line}\n".replace("# \n", "#\n") for line in header.splitlines())
    path.write_text(comments + ("\n" if comments else "") + text)
    return path
