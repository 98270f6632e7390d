"""A saved run directory read back as the `Result` that `lwrsim.run` returned."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from ..results import POSE_SIGNALS, SIGNALS, Result


class RunDirError(ValueError):
    """A run directory that cannot be read back, naming the file and what is wrong."""


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise RunDirError(f"{path}: missing (is {path.parent} a run directory written by `lwrsim run`?)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise RunDirError(f"{path}: corrupt or unreadable: {e}") from None


def _read_arrays(run_dir: Path, n: int) -> dict[str, np.ndarray]:
    path = run_dir / "timeseries.npz"
    if not path.is_file():
        raise RunDirError(f"{path}: missing (the run's samples)")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if k != "joint_names"}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise RunDirError(f"{path}: corrupt or unreadable: {e}") from None
    need = ("t",) + SIGNALS
    missing = [k for k in need if k not in arrays]
    if missing:
        raise RunDirError(f"{path}: missing arrays {', '.join(missing)}")
    n_s = len(arrays["t"])
    for k, v in arrays.items():
        if k not in need and k not in POSE_SIGNALS:
            continue  # other arrays of the log (counters) are kept as they are
        want = (n_s,) if k == "t" else (n_s, 6) if k in POSE_SIGNALS else (n_s, n)
        if v.shape != want:
            raise RunDirError(f"{path}: array {k!r} has shape {v.shape}, expected {want}")
        if v.dtype.kind == "f" and not np.all(np.isfinite(v)):
            raise RunDirError(f"{path}: array {k!r} holds non-finite values")
    return arrays


def load_run(run_dir: str | Path) -> Result:
    """The run saved in `run_dir` (by `lwrsim run` or `Result.save`), as a Result:
    arrays, summary, scenario, robot (the run's own copy of the robot file), with
    .plot(), .animate(), .report(). Raises RunDirError naming the missing or
    corrupt file."""
    from ..robot import RobotFileError
    from ..scenario import Scenario, ScenarioError
    from ..tomlread import tomllib

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunDirError(f"{run_dir}: not a directory (expected a run directory written by `lwrsim run`)")
    if not (run_dir / "summary.json").exists() and (run_dir / "comparison.json").exists():
        plants = sorted(p.name for p in run_dir.iterdir() if (p / "summary.json").is_file())
        raise RunDirError(f"{run_dir}: a comparison directory (its report.html is written by `lwrsim compare`); "
                          f"its runs are the folders {', '.join(plants) or '(none)'} inside it")
    summary = _read_json(run_dir / "summary.json")
    sc_path = run_dir / "scenario.toml"
    try:
        doc = tomllib.loads(sc_path.read_text())
    except FileNotFoundError:
        raise RunDirError(f"{sc_path}: missing (the run's resolved scenario)") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise RunDirError(f"{sc_path}: corrupt or unreadable: {e}") from None
    # robot.toml, or robot.urdf for a robot read from a URDF.
    robot_file = next((p for p in (run_dir / "robot.toml", run_dir / "robot.urdf") if p.is_file()),
                      run_dir / "robot.toml")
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
    arrays = _read_arrays(run_dir, robot.dof)
    mjcf = (run_dir / "model.xml").read_text() if (run_dir / "model.xml").is_file() else None
    return Result(scenario=scenario, robot=robot, arrays=arrays, summary=summary, mjcf=mjcf, out_dir=run_dir)
