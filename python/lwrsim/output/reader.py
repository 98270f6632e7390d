"""A saved run directory read back as the `Result` that `lwrsim.run` returned."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import LwrsimError
from .npzread import read_npz
from .result import POSE_SIGNALS, SIGNALS, Result


class RunDirError(LwrsimError, ValueError):
    """A run directory that cannot be read back, naming the file and what is wrong."""


def _no_constant(name: str) -> float:
    if name == "NaN":  # a figure that is not a number is no figure (Infinity: a real-time factor of a 0 s wall time)
        raise ValueError("NaN is not a figure")
    return float(name)


def _read_json(path: Path) -> dict:
    """summary.json: a JSON object without NaN, with the figures the report and
    the commands read."""
    try:
        doc = json.loads(path.read_text(), parse_constant=_no_constant)
    except FileNotFoundError:
        raise RunDirError(f"{path}: missing (is {path.parent} a run directory written by `lwrsim run`?)") from None
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as e:
        raise RunDirError(f"{path}: corrupt or unreadable: {e}") from None
    if not isinstance(doc, dict):
        raise RunDirError(f"{path}: expected a JSON object (a run's summary), got {type(doc).__name__}")
    missing = [k for k in SUMMARY_KEYS if k not in doc]
    if missing:
        raise RunDirError(f"{path}: missing {', '.join(missing)} (not the summary of a run written by `lwrsim run`)")
    if not isinstance(doc["joints"], dict) or not all(isinstance(v, dict) for v in doc["joints"].values()):
        raise RunDirError(f"{path}: 'joints' must be an object of per-joint figures by joint name")
    numbers = [(key, doc[key]) for key in SUMMARY_NUMBERS]
    numbers += [(f"joints.{j}.{key}", figs.get(key)) for j, figs in doc["joints"].items() for key in JOINT_NUMBERS]
    for key, v in numbers:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise RunDirError(f"{path}: {key!r} must be a number, got {json.dumps(v)[:60]}")
    return doc


SUMMARY_NUMBERS = (
    "samples",
    "simulated_time",
    "wall_time",
    "real_time_factor",
    "max_position_error",
    "max_velocity_error",
    "clipped_samples",
)
JOINT_NUMBERS = (
    "max_position_error",
    "rms_position_error",
    "max_velocity_error",
    "max_torque",
    "torque_limit",
    "clipped_samples",
)
SUMMARY_KEYS = ("joints", *SUMMARY_NUMBERS)
"""What a run's summary.json must hold for load_run, the report and the commands."""


def _read_arrays(run_dir: Path, n: int) -> dict[str, np.ndarray]:
    path = run_dir / "timeseries.npz"
    if not path.is_file():
        raise RunDirError(f"{path}: missing (the run's samples)")
    arrays = read_npz(path, RunDirError, text=("joint_names",))  # bounded, real numbers, before it is read
    arrays.pop("joint_names", None)
    need = ("t",) + SIGNALS
    missing = [k for k in need if k not in arrays]
    if missing:
        raise RunDirError(f"{path}: missing arrays {', '.join(missing)}")
    if arrays["t"].ndim != 1 or len(arrays["t"]) == 0:
        raise RunDirError(f"{path}: array 't' has shape {arrays['t'].shape}: expected one or more samples")
    n_s = len(arrays["t"])
    for k, v in arrays.items():
        if k not in need and k not in POSE_SIGNALS:
            continue  # other arrays of the log (counters) are kept as they are
        want = (n_s,) if k == "t" else (n_s, 6) if k in POSE_SIGNALS else (n_s, n)
        if v.shape != want:
            raise RunDirError(f"{path}: array {k!r} has shape {v.shape}, expected {want}")
        if v.dtype.kind == "f" and not np.all(np.isfinite(v)):
            raise RunDirError(f"{path}: array {k!r} holds non-finite values")
    steps = np.diff(arrays["t"])
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise RunDirError(
            f"{path}: array 't' must increase strictly: sample {i + 1} ({arrays['t'][i + 1]!r} s) "
            f"does not follow sample {i} ({arrays['t'][i]!r} s)"
        )
    return arrays


def load_run(run_dir: str | Path) -> Result:
    """The run saved in `run_dir` (by `lwrsim run` or `Result.save`), as a Result:
    arrays, summary, scenario, robot (the run's own copy of the robot file), with
    .plot(), .animate(), .report(). Raises RunDirError naming the missing or
    corrupt file."""
    from ..model.robot import RobotFileError
    from ..scenario import Scenario, ScenarioError
    from ..tomlread import tomllib

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunDirError(f"{run_dir}: not a directory (expected a run directory written by `lwrsim run`)")
    if not (run_dir / "summary.json").exists() and (run_dir / "comparison.json").exists():
        plants = sorted(p.name for p in run_dir.iterdir() if (p / "summary.json").is_file())
        raise RunDirError(
            f"{run_dir}: a comparison directory (its report.html is written by `lwrsim compare`); "
            f"its runs are the folders {', '.join(plants) or '(none)'} inside it"
        )
    summary = _read_json(run_dir / "summary.json")
    sc_path = run_dir / "scenario.toml"
    try:
        doc = tomllib.loads(sc_path.read_text())
    except FileNotFoundError:
        raise RunDirError(f"{sc_path}: missing (the run's resolved scenario)") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise RunDirError(f"{sc_path}: corrupt or unreadable: {e}") from None
    # robot.toml, or robot.urdf for a robot read from a URDF.
    robot_file = next(
        (p for p in (run_dir / "robot.toml", run_dir / "robot.urdf") if p.is_file()), run_dir / "robot.toml"
    )
    if not robot_file.is_file():
        raise RunDirError(f"{robot_file}: missing (the run's copy of its robot file)")
    # The run's own copy of the robot, not wherever the scenario found it then.
    if isinstance(doc.get("robot"), dict):
        doc["robot"]["name"] = str(robot_file.resolve())
    try:
        scenario = Scenario.from_dict(doc, source=str(sc_path), base_dir=run_dir)
        robot = scenario.robot()
    except (ScenarioError, RobotFileError) as e:
        raise RunDirError(f"{run_dir}: cannot rebuild the run's scenario and robot: {e}") from None
    if list(summary["joints"]) != list(robot.joint_names):
        raise RunDirError(
            f"{run_dir / 'summary.json'}: its joints {list(summary['joints'])[:10]} are not the "
            f"robot's {robot.joint_names}"
        )
    arrays = _read_arrays(run_dir, robot.dof)
    mjcf = (run_dir / "model.xml").read_text() if (run_dir / "model.xml").is_file() else None
    return Result(scenario=scenario, robot=robot, arrays=arrays, summary=summary, mjcf=mjcf, out_dir=run_dir)
