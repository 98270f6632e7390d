"""Every feature through every way in: the composition matrix (docs/studies.md).

Rows are features (sensors, payload, external wrench, model error, plant_robot.*
with a payload, delay, a Cartesian scenario, a Fourier reference, a URDF robot, a
Python controller, MuJoCo runs that differ in payload and wrench in one batch);
columns are the entry points (lwrsim.run, lwrsim.batch locally and on Ray,
lwrsim sweep, lwrsim.compare, the rerun of a saved scenario.toml). Each row is one
scenario file; every cell must give the figures lwrsim.run gives, bit for bit.
"""

from __future__ import annotations

import copy
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tomli_w

import lwrsim
from lwrsim.cli.app import main
from lwrsim.study.batches import FIGURES

pytestmark = pytest.mark.slow

SHORT = {"timing": {"ts": 0.001, "settle": 0.0, "duration": 0.6, "delay_samples": 1}}
CONTROLLER = textwrap.dedent('''
    import numpy as np

    def pd(t, measurement, reference):
        """A joint PD law written in Python."""
        return 400.0 * (reference.q - measurement.q) + 40.0 * (reference.qd - measurement.qd)
''')


def _doc(name: str, plant: str = "analytic") -> dict:
    doc = copy.deepcopy(lwrsim.Scenario.load(name).resolved)
    doc["plant"] = {"type": plant}
    doc["timing"] = dict(SHORT["timing"])
    doc["output"] = {"figures": False, "csv": False}
    return doc


def _rows(tmp_path_factory) -> dict[str, tuple[dict, dict]]:
    """Each row: its scenario document and the variation a study gives it ({}: none)."""
    base = tmp_path_factory.mktemp("rows")
    rows: dict[str, tuple[dict, dict]] = {}
    d = _doc("joint")
    d["sensors"] = {"encoder_counts": 4096, "velocity": "difference", "torque_noise": 0.05, "seed": 3}
    rows["sensors"] = (d, {})
    d = _doc("joint")
    d["payload"] = {"mass": 2.5, "com": [0.0, 0.0, 0.05], "in_model": False}
    rows["payload"] = (d, {})
    d = _doc("joint")
    d["external_wrench"] = [
        {"link": "tool", "force": [0.0, 25.0, 0.0], "profile": "ramp", "t_start": 0.1, "t_end": 0.3}
    ]
    rows["external_wrench"] = (d, {})
    d = _doc("joint")
    d["model_error"] = {"scale": 1.1}
    rows["model_error"] = (d, {})
    d = _doc("joint")
    d["payload"] = {"mass": 3.0, "in_model": False}
    m1 = lwrsim.Robot.load().link_parameters(0)["M"]
    rows["plant_robot_with_payload"] = (d, {"plant_robot.M1": m1})  # the nominal value: the same run
    d = _doc("joint")
    d["timing"]["delay_samples"] = 3
    rows["delay"] = (d, {})
    rows["cartesian"] = (_doc("cartesian"), {})
    exc = base / "exc"
    assert main(["excite", "--harmonics", "2", "--periods", "1", "--ts", "0.005", "--out", str(exc)]) == 0
    d = copy.deepcopy(lwrsim.Scenario.load(exc / "excitation.toml").resolved)
    d["plant"] = {"type": "analytic"}
    d["timing"] = dict(SHORT["timing"])
    d["output"] = {"figures": False, "csv": False}
    rows["fourier"] = (d, {})
    urdf = Path(__file__).parent / "data" / "urdf" / "panda.urdf"
    panda = lwrsim.Robot.load(urdf)
    mid = (panda.q_min + panda.q_max) / 2
    d = _doc("joint")
    d["robot"] = {"name": str(urdf)}
    d["reference"] = {
        "type": "joint",
        "points": [mid.tolist(), (mid + 0.1).tolist()],
        "qd_max": [0.5] * 7,
        "qdd_max": [1.0] * 7,
    }
    d["controller"] = {"type": "computed_torque", "omega": 30.0, "zeta": 1.0}
    rows["urdf"] = (d, {})
    (base / "ctl.py").write_text(CONTROLLER)
    d = _doc("joint")
    d["controller"] = {"type": "python", "object": str(base / "ctl.py") + ":pd"}
    rows["python_controller"] = (d, {})
    d = _doc("joint", plant="mujoco")
    d["payload"] = {"mass": 1.0, "in_model": False}
    d["external_wrench"] = [{"link": "tool", "force": [0.0, 0.0, -10.0]}]
    rows["mujoco_payload_wrench"] = (d, {"payload.mass": 3.0})
    return rows


@pytest.fixture(scope="module")
def matrix(tmp_path_factory):
    """Each row's scenario file and the lwrsim.run result of its variation."""
    base = tmp_path_factory.mktemp("matrix")
    out = {}
    for name, (doc, variation) in _rows(tmp_path_factory).items():
        path = base / f"{name}.toml"
        doc = dict(doc, name=name)
        path.write_text(tomli_w.dumps(doc))
        settings = {k.replace(".", "__"): v for k, v in variation.items() if not k.startswith("plant_robot.")}
        out[name] = (path, variation, lwrsim.run(path, **settings))
    return out


ROWS = [
    "sensors",
    "payload",
    "external_wrench",
    "model_error",
    "plant_robot_with_payload",
    "delay",
    "cartesian",
    "fourier",
    "urdf",
    "python_controller",
    "mujoco_payload_wrench",
]


def assert_same_figures(row, summary, robot):
    """A table row (a batch's or a sweep's table.csv) holds the run's figures, bit for bit."""
    for j, name in enumerate(robot.joint_names):
        for f in FIGURES:
            assert row[f"{f}_{j + 1}"] == summary["joints"][name][f], (f, name)
    assert row["status"] == "ok"
    assert row["samples"] == summary["samples"]


def assert_same_summary(a: dict, b: dict):
    assert a["joints"] == b["joints"]
    assert a["max_position_error"] == b["max_position_error"]
    assert a["samples"] == b["samples"]


@pytest.mark.parametrize("row", ROWS)
def test_batch_local(matrix, row):
    path, variation, single = matrix[row]
    b = lwrsim.batch(path, [variation])
    assert_same_figures(b.table.iloc[0], single.summary, single.robot)


@pytest.fixture(scope="module")
def ray_session():
    ray = pytest.importorskip("ray", reason="Ray has no wheel for this Python")
    if not ray.is_initialized():
        ray.init(num_cpus=2, log_to_driver=False, include_dashboard=False)
    yield ray
    ray.shutdown()


@pytest.mark.parametrize("row", ROWS)
def test_batch_ray(matrix, ray_session, row):
    path, variation, single = matrix[row]
    b = lwrsim.batch(path, [variation], backend="ray")
    assert_same_figures(b.table.iloc[0], single.summary, single.robot)


@pytest.mark.parametrize("row", ROWS)
def test_sweep(matrix, tmp_path, row):
    path, variation, single = matrix[row]
    study = tmp_path / "study.toml"
    study.write_text(
        tomli_w.dumps(
            {
                "name": f"m_{row}",
                "scenario": str(path),
                "variations": [variation or {"timing.delay_samples": single.scenario["timing"]["delay_samples"]}],
            }
        )
    )
    assert main(["sweep", str(study), "--out", str(tmp_path / "s")]) == 0
    table = pd.read_csv(tmp_path / "s" / "table.csv")
    assert_same_figures(table.iloc[0], single.summary, single.robot)


@pytest.mark.parametrize("row", [r for r in ROWS if r != "plant_robot_with_payload"])
def test_compare(matrix, row):
    """compare runs the scenario on both plants, each as lwrsim.run runs it."""
    path, variation, single = matrix[row]
    settings = {k.replace(".", "__"): v for k, v in variation.items()}
    c = lwrsim.compare(path, **settings)
    assert_same_summary(c.results[single.scenario["plant"]["type"]].summary, single.summary)


@pytest.mark.parametrize("row", [r for r in ROWS if r != "plant_robot_with_payload"])
def test_rerun_of_a_saved_run(matrix, tmp_path, row):
    path, variation, single = matrix[row]
    settings = {k.replace(".", "__"): v for k, v in variation.items()}
    saved = lwrsim.run(path, out=tmp_path / "run", **settings)
    again = lwrsim.run(tmp_path / "run" / "scenario.toml")
    assert_same_summary(again.summary, single.summary)
    assert_same_summary(saved.summary, single.summary)
    for k in ("q", "qd", "tau_cmd"):
        np.testing.assert_array_equal(again.arrays[k], single.arrays[k])


def test_every_row_gives_the_same_bits_on_the_baseline_cpu_copy(matrix, tmp_path):
    """The loop's hot paths (the analytic plant's step, the computed-torque command)
    have a copy compiled for x86-64-v3 CPUs, chosen at run time: every row, and an RK4
    run, run again in a process held to the baseline copy (LWRSIM_CPU=baseline) give
    the same bits. (On a CPU without v3 both processes run the baseline.)"""
    runs = {
        row: (str(path), {k.replace(".", "__"): v for k, v in variation.items() if not k.startswith("plant_robot.")})
        for row, (path, variation, _) in matrix.items()
    }
    rk4 = {"plant__integrator": "rk4", "plant__substeps": 8, "timing__duration": 0.6}
    runs["rk4"] = (str(matrix["delay"][0]), rk4)
    script = textwrap.dedent(f"""
        import numpy as np, lwrsim
        out = {{}}
        for row, (path, settings) in {runs!r}.items():
            for k, v in lwrsim.run(path, **settings).arrays.items():
                out[row + "/" + k] = v
        np.savez({str(tmp_path / "baseline.npz")!r}, **out)
    """)
    env = dict(os.environ, LWRSIM_CPU="baseline")
    subprocess.run([sys.executable, "-c", script], env=env, check=True, cwd=tmp_path)
    baseline = np.load(tmp_path / "baseline.npz")
    here = {row: matrix[row][2] for row in matrix}
    here["rk4"] = lwrsim.run(runs["rk4"][0], **rk4)
    for row, result in here.items():
        for k, v in result.arrays.items():
            np.testing.assert_array_equal(baseline[f"{row}/{k}"], v, err_msg=f"{row}: {k}")


def test_a_plant_robot_edit_is_refused_a_run_directory(matrix, tmp_path):
    """The named refusal of the matrix: a study's robot-parameter edit has no
    scenario form, so its run cannot be saved as a rerunnable directory."""
    path, variation, single = matrix["plant_robot_with_payload"]
    b = lwrsim.batch(path, [variation], keep="log")
    r = b.result(0)
    assert_same_summary(r.summary, single.summary)
    with pytest.raises(ValueError, match=r"edits robot parameters \(plant_robot.M1\)"):
        r.save(tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_mujoco_runs_of_different_payloads_in_one_batch(matrix):
    """Runs that differ only in their payload compile their own MuJoCo model."""
    path, _, _ = matrix["mujoco_payload_wrench"]
    variations = [{"payload.mass": 0.5}, {"payload.mass": 4.0}, {"payload.com": [0.0, 0.0, 0.2]}]
    b = lwrsim.batch(path, variations)
    for i, v in enumerate(variations):
        single = lwrsim.run(path, **{k.replace(".", "__"): x for k, x in v.items()})
        assert_same_figures(b.table.iloc[i], single.summary, single.robot)


def test_local_and_ray_tables_agree_past_a_chunk(matrix, ray_session):
    """More runs than one Ray chunk (64), mixed payloads on MuJoCo: the same table."""
    path, _, _ = matrix["mujoco_payload_wrench"]
    variations = [{"payload.mass": 1.0 + (i % 3), "timing.duration": 0.1} for i in range(70)]
    local = lwrsim.batch(path, variations)
    ray = lwrsim.batch(path, variations, backend="ray")
    cols = [c for c in local.table.columns if c != "message"]
    pd.testing.assert_frame_equal(local.table[cols], ray.table[cols])
    assert not math.isnan(local.table["max_position_error"].iloc[-1])


def test_per_run_python_controllers(matrix):
    """A controller of its own per run (controller_factory) and one for all (controller=)."""
    path, _, _ = matrix["sensors"]

    class Gain:
        def __init__(self, kp):
            self.kp = kp

        def command(self, t, m, ref):
            return self.kp * (ref.q - m.q) + 0.1 * self.kp * (ref.qd - m.qd)

    gains = [200.0, 400.0]
    b = lwrsim.batch(path, [{"sensors.seed": 1}, {"sensors.seed": 2}], controller_factory=lambda i, v: Gain(gains[i]))
    for i, kp in enumerate(gains):
        single = lwrsim.run(path, controller=Gain(kp), sensors__seed=i + 1)
        assert_same_figures(b.table.iloc[i], single.summary, single.robot)
    shared = Gain(300.0)
    b = lwrsim.batch(path, [{}, {}], controller=shared)
    assert b.table["max_position_error"][0] == b.table["max_position_error"][1]


def _pd(t, m, ref):
    return 300.0 * (ref.q - m.q) + 30.0 * (ref.qd - m.qd)


def _policy(t, obs):
    return 300.0 * (obs.q_d - obs.q) + 30.0 * (obs.qd_d - obs.qd)


def test_a_vectorised_policy_is_the_same_law_run_per_run(matrix):
    """One call per sample for every run ((runs, n) arrays), the loops in lockstep in
    Rust: each row equals lwrsim.run with the same law as a per-run controller."""
    path, _, _ = matrix["sensors"]
    variations = [{"sensors.seed": s, "timing.duration": 0.3 + 0.1 * s} for s in range(4)]
    b = lwrsim.batch(path, variations, policy=_policy, keep="log")
    for i, v in enumerate(variations):
        single = lwrsim.run(
            path, controller=_pd, sensors__seed=v["sensors.seed"], timing__duration=v["timing.duration"]
        )
        assert_same_figures(b.table.iloc[i], single.summary, single.robot)
        np.testing.assert_array_equal(b.result(i).arrays["q"], single.arrays["q"])


def test_a_policy_that_fails_one_run_stops_that_run_only(matrix):
    path, _, _ = matrix["delay"]

    def policy(t, obs):
        tau = _policy(t, obs)
        if t >= 0.1:
            tau[1, 2] = np.nan
        return tau

    b = lwrsim.batch(path, [{}, {}, {}], policy=policy)
    assert list(b.table["status"]) == ["ok", "failed", "ok"]
    assert "policy's command is NaN" in b.table["message"][1] and b.table["failure_joint"][1] == 3
    assert b.table["failure_time"][1] == pytest.approx(0.1)


def test_a_policy_raising_or_misshapen_is_each_runs_failure(matrix):
    path, _, _ = matrix["delay"]
    b = lwrsim.batch(path, [{}, {}], policy=lambda t, obs: np.zeros((3, 7)))
    assert set(b.table["status"]) == {"failed"}
    assert "shape (2, 7)" in b.table["message"][0]

    def boom(t, obs):
        raise RuntimeError("no policy today")

    b = lwrsim.batch(path, [{}], policy=boom)
    assert b.table["status"][0] == "failed" and "no policy today" in b.table["message"][0]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"plant": "mujoco"}, "need the analytic plant"),
        ({"backend": "ray"}, "backend='ray' cuts a study"),
        ({"controller": _pd}, "without controller"),
    ],
)
def test_a_policy_is_refused_by_name_where_it_cannot_go(matrix, kwargs, match):
    path, _, _ = matrix["delay"]
    with pytest.raises(lwrsim.BatchError, match=match):
        lwrsim.batch(path, [{}], policy=_policy, **kwargs)


def test_a_python_controller_run_with_plant_edits_and_a_payload(matrix):
    """A run with a Python part goes alone through RunPlan.simulate; its plant is rebuilt
    from the edited robot before its payload, as a single run builds it: the same numbers."""
    path, variation, single = matrix["plant_robot_with_payload"]
    b = lwrsim.batch(path, [variation], controller=_pd)
    alone = lwrsim.run(path, controller=_pd)
    assert_same_figures(b.table.iloc[0], alone.summary, alone.robot)
