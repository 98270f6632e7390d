"""Studies: batch rows against the corresponding single runs (exactly), failures
as rows, seeds, bad input refused before anything runs, `lwrsim sweep` and its
study directory, Ctrl-C, and the Ray backend against the local one."""

import math
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

import lwrsim
from lwrsim import _core
from lwrsim.output.result import summarize
from lwrsim.runner.build import build_controller, build_plant, build_reference
from lwrsim.study.batches import FIGURES, BatchError
from lwrsim.study.studyfile import Study

# Short runs keep the suite light; the loop is the same at any length.
SHORT = {"timing.duration": 1.5}


def assert_row_is_run(row, summary, robot):
    """Every figure of a batch row equals the single run's summary.json figure, bit for bit."""
    for j, name in enumerate(robot.joint_names):
        for f in FIGURES:
            assert row[f"{f}_{j + 1}"] == summary["joints"][name][f], (f, name)
    assert row["max_position_error"] == summary["max_position_error"]
    assert row["max_velocity_error"] == summary["max_velocity_error"]
    assert row["clipped_samples"] == summary["clipped_samples"]
    assert row["samples"] == summary["samples"]


@pytest.fixture(scope="module")
def omega_grid():
    v = lwrsim.study.grid(controller__omega=[30.0, 80.0], timing__delay_samples=[0, 2])
    return v, lwrsim.batch("joint", [{**x, **SHORT} for x in v], plant="analytic", keep="log")


def test_grid_rows_equal_single_runs(omega_grid):
    v, b = omega_grid
    assert len(b.table) == 4 and list(b.table["status"]) == ["ok"] * 4
    assert list(b.table["controller.omega"]) == [30.0, 30.0, 80.0, 80.0]
    for i, x in enumerate(v):
        r = lwrsim.run("joint", plant="analytic", **{k.replace(".", "__"): val for k, val in {**x, **SHORT}.items()})
        assert_row_is_run(b.table.iloc[i], r.summary, r.robot)
        res = b.result(i)
        for k in ("q", "qd", "tau_cmd", "e", "tau_s"):
            np.testing.assert_array_equal(res.arrays[k], r.arrays[k])


def test_decimated_log_is_every_kth_sample(omega_grid):
    v, full = omega_grid
    b = lwrsim.batch("joint", [{**v[1], **SHORT}], plant="analytic", keep="log:every=10")
    np.testing.assert_array_equal(b.result(0).arrays["q"], full.result(1).arrays["q"][::10])
    # The figures stay those of every sample.
    assert b.result(0).summary["joints"] == full.result(1).summary["joints"]


def test_summary_only_has_no_log():
    b = lwrsim.batch("validate", [{"timing.duration": 0.5}])
    assert b.table["status"][0] == "ok"
    with pytest.raises(ValueError, match="keep='summary'"):
        b.result(0)


def test_mujoco_batch_equals_single_runs():
    v = [{"controller.omega": w, **SHORT} for w in (40.0, 70.0, 100.0)]
    b = lwrsim.batch("joint", v, plant="mujoco", workers=2)
    assert list(b.table["status"]) == ["ok"] * 3
    for i, x in enumerate(v):
        r = lwrsim.run("joint", plant="mujoco", **{k.replace(".", "__"): val for k, val in x.items()})
        assert_row_is_run(b.table.iloc[i], r.summary, r.robot)


def test_model_draws_equal_the_same_model_built_by_hand():
    mc = lwrsim.study.monte_carlo(3, 5, {"model": lwrsim.study.link_scale(0.9, 1.1)})
    b = lwrsim.batch("joint", [{**x, **SHORT} for x in mc], plant="analytic")
    sc = lwrsim.Scenario.load("joint").with_settings({"plant.type": "analytic", **SHORT})
    robot = sc.robot()
    for i, draw in enumerate(mc):
        chi = robot.parameters().reshape(7, 17).copy()
        for j in range(7):
            for p in ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M"):
                chi[j, lwrsim.PARAM_NAMES.index(p)] *= draw[f"model.inertia_scale{j + 1}"]
        ctc = build_controller(sc, robot)
        ctc = _core.ComputedTorque(
            robot.with_parameters(chi.ravel(), check_consistency=False),
            ctc.kp,
            ctc.kv,
            friction=sc["controller"]["friction"],
        )
        log = _core.simulate(build_reference(sc, robot), ctc, build_plant(sc, robot), 1e-3, 1.5, delay_samples=1)
        summary = summarize({k: np.asarray(a) for k, a in log.items()}, robot, 1.0)
        assert_row_is_run(b.table.iloc[i], summary, robot)
    # A model error costs tracking: every draw is worse than the exact model.
    exact = lwrsim.batch("joint", [SHORT], plant="analytic").table["max_position_error"][0]
    assert (b.table["max_position_error"] > exact).all()


def test_seeds_reproduce_bit_for_bit():
    params = {"model": lwrsim.study.link_scale(0.9, 1.1), "controller.omega": lwrsim.study.uniform(40, 90)}
    a = lwrsim.study.monte_carlo(4, 11, params)
    assert a == lwrsim.study.monte_carlo(4, 11, params)
    assert a != lwrsim.study.monte_carlo(4, 12, params)
    ta = lwrsim.batch("joint", [{**x, **SHORT} for x in a], plant="analytic").table
    tb = lwrsim.batch(
        "joint", [{**x, **SHORT} for x in lwrsim.study.monte_carlo(4, 11, params)], plant="analytic", workers=1
    ).table
    pd.testing.assert_frame_equal(ta, tb, check_exact=True)


def test_identified_uncertainty_moves_base_parameters_by_the_draw():
    class Ident:  # the two fields of an Identification a draw uses
        names = ["ZZ1R", "M7", "Fvm2"]
        std = np.array([0.01, 0.05, 0.1])

    robot = lwrsim.Robot.load()
    d = lwrsim.study.identified(Ident, robot)
    draws = lwrsim.study.monte_carlo(2000, 3, {"model": d})
    z = np.array([[x["model.ZZ1"], x["model.M7"], x["model.Fvm2"]] for x in draws])
    chi = robot.parameters()
    nominal = [chi[robot.parameter_names().index(k)] for k in ("ZZ1", "M7", "Fvm2")]
    assert (np.abs(z.mean(axis=0) - nominal) < 4 * Ident.std / np.sqrt(2000)).all()
    np.testing.assert_allclose(z.std(axis=0), Ident.std, rtol=0.1)


def test_failures_are_rows_and_the_others_go_on():
    v = [
        {"controller.omega": 60.0, **SHORT},
        {"controller.omega": 5000.0, **SHORT},  # unstable gains at Ts: refused by the scenario check
        # A model whose wrist drive is 50 kg m^2 heavier than the plant's, which has none:
        # the loop's gain on joint 7 is far above its bound and the plant diverges.
        {"plant_robot.Ia7": 0.0, "model.Ia7": 50.0, **SHORT},
        {"controller.omega": 40.0, **SHORT},
        {"plant_robot.Fvm1": -2000.0, **SHORT},  # friction that feeds energy in: not a physical robot
    ]
    b = lwrsim.batch("joint", v, plant="analytic")
    assert list(b.table["status"]) == ["ok", "refused", "failed", "ok", "refused"]
    assert "unstable" in b.table["message"][1] and "controller.omega" in b.table["message"][1]
    assert "joint 7" in b.table["message"][2] and "diverged" in b.table["message"][2]
    assert b.table["failure_joint"][2] == 7 and 0 < b.table["failure_time"][2] < 1.5
    assert b.table["samples"][2] < 1000
    assert "not physical" in b.table["message"][4] and "Fvm1 = -2000" in b.table["message"][4]
    assert math.isnan(b.table["max_position_error"][1])
    r = lwrsim.run("joint", plant="analytic", controller__omega=40.0, timing__duration=1.5)
    assert_row_is_run(b.table.iloc[3], r.summary, r.robot)


@pytest.mark.parametrize(
    "variations, match",
    [
        ([{"controller.omegaa": 20.0}], r"variation 0: .*controller.omegaa.*unknown field"),
        ([{"controller.omega": "fast"}], r"variation 0: .*controller.omega.*expected a finite number"),
        ([{"omega": 20.0}], r"key 'omega': expected section.field"),
        ([{"model.QQ3": 1.0}], r"key 'model.QQ3': unknown parameter 'QQ'"),
        ([{"model.M9": 1.0}], r"joint 9 is not one of 1..7"),
        ([{"model.M3": "heavy"}], r"key 'model.M3': expected a finite number"),
        ({"controller.omega": 20.0}, r"expected a list of dicts"),
        ([], r"no runs"),
    ],
)
def test_bad_variations_are_refused_before_any_run(variations, match):
    with pytest.raises(BatchError, match=match):
        lwrsim.batch("joint", variations, plant="analytic")


def test_limits_are_refused_naming_the_key_and_limit(monkeypatch):
    with pytest.raises(BatchError, match=r"1000000000 runs, more than the limit of 1000000"):
        lwrsim.study.grid(
            controller__omega=range(1000), timing__delay_samples=range(1000), controller__zeta=range(1000)
        )
    with pytest.raises(BatchError, match=r"keep: expected 'summary'"):
        lwrsim.batch("joint", [{}], keep="everything")
    from lwrsim.study import batches as B

    monkeypatch.setattr(B, "_memory_limit", lambda: 10 << 20)
    with pytest.raises(
        BatchError, match=r"keep='log': the logs of 40 runs would take .* GiB, more than the limit of 0.01 GiB"
    ):
        lwrsim.batch("joint", [{}] * 40, plant="analytic", keep="log")


STUDY = """
name = "small"
scenario = "joint"
plant = "analytic"
run_dirs = [1]
[settings]
"timing.duration" = 1.0
"output.dpi" = 40
[grid]
"controller.omega" = [40.0, 80.0]
[monte_carlo]
n = 3
seed = 2
[monte_carlo.parameters]
"controller.zeta" = { uniform = [0.8, 1.2] }
"""


def sweep(*args, **kw):
    return subprocess.run(
        [sys.executable, "-m", "lwrsim.cli", "sweep", *map(str, args)], capture_output=True, text=True, **kw
    )


def test_sweep_writes_the_study_directory(tmp_path):
    pytest.importorskip(
        "pyarrow",
        reason="pyarrow (the parquet extra: pip install 'lwrsim[parquet]') is not "
        "installed: table.parquet is not written, so this test of it is skipped",
    )
    from matplotlib.image import imread

    path = tmp_path / "small.toml"
    path.write_text(STUDY)
    out = tmp_path / "out"
    proc = sweep(path, "--out", out, "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    assert "6 runs of joint" in proc.stdout and "6 ok" in proc.stdout
    csv = pd.read_csv(out / "table.csv")
    pq = pd.read_parquet(out / "table.parquet")
    assert len(csv) == len(pq) == 6
    np.testing.assert_array_equal(csv["max_position_error"], pq["max_position_error"])
    assert list(csv["controller.omega"]) == [40.0] * 3 + [80.0] * 3
    # The same draws at each grid point (seeded), and each row is the single run's.
    assert list(csv["controller.zeta"][:3]) == list(csv["controller.zeta"][3:])
    r = lwrsim.run(
        "joint",
        plant="analytic",
        timing__duration=1.0,
        controller__omega=40.0,
        controller__zeta=float(pq["controller.zeta"][1]),
    )
    assert_row_is_run(pq.iloc[1], r.summary, r.robot)
    # Per-run directories only where asked: run 1, with the run's own files.
    assert sorted(p.name for p in (out / "runs").iterdir()) == ["00001"]
    assert (out / "runs" / "00001" / "summary.json").is_file()
    # The resolved study runs again to the same table.
    again = Study.load(out / "study.toml")
    assert len(again.variations) == 6
    t2 = lwrsim.batch(again.scenario, again.variations).table
    np.testing.assert_array_equal(t2["max_position_error"], pq["max_position_error"])
    # One figure per varied setting, with something drawn on it.
    for name in ("fom_vs_controller_omega", "fom_vs_controller_zeta"):
        img = imread(out / f"{name}.png")[..., :3]
        assert img.std() > 0.05 and (img < 0.5).mean() > 0.005, name


def test_sweep_without_pyarrow_writes_the_csv_and_says_so_once(tmp_path, monkeypatch, capsys):
    # The parquet extra absent (its import made to fail): table.csv as always, no
    # table.parquet, and one line of the command's output saying which extra writes it.
    from lwrsim import cli
    from lwrsim.study.studyfile import parquet_available

    monkeypatch.setitem(sys.modules, "pyarrow", None)
    assert not parquet_available()
    path = tmp_path / "small.toml"
    path.write_text(
        STUDY.replace("run_dirs = [1]", "run_dirs = []")
        .replace("n = 3", "n = 1")
        .replace('"output.dpi" = 40', '"output.figures" = false')
    )
    out = tmp_path / "out"
    assert cli.main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    monkeypatch.undo()  # pandas, imported with pyarrow there, reads strings through it
    assert (out / "table.csv").is_file() and not (out / "table.parquet").exists()
    assert len(pd.read_csv(out / "table.csv")) == 2
    assert printed.count("table.parquet not written") == 1, printed
    assert "pip install 'lwrsim[parquet]'" in printed and "(table.csv, study.toml" in printed


def test_sweep_bad_study_is_an_error(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(STUDY.replace('"controller.zeta" = { uniform', '"controller.zeta" = { lognormal'))
    proc = sweep(path, "--out", tmp_path / "o")
    assert proc.returncode == 2
    assert proc.stderr.startswith("lwrsim: error: ") and "monte_carlo.parameters.controller.zeta" in proc.stderr
    path.write_text(STUDY.replace("n = 3", "n = 3000000"))
    proc = sweep(path, "--out", tmp_path / "o")
    assert proc.returncode == 2 and "limit of 1000000 runs" in proc.stderr


@pytest.mark.slow
def test_ctrl_c_keeps_the_finished_rows(tmp_path):
    path = tmp_path / "long.toml"
    # 6000 runs of 2 s with model draws (one scenario check for all): far longer than the wait.
    path.write_text(
        STUDY.replace("n = 3", "n = 3000")
        .replace("run_dirs = [1]", "")
        .replace('"controller.zeta" = { uniform = [0.8, 1.2] }', "model = { link_scale = [0.9, 1.1] }")
        .replace('"timing.duration" = 1.0', '"timing.duration" = 2.0')
    )
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "lwrsim.cli", "sweep", str(path), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # The import and the checks come first; the command says when the runs start.
    seen = []
    while proc.poll() is None and len(seen) < 50:
        seen.append(proc.stderr.readline())
        if "runs checked, running" in seen[-1]:
            break
    assert "runs checked, running" in seen[-1], seen
    time.sleep(1.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    t = pd.read_csv(out / "table.csv")
    assert len(t) == 6000
    status = t["status"].value_counts()
    assert status.get("not run", 0) > 0, "the study finished before Ctrl-C: make it longer"
    assert status.get("ok", 0) > 0, "Ctrl-C came before the first run finished"
    ok = t[t["status"] == "ok"]
    assert len(ok) + status["not run"] == 6000
    assert np.isfinite(ok["max_position_error"]).all()


def test_builtin_study_loads():
    s = Study.load("model_error")
    assert len(s.variations) == 2 * 4 * 20
    assert {v["plant.type"] for v in s.variations} == {"analytic", "mujoco"}
    assert all(0.9 <= v["model.inertia_scale3"] <= 1.1 for v in s.variations)


@pytest.mark.slow
def test_ray_table_equals_local():
    try:
        import ray
    except ImportError as e:  # pragma: no cover - depends on the platform
        print(f"SKIP: Ray cannot be imported here ({e}); pip install 'lwrsim[cluster]'")
        pytest.skip(f"Ray is not installed: {e}")
    from lwrsim.study import batches as B

    v = [{**x, **SHORT} for x in lwrsim.study.monte_carlo(10, 4, {"controller.omega": lwrsim.study.uniform(30, 90)})]
    v.insert(3, {"controller.omega": 5000.0, **SHORT})  # a refused row travels too
    local = lwrsim.batch("joint", v, plant="analytic")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    old = B.RAY_CHUNK
    try:
        B.RAY_CHUNK = 4  # several chunks, on both Ray workers
        remote = lwrsim.batch("joint", v, plant="analytic", backend="ray")
    finally:
        B.RAY_CHUNK = old
        ray.shutdown()
    pd.testing.assert_frame_equal(local.table, remote.table, check_exact=True)
    assert remote.table["status"][3] == "refused"


def test_cartesian_rows_and_results_equal_single_runs():
    b = lwrsim.batch("cartesian", [{"timing.duration": 6.0}], plant="analytic", keep="log")
    r = lwrsim.run("cartesian", plant="analytic", timing__duration=6.0)
    assert_row_is_run(b.table.iloc[0], r.summary, r.robot)
    assert b.result(0).summary["cartesian"] == r.summary["cartesian"]
    np.testing.assert_array_equal(b.result(0).arrays["x_err"], r.arrays["x_err"])


def test_a_variation_under_an_old_setting_name_runs_under_the_new_one():
    """The old name warns once (not once per run) and the table's column, like a
    scenario file, carries the new name; the numbers are those of the new name."""
    import warnings

    variations = [{"reference.kv_deg_s": v, "timing.duration": 0.2} for v in (40.0, 50.0, 60.0)]
    with pytest.warns(FutureWarning, match=r"'reference\.kv_deg_s' is now 'reference\.qd_max_deg_s'") as caught:
        old = lwrsim.batch("joint", variations, plant="analytic")
    assert sum("kv_deg_s" in str(w.message) for w in caught) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        new = lwrsim.batch(
            "joint",
            [{"reference.qd_max_deg_s": v, "timing.duration": 0.2} for v in (40.0, 50.0, 60.0)],
            plant="analytic",
        )
    assert "reference.qd_max_deg_s" in old.table.columns and "reference.kv_deg_s" not in old.table.columns
    numbers = ["max_position_error", "worst_rms_position_error"]
    assert old.table[numbers].equals(new.table[numbers])


def test_a_figure_of_merit_is_labelled_with_its_unit():
    from lwrsim.study.studyfile import fom_label

    arm = [True] * 7
    assert fom_label("max_position_error", arm) == "max position error (rad)"
    assert fom_label("max_velocity_error", arm) == "max velocity error (rad/s)"
    assert fom_label("rms_position_error_3", arm) == "rms position error of joint 3 (rad)"
    assert fom_label("max_torque_2", [True, False]) == "max torque of joint 2 (N)"
    assert fom_label("worst_rms_position_error", [True, False]) == "worst rms position error (rad or m)"
    assert fom_label("clipped_samples", arm) == "clipped samples"  # a count


def test_a_batch_in_a_fresh_interpreter_imports_pandas_beside_the_runs():
    """pandas is imported on a thread while the core runs (lwrsim.study.batches._import_beside)
    and the table is made with it once the runs end, as when it was imported first."""
    code = (
        "import sys, lwrsim\n"
        "assert 'pandas' not in sys.modules\n"
        "b = lwrsim.batch('joint', [{'controller.omega': w} for w in (30.0, 60.0)], plant='analytic',"
        " workers=2)\n"
        "print(list(b.table['status']), b.table['max_position_error'].gt(0).all())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["['ok',", "'ok']", "True"]
