"""A checked scenario: loaded from a file or a dict, varied by dotted settings, and
the robots it names."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..limits import quote
from ..model.robot import Robot
from ..tomlread import plain_copy, read_toml
from .check import check
from .errors import ScenarioError
from .files import ROBOT_FIELDS, _load_robot, _resolve
from .vocabulary import rename_fields, rename_setting


@dataclass
class Scenario:
    """A checked scenario: `resolved` holds every field with its default filled in
    (SI units, radians), ready to be written back as TOML."""

    name: str
    source: str
    resolved: dict
    base_dir: Path = field(default_factory=Path.cwd)
    robots: dict[str, Robot] = field(default_factory=dict, repr=False, compare=False)
    """The robots the check read, by section ("robot", "model_error"): a run uses
    these objects rather than reading the files again."""

    def __getstate__(self) -> dict:
        # Compiled robots do not pickle: a copy sent elsewhere (a Ray worker) reads them again.
        return {**self.__dict__, "robots": {}}

    # --- construction ---------------------------------------------------------------
    @classmethod
    def load(cls, name_or_path: str | Path) -> Scenario:
        path = _resolve(name_or_path)
        doc = read_toml(path, ScenarioError)
        return cls.from_dict(doc, source=str(path), base_dir=path.parent)

    @classmethod
    def from_dict(cls, doc: dict, source: str = "<scenario>", base_dir: Path | None = None) -> Scenario:
        base_dir = base_dir or Path.cwd()
        resolved, robots = check(rename_fields(doc, source), source, base_dir)
        return cls(name=resolved["name"], source=source, resolved=resolved, base_dir=base_dir, robots=robots)

    def with_settings(self, settings: dict[str, Any]) -> Scenario:
        """A copy with fields overridden by dotted keys, e.g. {"controller.omega": 20}.
        The result is checked again as a whole."""
        doc = plain_copy(self.resolved)
        changed = []
        settings = {new: value for key, value in settings.items() for new in rename_setting(key, self.source)}
        for key, value in settings.items():
            parts = key.split(".")
            if len(parts) < 2:
                raise ScenarioError(f"setting {key!r}: expected section.field, e.g. plant.type")
            table = doc
            for p in parts[:-1]:
                node = table.setdefault(p, {})
                if not isinstance(node, dict):
                    raise ScenarioError(f"setting {key!r}: {p} is not a table")
                table = node
            _drop_alternates(table, parts[-1])
            if key == "plant.type" and value != table.get("type"):
                # Fields of the old plant's kind give way to the new plant's defaults.
                for own in ("integrator", "friction_solref", "friction_solimp"):
                    if f"plant.{own}" not in settings:
                        table.pop(own, None)
            if table.get(parts[-1]) != value:
                changed.append(f"{key[:60]} = {quote(value, 40)}")
            table[parts[-1]] = value
        if changed and "description" not in settings:  # the resolved scenario says what was changed
            doc["description"] = f"{doc.get('description', '')} [with {', '.join(changed)}]".strip()
        return Scenario.from_dict(doc, source=f"{self.source} (with {', '.join(settings)})", base_dir=self.base_dir)

    # --- accessors --------------------------------------------------------------------
    def __getitem__(self, section: str) -> dict:
        return self.resolved[section]

    def loaded_robot(self, section: str) -> Robot | None:
        """The robot file named by [robot] or [model_error] as read (None where
        [model_error] names none): the object the check read, else read now."""
        key = ROBOT_FIELDS[section]
        name = self.resolved.get(section, {}).get(key)
        if not name:
            return None
        if section not in self.robots:
            self.robots[section] = _load_robot(name, self.base_dir, f"{section}.{key}", self.source)
        return self.robots[section]

    def robot(self) -> Robot:
        """The plant's robot (friction removed when plant.friction is false)."""
        robot = self.loaded_robot("robot")
        assert robot is not None  # [robot] always has a name (resolved)
        return robot if self.resolved["plant"]["friction"] else robot.without_friction()

    def with_given_controller(self, description: str) -> Scenario:
        """This scenario as it ran with a controller handed to lwrsim.run as a Python
        object: [controller] says so (type = "python", given_as_object = what it
        was), so a saved run never claims the scenario's own controller, and its
        rerun is refused by name rather than run with another controller."""
        doc = plain_copy(self.resolved)
        doc["controller"] = {"type": "python", "given_as_object": description}
        return Scenario.from_dict(doc, source=self.source, base_dir=self.base_dir)

    def controller_model(self, plant_robot: Robot | None = None) -> Robot:
        """The controller's own model: the plant's robot unless model_error says otherwise."""
        me = self.resolved["model_error"]
        plant_robot = plant_robot or self.robot()
        named = self.loaded_robot("model_error")
        if named is not None:
            model = named
            if not self.resolved["plant"]["friction"]:
                model = model.without_friction()
        else:
            model = plant_robot
        if me["scale"] != 1.0:
            model = model.scaled(me["scale"])
        return model


def _drop_alternates(table: dict, key: str) -> None:
    """A setting replaces its alternative spellings (qd_max_deg_s for qd_max, kp/kv for
    omega, ...) rather than clash with them."""
    stems = {
        "points": ["points_deg"],
        "points_deg": ["points"],
        "qd_max": ["qd_max_deg_s"],
        "qd_max_deg_s": ["qd_max"],
        "qdd_max": ["qdd_max_deg_s2"],
        "qdd_max_deg_s2": ["qdd_max"],
        "kv": ["omega", "zeta"],
        "omega": ["kp", "kv"],
        "kp": ["omega", "zeta"],
        "object": ["params"],  # another Python controller: its own keyword arguments or none
    }
    for stem, deg in (
        ("start", "start_deg"),
        ("seed", "seed_deg"),
        ("orientations", "orientations_deg"),
        ("w_max", "w_max_deg_s"),
        ("wd_max", "wd_max_deg_s2"),
        ("joint_qd_max", "joint_qd_max_deg_s"),
        ("joint_qdd_max", "joint_qdd_max_deg_s2"),
    ):
        stems[stem], stems[deg] = [deg], [stem]
    for other in stems.get(key, []):
        table.pop(other, None)
