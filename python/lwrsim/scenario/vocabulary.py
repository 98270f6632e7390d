"""The scenario file's old field names, read for one release: each is renamed to
its new name with a warning that names both (docs/naming.md has the whole table).

`reference.kv` and `reference.ka` were the trajectory's velocity and acceleration
limits while `controller.kv` is a gain; the limits are now `qd_max` and `qdd_max`,
as the robot file calls a joint's limits. One `igm_tolerance` served as metres and
as radians; it is now two fields."""

from __future__ import annotations

import copy
import warnings

# section -> {old field: new field(s)}
RENAMED: dict[str, dict[str, tuple[str, ...]]] = {
    "reference": {
        "kv": ("qd_max",),
        "kv_deg_s": ("qd_max_deg_s",),
        "ka": ("qdd_max",),
        "ka_deg_s2": ("qdd_max_deg_s2",),
        "kv_linear": ("v_max",),
        "ka_linear": ("a_max",),
        "kv_angular": ("w_max",),
        "kv_angular_deg_s": ("w_max_deg_s",),
        "ka_angular": ("wd_max",),
        "ka_angular_deg_s2": ("wd_max_deg_s2",),
        "joint_kv": ("joint_qd_max",),
        "joint_kv_deg_s": ("joint_qd_max_deg_s",),
        "joint_ka": ("joint_qdd_max",),
        "joint_ka_deg_s2": ("joint_qdd_max_deg_s2",),
        "igm_tolerance": ("igm_position_tolerance", "igm_orientation_tolerance"),
    },
}


class RenamedFieldWarning(FutureWarning):
    """A scenario field read under its old name (shown by default: a file's author reads it)."""


def _warn(source: str, section: str, old: str, new: tuple[str, ...]) -> None:
    names = " and ".join(f"'{section}.{n}'" for n in new)
    warnings.warn(
        f"{source}: field '{section}.{old}' is now {names}; the old name goes in the next release",
        RenamedFieldWarning,
        stacklevel=4,
    )


def rename_fields(doc: dict, source: str) -> dict:
    """The document with every old field under its new name (a copy when one is renamed).
    An old name beside its new one is left for the check to refuse as unknown."""
    if not isinstance(doc, dict):
        return doc
    out = doc
    for section, names in RENAMED.items():
        table = doc.get(section)
        if not isinstance(table, dict):
            continue
        for old, new in names.items():
            if old not in table or any(n in table for n in new):
                continue
            if out is doc:
                out = copy.deepcopy(doc)
            value = out[section].pop(old)
            for n in new:
                out[section][n] = value
            _warn(source, section, old, new)
    return out


def rename_setting(key: str, source: str) -> list[str]:
    """The new dotted key(s) of a setting ("reference.kv" -> ["reference.qd_max"])."""
    section, _, name = key.partition(".")
    new = RENAMED.get(section, {}).get(name)
    if new is None:
        return [key]
    _warn(source, section, name, new)
    return [f"{section}.{n}" for n in new]
