"""The public API is what docs/api.md lists: each namespace's `__all__` against its
table, nothing public left out of `__all__`, the old spellings warning with their
new name, and the examples of the page and of `lwrsim.blocks` run."""

from __future__ import annotations
import __future__

import re
import textwrap
import types
import warnings
from pathlib import Path

import numpy as np
import pytest

import lwrsim
import lwrsim.plants

API = (Path(__file__).parent.parent / "docs" / "api.md").read_text(encoding="utf-8")
NAMESPACES = {
    "lwrsim": lwrsim,
    "lwrsim.blocks": lwrsim.blocks,
    "lwrsim.study": lwrsim.study,
    "lwrsim.plants": lwrsim.plants,
}


def documented(section: str) -> list[str]:
    """The first column of the table under `<!-- api: section -->`."""
    start = API.index(f"<!-- api: {section} -->")
    names = []
    for line in API[start:].splitlines()[3:]:
        if not line.startswith("|"):
            break
        names.append(re.match(r"\| `([^`]+)` \|", line).group(1))
    return names


@pytest.mark.parametrize("name", NAMESPACES)
def test_every_public_name_is_documented_and_nothing_else(name):
    module = NAMESPACES[name]
    docs = documented(name)
    assert len(docs) == len(set(docs)), f"docs/api.md lists a name of {name} twice"
    assert sorted(module.__all__) == sorted(docs), (
        f"{name}.__all__ and docs/api.md differ: only in __all__ {sorted(set(module.__all__) - set(docs))}, "
        f"only in the docs {sorted(set(docs) - set(module.__all__))}"
    )
    for n in module.__all__:
        getattr(module, n)  # every listed name resolves (the lazy ones too)


@pytest.mark.parametrize("name", NAMESPACES)
def test_nothing_public_outside_all(name):
    module = NAMESPACES[name]
    public = {
        n
        for n in dir(module)
        if not n.startswith("_") and not isinstance(getattr(module, n), (types.ModuleType, __future__._Feature))
    }
    assert public <= set(module.__all__), (
        f"{name} has public names not in __all__: {sorted(public - set(module.__all__))}"
    )


def test_no_function_shadows_a_module():
    # lwrsim.run, lwrsim.batch, lwrsim.compare and lwrsim.identify are functions, and
    # no module of the package has their names (so lwrsim.<name> is always the function).
    pkg = Path(lwrsim.__file__).parent
    for name in lwrsim.__all__:
        obj = getattr(lwrsim, name)
        if callable(obj) and not isinstance(obj, type):
            assert not (pkg / f"{name}.py").exists() and not (pkg / name).is_dir(), name


@pytest.mark.parametrize(
    "old,new",
    [
        (r.split("`")[1], r.split("`")[3])
        for r in API.split("<!-- api: deprecated -->")[1].splitlines()[3:]
        if r.startswith("| `")
    ],
)
def test_old_spellings_warn_with_the_new_name(old, new):
    name = old.split(".", 1)[1]
    with pytest.warns(DeprecationWarning, match=re.escape(new)):
        obj = getattr(lwrsim, name)
    namespace, attr = new.rsplit(".", 1)
    assert obj is getattr(NAMESPACES[namespace], attr)


def test_import_sets_nothing_but_the_documented_gl(monkeypatch):
    # What importing does is said in docs/api.md: only MUJOCO_GL / PYOPENGL_PLATFORM.
    import subprocess
    import sys

    code = (
        "import os, json; before = dict(os.environ); import lwrsim; "
        "print(json.dumps(sorted(k for k in set(os.environ) | set(before) if os.environ.get(k) != before.get(k))))"
    )
    env = {k: v for k, v in __import__("os").environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    assert set(eval(out)) <= {"MUJOCO_GL", "PYOPENGL_PLATFORM"}


def test_the_blocks_example_runs_and_matches_a_run():
    doc = lwrsim.blocks.__doc__
    code = textwrap.dedent(doc[doc.index("    import numpy") : doc.index("`MujocoPlant`")])
    scope: dict = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        exec(compile(code, "lwrsim.blocks example", "exec"), scope)
    log = scope["log"]
    assert log["q"].shape == (len(log["t"]), 7) and np.isfinite(log["q"]).all()
    # Composed by hand, the loop tracks the trajectory it was given (computed torque, ω = 40 rad/s).
    assert np.abs(log["e"]).max() < 5e-3


def test_result_signals_are_typed_attributes():
    result = lwrsim.run("validate", timing__duration=0.05, output__figures=False)
    for name in ("t", "q", "q_d", "qd", "tau_cmd", "e", "clipped"):
        assert isinstance(getattr(type(result), name).__doc__, str)  # a documented attribute, not __getattr__
        assert getattr(result, name) is result.arrays[name]
    with pytest.raises(AttributeError, match="no signal 'x_d'"):
        _ = result.x_d  # a joint run has no tool pose


@pytest.mark.parametrize(
    "old,new,args",
    [
        ("fk", "dgm", ["0", "30", "0", "-60", "0", "45", "0", "--deg"]),
        ("ik", "igm", ["0.5", "0", "0.3", "180", "15", "180", "--deg"]),
    ],
)
def test_old_command_names_warn_and_give_the_same_answer(capsys, old, new, args):
    from lwrsim.cli import main

    assert main([new, *args]) == 0
    now = capsys.readouterr()
    assert now.err == ""
    assert main([old, *args]) == 0
    before = capsys.readouterr()
    assert before.out == now.out
    assert f"`lwrsim {old}` is now `lwrsim {new}`" in before.err


def test_igm_without_a_seed_starts_where_the_command_does():
    robot = lwrsim.Robot.load()
    x = np.array([0.5, 0.0, 0.3, np.pi, np.radians(15), np.pi])
    q, _ = robot.igm(x)
    q_seeded, _ = robot.igm(x, lwrsim.model.geometry.default_seed(robot))
    np.testing.assert_array_equal(q, q_seeded)


# --- one vocabulary: docs/naming.md ------------------------------------------------------------


def _renamed_rows():
    from lwrsim.scenario.vocabulary import RENAMED

    return [(section, old, new) for section, names in RENAMED.items() for old, new in names.items()]


@pytest.mark.parametrize("section,old,new", _renamed_rows())
def test_every_renamed_field_is_in_the_naming_table(section, old, new):
    naming = (Path(__file__).parent.parent / "docs" / "naming.md").read_text(encoding="utf-8")
    assert f"{old}" in naming and all(n.split("_deg")[0] in naming for n in new), (old, new)


@pytest.mark.parametrize(
    "old,new,value",
    [
        ("kv_deg_s", "qd_max_deg_s", 45.0),
        ("ka_deg_s2", "qdd_max_deg_s2", 200.0),
    ],
)
def test_an_old_joint_reference_field_warns_and_reads_as_the_new_one(old, new, value):
    base = lwrsim.Scenario.load("validate").resolved
    import copy

    doc_old, doc_new = copy.deepcopy(base), copy.deepcopy(base)
    for d in (doc_old, doc_new):
        d["reference"].pop("qd_max", None)
        d["reference"].pop("qdd_max", None) if old.startswith("ka") else None
    doc_old["reference"][old] = value
    doc_new["reference"][new] = value
    with pytest.warns(FutureWarning, match=rf"'reference\.{old}' is now 'reference\.{new}'"):
        old_sc = lwrsim.Scenario.from_dict(doc_old, source="old.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        new_sc = lwrsim.Scenario.from_dict(doc_new, source="new.toml")
    assert old_sc.resolved["reference"] == new_sc.resolved["reference"]


def test_old_cartesian_fields_warn_and_run_the_same():
    import copy

    base = lwrsim.Scenario.load("cartesian").resolved
    doc = copy.deepcopy(base)
    ref = doc["reference"]
    for old, new in (
        ("kv_linear", "v_max"),
        ("ka_linear", "a_max"),
        ("kv_angular", "w_max"),
        ("ka_angular", "wd_max"),
        ("joint_kv", "joint_qd_max"),
        ("joint_ka", "joint_qdd_max"),
    ):
        ref[old] = ref.pop(new)
    tol = ref.pop("igm_position_tolerance")
    ref.pop("igm_orientation_tolerance")
    ref["igm_tolerance"] = tol
    with pytest.warns(FutureWarning) as record:
        sc = lwrsim.Scenario.from_dict(doc, source="old.toml")
    said = " ".join(str(w.message) for w in record)
    assert (
        "'reference.igm_tolerance' is now 'reference.igm_position_tolerance' and 'reference.igm_orientation_tolerance'"
        in said
        and "'reference.kv_linear' is now 'reference.v_max'" in said
    )
    assert sc.resolved["reference"] == lwrsim.Scenario.load("cartesian").resolved["reference"]


def test_an_old_setting_key_warns_and_sets_the_new_field():
    with pytest.warns(FutureWarning, match=r"'reference\.kv' is now 'reference\.qd_max'"):
        sc = lwrsim.Scenario.load("validate").with_settings({"reference.kv": 0.5})
    assert sc["reference"]["qd_max"] == [0.5] * 7 and "kv" not in sc["reference"]
