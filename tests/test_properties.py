"""Property-based tests (hypothesis) over robot files, scenario files and --set
overrides: whatever a field holds, loading either gives a usable model (finite
dynamics, a run with finite results) or raises the project's documented error
naming the field. Nothing else: no TypeError, KeyError, IndexError, NaN, hang.

The default run draws a few hundred cases per property (about 15 s in all);
`LWRSIM_NIGHTLY=1 python -m pytest -m nightly tests/test_properties.py` draws
3000 per property and runs every scenario that loads.
"""

from __future__ import annotations

import copy
import math
import os
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lwrsim
from lwrsim import _core
from lwrsim.cli.app import main
from lwrsim.cli.common import _parse_settings

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROBOT_DOC = tomllib.loads(open(lwrsim.Robot.load().source).read())
JOINT = lwrsim.Scenario.load("joint")
CARTESIAN = lwrsim.Scenario.load("cartesian")

NIGHTLY = bool(os.environ.get("LWRSIM_NIGHTLY"))
FEW = settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
MANY = settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def nightly(fn):
    """Marked `nightly` (select with -m nightly) and run only with LWRSIM_NIGHTLY=1."""
    return pytest.mark.nightly(
        pytest.mark.skipif(not NIGHTLY, reason="nightly-size property run: set LWRSIM_NIGHTLY=1")(fn)
    )


# What a field may hold in a TOML file: every kind, the edges of every kind.
numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, 5e-324, 1.0, -1.0, 1e-7, 1e7]),
    st.integers(min_value=-(2**70), max_value=2**70),
)
scalars = st.one_of(numbers, st.booleans(), st.text(max_size=20))
values = st.one_of(
    scalars,
    st.lists(scalars, max_size=9),
    st.lists(st.lists(numbers, max_size=8), max_size=4),
    st.dictionaries(st.text(max_size=5), scalars, max_size=3),
)


def _paths(doc, prefix=()):
    """Every (path, value) leaf of a document of dicts and lists."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list) and doc and isinstance(doc[0], dict):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))
    else:
        yield prefix, doc


def _set(doc, path, value):
    """Sets (or deletes) the leaf at `path`; a path an earlier edit removed is left."""
    try:
        node = doc
        for p in path[:-1]:
            node = node[p]
        if value is _DELETE:
            del node[path[-1]]
        else:
            node[path[-1]] = value
    except (KeyError, IndexError, TypeError):
        pass


_DELETE = object()
ROBOT_PATHS = [p for p, _ in _paths(ROBOT_DOC)]
SCENARIO_PATHS = sorted({p for sc in (JOINT, CARTESIAN) for p, _ in _paths(sc.resolved)}, key=str)


def _named_error(e: BaseException, kind: type) -> None:
    assert isinstance(e, kind), f"{type(e).__name__}: {e}"
    text = str(e)
    assert text and len(text) < 5000, text[:300]
    assert any(w in text for w in ("field '", "setting ", "--set ", "expected a TOML document")), text


def _robot_case(edits):
    doc = copy.deepcopy(ROBOT_DOC)
    for path, value in edits:
        _set(doc, path, value)
    try:
        robot = lwrsim.Robot.from_dict(doc)
    except lwrsim.RobotFileError as e:
        _named_error(e, lwrsim.RobotFileError)
        return
    # A robot that loads has finite, positive-definite dynamics at its limits' middle.
    q = np.where(np.isfinite(robot.q_min + robot.q_max), (robot.q_min + robot.q_max) / 2, 0.0)
    z = np.zeros(robot.dof)
    tau = robot.idm(q, z, z)
    a = robot.inertia(q)
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(a))
    assert np.linalg.eigvalsh(a).min() > 0


robot_edits = st.lists(
    st.tuples(st.sampled_from(ROBOT_PATHS), st.one_of(values, st.just(_DELETE))), min_size=1, max_size=3
)


@FEW
@given(robot_edits)
def test_robot_files(edits):
    _robot_case(edits)


@nightly
@MANY
@given(robot_edits)
def test_robot_files_nightly(edits):
    _robot_case(edits)


def _scenario_case(base, edits, run: bool):
    doc = copy.deepcopy(base.resolved)
    for path, value in edits:
        _set(doc, path, value)
    try:
        sc = lwrsim.Scenario.from_dict(doc)
    except lwrsim.ScenarioError as e:
        _named_error(e, lwrsim.ScenarioError)
        return
    if run:
        _run_finite(sc)


def _run_finite(sc):
    """A run of a checked scenario ends with finite results or a named error."""
    try:
        result = lwrsim.run(sc, plant="analytic", timing__duration=0.05, output__figures=False)
    except (lwrsim.ScenarioError, _core.LimitError) as e:
        assert str(e)
        return
    except _core.SimulationError as e:
        assert "t = " in str(e)  # names when (and the joint, where one)
        return
    for k, v in result.arrays.items():
        if v.dtype.kind == "f":
            assert np.all(np.isfinite(v)), k
    assert math.isfinite(result.summary["max_position_error"])


scenario_edits = st.lists(
    st.tuples(st.sampled_from(SCENARIO_PATHS), st.one_of(values, st.just(_DELETE))), min_size=1, max_size=3
)


@FEW
@given(st.sampled_from([JOINT, CARTESIAN]), scenario_edits)
def test_scenario_files(base, edits):
    _scenario_case(base, edits, run=False)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(scenario_edits)
def test_scenario_files_that_load_run_finite(edits):
    _scenario_case(JOINT, edits, run=True)


@nightly
@MANY
@given(st.sampled_from([JOINT, CARTESIAN]), scenario_edits)
def test_scenario_files_nightly(base, edits):
    _scenario_case(base, edits, run=True)


# --set overrides, as typed on the command line: any key among the scenario's
# fields (or not), any text after '='.
set_keys = st.one_of(
    st.sampled_from([".".join(map(str, p)) for p in SCENARIO_PATHS]),
    st.text(alphabet="abcdefghijklmnopqrstuvwxyz._", max_size=20),
)
set_values = st.one_of(
    numbers.map(repr),
    st.text(max_size=30),
    st.sampled_from(
        [
            "1e300",
            "-1e300",
            "1e-300",
            "nan",
            "inf",
            "[1, 2]",
            "[[1, 2]]",
            "true",
            '"x"',
            "99999999999999999999",
            "{a = 1}",
        ]
    ),
)


def _override_case(items, run: bool):
    try:
        settings_ = _parse_settings([f"{k}={v}" for k, v in items])
        sc = JOINT.with_settings(settings_)
    except lwrsim.ScenarioError as e:
        _named_error(e, lwrsim.ScenarioError)
        return
    if run:
        _run_finite(sc)


@FEW
@given(st.lists(st.tuples(set_keys, set_values), min_size=1, max_size=3))
def test_set_overrides(items):
    _override_case(items, run=False)


@nightly
@MANY
@given(st.lists(st.tuples(set_keys, set_values), min_size=1, max_size=3))
def test_set_overrides_nightly(items):
    _override_case(items, run=True)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(items=st.lists(st.tuples(set_keys, set_values), min_size=1, max_size=2))
def test_set_overrides_on_the_command_line(tmp_path_factory, items):
    """Through main(): exit 0 or 2, never a traceback (reference only: no loop)."""
    out = tmp_path_factory.mktemp("ref") / "r"
    argv = ["reference", "joint", "--no-figures", "--out", str(out)]
    for k, v in items:
        argv += ["--set", f"{k}={v}"]
    assert main(argv) in (0, 2)
