"""The figures drawn by a second process (lwrsim.viz.figworker) while the run's tables are
written (a Cartesian run's tool path; the grids are the core's, tests/test_grids.py):
the same files as drawn in-process, its errors raised in the main process, and a
worker that is gone replaced by in-process drawing."""

import numpy as np
import pytest

import lwrsim
from lwrsim.cli.app import main
from lwrsim.limits import LimitError
from lwrsim.viz import figworker
from lwrsim.viz.figworker import figure_data

SHORT = {"timing__duration": 0.3}
FIGURES = ("positions", "velocities", "accelerations", "torques")
CARTESIAN = FIGURES + ("cartesian", "path")


@pytest.fixture(scope="module")
def short_run():
    """A Cartesian run: its tool path is what a worker draws."""
    return lwrsim.run("cartesian", plant="analytic", **SHORT)


def test_only_the_tool_path_is_left_to_matplotlib():
    joint = figure_data(lwrsim.run("joint", plant="analytic", **SHORT))
    assert figworker.run_figure_stems(joint) == FIGURES and figworker.figure_groups(joint) == []
    with figworker.started() as worker:  # nothing to hand over: done at once
        assert worker is not None and worker.submit("unused", joint, 30) and worker.wait()


def test_the_command_draws_in_a_worker_the_figures_drawn_in_process(tmp_path, capsys):
    argv = ["run", "cartesian", "--plant", "analytic", "--set", "timing.duration=0.3", "--out", str(tmp_path / "cli")]
    assert main(argv) == 0, capsys.readouterr()
    lwrsim.run("cartesian", plant="analytic", out=tmp_path / "api", **SHORT)  # no worker: drawn in this process
    for stem in CARTESIAN:
        worker_png = (tmp_path / "cli" / f"{stem}.png").read_bytes()
        assert worker_png == (tmp_path / "api" / f"{stem}.png").read_bytes(), stem
        assert len(worker_png) > 10_000, stem
    assert figworker.current() is None  # the worker is stopped with the command


def test_a_worker_writes_the_figures_of_a_run(short_run, tmp_path):
    with figworker.started() as worker:
        assert worker is not None and figworker.current() is worker
        assert worker.submit(tmp_path, figure_data(short_run), 60)
        assert worker.wait()
    assert [p.name for p in tmp_path.iterdir()] == ["path.png"]  # the rest are the core's
    assert (tmp_path / "path.png").stat().st_size > 1000
    assert figworker.current() is None


def test_a_drawing_error_in_the_worker_is_raised_here(short_run, tmp_path):
    with figworker.started() as worker:
        assert worker is not None
        assert worker.submit(tmp_path, figure_data(short_run), 100_000)  # far past the pixel limit
        with pytest.raises(LimitError, match="output.dpi") as e:
            worker.wait()
        assert e.value.field == "output.dpi"
        # It keeps serving.
        assert worker.submit(tmp_path, figure_data(short_run), 40) and worker.wait()
    assert not list(tmp_path.glob("*.partial*"))


def _pool_started():
    """A pool of two workers, whatever the cores (started() gives one on one core)."""
    pool = figworker.FigurePool(2)
    figworker._current = pool
    return pool


def test_a_pool_draws_the_run_figures_the_same_as_in_process(short_run, tmp_path):
    assert figworker.figure_groups(figure_data(short_run)) == [("path",)]
    pool = _pool_started()
    try:
        assert len({w._proc.pid for w in pool.workers}) == 2
        short_run.save(tmp_path / "pool")  # write_files hands the tool path to the pool
    finally:
        figworker._current = None
        pool.close()
    short_run.save(tmp_path / "here")  # no worker: drawn here
    for stem in CARTESIAN:
        png = (tmp_path / "pool" / f"{stem}.png").read_bytes()
        assert png == (tmp_path / "here" / f"{stem}.png").read_bytes(), stem


def test_a_pool_with_a_dead_worker_leaves_the_figures_to_the_main_process(short_run, tmp_path):
    pool = _pool_started()
    try:
        pool.workers[1]._proc.kill()
        pool.workers[1]._proc.join()
        short_run.save(tmp_path / "run")
    finally:
        figworker._current = None
        pool.close()
    for stem in CARTESIAN:
        assert (tmp_path / "run" / f"{stem}.png").stat().st_size > 1000, stem


def test_a_drawing_error_in_a_pool_is_raised_here_after_both_answer(short_run, tmp_path):
    pool = figworker.FigurePool(2)
    try:
        assert pool.submit(tmp_path, figure_data(short_run), 100_000)  # far past the pixel limit
        with pytest.raises(LimitError, match="output.dpi"):
            pool.wait()
        assert pool.submit(tmp_path, figure_data(short_run), 40) and pool.wait()  # both keep serving
    finally:
        pool.close()
    assert (tmp_path / "path.png").stat().st_size > 500


def test_started_gives_a_pool_only_where_each_worker_has_a_core(monkeypatch):
    monkeypatch.setattr(figworker, "usable_cores", lambda: 1)
    with figworker.started(workers=2) as worker:
        assert isinstance(worker, figworker.FigureWorker)
    monkeypatch.setattr(figworker, "usable_cores", lambda: 2)
    with figworker.started(workers=2) as worker:
        assert isinstance(worker, figworker.FigurePool) and len(worker.workers) == 2


def test_a_dead_worker_leaves_the_figures_to_the_main_process(short_run, tmp_path):
    with figworker.started() as worker:
        assert worker is not None
        worker._proc.kill()
        worker._proc.join()
        short_run.save(tmp_path / "run")
    for stem in CARTESIAN:
        assert (tmp_path / "run" / f"{stem}.png").stat().st_size > 1000, stem


def test_figure_data_is_plain_data(short_run):
    import pickle

    data = figure_data(short_run)
    again = pickle.loads(pickle.dumps(data))
    assert again["names"] == short_run.robot.joint_names
    np.testing.assert_array_equal(again["arrays"]["q"], short_run.q)
    joint = {"t", "q_d", "q", "qd_d", "qd", "qdd_d", "qdd", "tau_cmd", "tau_s", "clipped"}
    assert set(again["arrays"]) == joint | {"x_d", "x", "x_err"}
    assert again["arms"].shape[0] == 5 and "cartesian_start" in again


STUDY = """
name = "small"
scenario = "joint"
plant = "analytic"
[settings]
"timing.duration" = 0.3
"output.dpi" = 40
[grid]
"controller.omega" = [40.0, 80.0]
[monte_carlo]
n = 2
seed = 2
[monte_carlo.parameters]
"controller.zeta" = { uniform = [0.8, 1.2] }
"""


def test_the_sweep_deals_its_figures_to_its_workers_the_same_as_in_process(tmp_path, capsys, monkeypatch):
    from lwrsim.study import studyfile
    from lwrsim.study.studyfile import Study, run_study

    path = tmp_path / "small.toml"
    path.write_text(STUDY)
    drawn_here: list[str] = []
    write = studyfile.write_study_figures

    def recorded(data, keys, out, dpi):
        drawn_here.extend(keys)
        return write(data, keys, out, dpi)

    monkeypatch.setattr(studyfile, "write_study_figures", recorded)
    assert main(["sweep", str(path), "--out", str(tmp_path / "cli")]) == 0, capsys.readouterr()
    assert drawn_here == []  # every figure went to the command's drawing processes
    run_study(Study.load(path), tmp_path / "api", progress_bar=False)  # no worker: all drawn here
    assert sorted(drawn_here) == ["controller.omega", "controller.zeta"]
    pngs = sorted(p.name for p in (tmp_path / "cli").glob("*.png"))
    assert pngs == ["fom_vs_controller_omega.png", "fom_vs_controller_zeta.png"]
    for name in pngs:
        assert (tmp_path / "cli" / name).read_bytes() == (tmp_path / "api" / name).read_bytes(), name


def test_a_pool_deals_out_calls_one_to_a_process_and_leaves_the_rest(tmp_path):
    pool = figworker.FigurePool(2)
    try:
        target = "lwrsim.viz.figworker:draw_run_figures"
        data = figure_data(lwrsim.run("joint", plant="analytic", **SHORT))
        jobs = [
            (str(tmp_path / d), data, 30, (stem,)) for d, stem in (("a", "positions"), ("b", "torques"), ("c", "x"))
        ]
        for d in "abc":
            (tmp_path / d).mkdir()
        assert pool.submit_calls(target, jobs) == 2  # the third is the caller's
        assert pool.wait()
    finally:
        pool.close()
    assert (tmp_path / "a" / "positions.png").stat().st_size > 500
    assert (tmp_path / "b" / "torques.png").stat().st_size > 500
    assert not list((tmp_path / "c").iterdir())
    assert not any(w._proc.is_alive() for w in pool.workers)  # closed: both stopped


def test_niced_workers_run_below_the_command(tmp_path):
    import os
    import time

    mine = os.getpriority(os.PRIO_PROCESS, 0)
    with figworker.started(nice=5) as worker:
        assert isinstance(worker, figworker.FigureWorker)
        deadline = time.monotonic() + 30
        while os.getpriority(os.PRIO_PROCESS, worker._proc.pid) == mine and time.monotonic() < deadline:
            time.sleep(0.05)  # it lowers itself first thing
        assert os.getpriority(os.PRIO_PROCESS, worker._proc.pid) == min(mine + 5, 19)
        assert worker.submit(tmp_path, figure_data(lwrsim.run("cartesian", plant="analytic", **SHORT)), 30)
        assert worker.wait()  # and draws as any other
    assert os.getpriority(os.PRIO_PROCESS, 0) == mine  # the command's own is untouched
    assert (tmp_path / "path.png").stat().st_size > 500


def test_a_failing_command_stops_its_worker_at_once():
    with pytest.raises(KeyboardInterrupt), figworker.started() as worker:
        assert worker is not None
        proc = worker._proc
        raise KeyboardInterrupt
    assert not proc.is_alive()
