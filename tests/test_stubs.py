"""The type stubs of the extension module (python/lwrsim/_core.pyi) against the
module itself: the same public names, the same members of every class, the same
parameters and defaults of every function and method, properties where the
module has getters, and the keys of the dicts the stubs type (checked on real
results). The stub is read next to the installed module, so the test also
proves that it ships with the package."""

from __future__ import annotations

import ast
import builtins
import inspect
from pathlib import Path

import numpy as np
import pytest

from lwrsim import _core

STUB_PATH = Path(_core.__file__).with_name("_core.pyi")


def _public(name: str) -> bool:
    # A leading underscore marks a typing-only helper of the stub.
    return not name.startswith("_") or name == "__version__"


def _stub() -> ast.Module:
    assert STUB_PATH.is_file(), f"no stub next to the module: {STUB_PATH}"
    return ast.parse(STUB_PATH.read_text(encoding="utf-8"))


def _defined(body: list[ast.stmt]) -> dict[str, ast.stmt]:
    out: dict[str, ast.stmt] = {}
    for node in body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
            out[node.name] = node
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = node
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Name):
                    out[t.id] = node
    return out


STUB = _stub()
MODULE_DEFS = _defined(STUB.body)
CLASSES = {n: d for n, d in MODULE_DEFS.items() if isinstance(d, ast.ClassDef) and _public(n)}
EXCEPTIONS = {
    n for n in CLASSES if isinstance(getattr(_core, n, None), type) and issubclass(getattr(_core, n), BaseException)
}


def _decorators(fn: ast.FunctionDef) -> set[str]:
    return {d.id for d in fn.decorator_list if isinstance(d, ast.Name)}


def _stub_params(fn: ast.FunctionDef, drop_first: bool) -> list[tuple[str, object]]:
    """(name, default) of each parameter; inspect.Parameter.empty where none."""
    args = fn.args
    positional = args.posonlyargs + args.args
    defaults = [inspect.Parameter.empty] * (len(positional) - len(args.defaults))
    defaults += [ast.literal_eval(d) for d in args.defaults]
    params = list(zip((a.arg for a in positional), defaults, strict=True))
    for a, d in zip(args.kwonlyargs, args.kw_defaults, strict=True):
        params.append((a.arg, inspect.Parameter.empty if d is None else ast.literal_eval(d)))
    return params[1:] if drop_first else params


def _runtime_params(obj) -> list[tuple[str, object]]:
    sig = inspect.signature(obj)
    return [(p.name, p.default) for p in sig.parameters.values() if p.name not in ("self", "cls")]


def test_module_names_match():
    runtime = {n for n in dir(_core) if _public(n)}
    stub = {n for n in MODULE_DEFS if _public(n)}
    assert stub - runtime == set(), "named in the stub but not exported"
    assert runtime - stub == set(), "exported but missing from the stub"


def _is_attribute(raw) -> bool:
    # A getter (getset descriptor), or a field of a frozen class (member descriptor).
    return inspect.isgetsetdescriptor(raw) or inspect.ismemberdescriptor(raw)


@pytest.mark.parametrize("name", sorted(n for n in CLASSES if n not in EXCEPTIONS))
def test_class_members_match(name):
    cls = getattr(_core, name)
    node = CLASSES[name]
    members = _defined(node.body)
    runtime = {n for n in vars(cls) if not n.startswith("_")}
    stub = {n for n in members if not n.startswith("_")}
    assert stub == runtime, f"{name}: stub-only {sorted(stub - runtime)}, runtime-only {sorted(runtime - stub)}"
    for member, fn in members.items():
        if not isinstance(fn, ast.FunctionDef):
            continue
        if member == "__new__":
            assert _stub_params(fn, drop_first=True) == _runtime_params(cls), f"{name}()"
            continue
        if member.startswith("_"):
            continue
        raw = vars(cls)[member]
        if "property" in _decorators(fn):
            assert _is_attribute(raw), f"{name}.{member} is a property in the stub only"
            continue
        assert not _is_attribute(raw), f"{name}.{member} is a property at run time"
        static = "staticmethod" in _decorators(fn)
        assert static == isinstance(raw, staticmethod), f"{name}.{member}: staticmethod mismatch"
        assert _stub_params(fn, drop_first=not static) == _runtime_params(getattr(cls, member)), f"{name}.{member}"


@pytest.mark.parametrize(
    "name", sorted(n for n, d in MODULE_DEFS.items() if isinstance(d, ast.FunctionDef) and _public(n))
)
def test_function_signatures_match(name):
    assert _stub_params(MODULE_DEFS[name], drop_first=False) == _runtime_params(getattr(_core, name))


@pytest.mark.parametrize("name", sorted(EXCEPTIONS))
def test_exception_bases_match(name):
    bases = CLASSES[name].bases
    assert all(isinstance(b, ast.Name) for b in bases)
    assert getattr(_core, name).__bases__ == tuple(getattr(builtins, b.id) for b in bases)


def _typed_dict_keys(name: str) -> set[str]:
    node = MODULE_DEFS[name]
    assert isinstance(node, ast.ClassDef)
    keys = {n for n, d in _defined(node.body).items() if isinstance(d, ast.AnnAssign)}
    for base in node.bases:
        if isinstance(base, ast.Name) and base.id != "TypedDict":
            keys |= _typed_dict_keys(base.id)
    return keys


def _attributes(name: str) -> set[str]:
    return {n for n, d in _defined(CLASSES[name].body).items() if isinstance(d, ast.AnnAssign)}


def test_result_dicts_match(lwr4):
    n = lwr4.dof
    q0 = np.array([0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0])
    traj = _core.JointTrajectory(np.vstack([q0, q0 + 0.01]), np.ones(n), np.ones(n))
    plant = _core.AnalyticPlant(lwr4)
    log = _core.simulate(traj, _core.ComputedTorque.from_omega(lwr4, 30.0), plant, 1e-3, 0.01)
    assert set(log) == _typed_dict_keys("_SimulationLog")
    assert log["clipped"].dtype == np.bool_ and log["clip_count"].dtype == np.int64

    x = lwr4.pose(q0)
    _, report = _core.igm(lwr4, x, q0)
    assert set(report) == _typed_dict_keys("_IgmReportDict")

    cart = _core.CartesianTrajectory(np.vstack([x, x + [0.01, 0, 0, 0, 0, 0]]), np.ones(6), np.ones(6))
    assert set(cart.evaluate(0.1)) == _typed_dict_keys("_CartesianState")
    assert set(cart.sample([0.0, 0.1])) == _typed_dict_keys("_CartesianSamples")
    ref = _core.CartesianReference(lwr4, cart, q0)
    assert set(ref.sample([0.0, 0.1])) == _typed_dict_keys("_CartesianReferenceSamples")

    # With sensors, the log gains the sensed columns (and nothing else).
    sensed = _core.simulate(
        traj, _core.ComputedTorque.from_omega(lwr4, 30.0), plant, 1e-3, 0.01, sensors={"velocity": "difference"}
    )
    assert set(sensed) == _typed_dict_keys("_SensedLog")
    assert set(_core.LIMITS) == _typed_dict_keys("_Limits")

    run = _core.RunSpec(
        reference=traj,
        controller=_core.ComputedTorque.from_omega(lwr4, 30.0),
        plant=plant,
        ts=1e-3,
        duration=0.01,
        delay_samples=1,
    )
    batch = _core.simulate_batch([run], keep_every=1)
    assert set(batch) == _typed_dict_keys("_BatchResult")
    assert set(batch["logs"][0]) == _typed_dict_keys("_SimulationLog")


def test_exception_attributes_match(lwr4):
    with pytest.raises(_core.IgmError) as out_of_reach:
        _core.igm(lwr4, [2.0, 2.0, 2.0, 2.0, 2.0, 2.0], np.zeros(lwr4.dof))
    assert set(vars(out_of_reach.value)) <= _attributes("IgmError")
    assert {"distance", "reach", "reason"} <= set(vars(out_of_reach.value))

    class FailingPlant:
        robot = lwr4

        def reset(self, q0, qd0):
            pass

        def step(self, tau, dt):
            raise RuntimeError("the plant broke")

        def measurement(self):
            z = np.zeros(lwr4.dof)
            return z, z, z, z

    traj = _core.JointTrajectory(np.zeros((2, lwr4.dof)), np.ones(lwr4.dof), np.ones(lwr4.dof))
    with pytest.raises(_core.SimulationError) as stopped:
        _core.simulate(traj, _core.ComputedTorque.from_omega(lwr4, 30.0), FailingPlant(), 1e-3, 0.01)
    assert set(vars(stopped.value)) == _attributes("SimulationError")
    assert set(stopped.value.result) == _typed_dict_keys("_SimulationLog")

    with pytest.raises(_core.LimitError) as too_long:
        _core.sample_count(1e9, 1e-6, 7)
    assert set(vars(too_long.value)) == _attributes("LimitError")


def test_names_and_igm_defaults_match_their_typed_dicts():
    assert set(_core.NAMES) == _typed_dict_keys("_Names")
    assert set(_core.IGM_DEFAULTS) == _typed_dict_keys("_IgmDefaults")
