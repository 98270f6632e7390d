"""Where scenario and robot files are found, and the robots read (cached by file)."""

from __future__ import annotations

from pathlib import Path

from .. import data as data_files
from ..model.robot import Robot, RobotFileError
from .errors import ScenarioError


def builtin_scenarios() -> list[str]:
    return data_files.builtin("scenarios")


def _resolve(name_or_path: str | Path) -> Path:
    return data_files.resolve("scenarios", name_or_path, ScenarioError)


# The sections that name a robot file, and the field that names it.
ROBOT_FIELDS = {"robot": "name", "model_error": "robot"}

# Robots read, by file and its modification time: a study checks its scenario once
# per variation, and reading the robot file is most of that check. A Robot never
# changes once built (its methods return copies), so one object serves them all.
_ROBOTS: dict[tuple, Robot] = {}


def _load_robot(name: str, base_dir: Path, field_name: str, source: str) -> Robot:
    p = Path(name)
    candidate = p if p.is_absolute() else base_dir / p
    target = candidate if (p.suffix in (".toml", ".urdf") or len(p.parts) > 1) else name
    try:
        from ..model.robot import _resolve as resolve_robot

        path = resolve_robot(target)
        st = path.stat()
        key = (str(path), st.st_mtime_ns, st.st_size)
        if key not in _ROBOTS:
            if len(_ROBOTS) >= 32:
                _ROBOTS.clear()
            _ROBOTS[key] = Robot.load(path)
        return _ROBOTS[key]
    except OSError as e:
        raise ScenarioError(f"{source}: field '{field_name}': {target}: cannot be read: {e}") from None
    except RobotFileError as e:
        raise ScenarioError(f"{source}: field '{field_name}': {e}") from None
