"""Bad input, interrupts and output directories, as a user meets them on the
command line: every refusal is one `lwrsim: error: ...` line naming the field,
exit status 2, found before anything is allocated, run or written."""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import lwrsim
from lwrsim import _core
from lwrsim.cli.app import main
from lwrsim.output.writer import MARKER, OutputError, output_directory

try:
    import tomllib
except ImportError:  # pragma: no cover
    import tomli as tomllib
tomllib_loads = tomllib.loads

ROBOT_FILE = Path(lwrsim.__file__).parent / "data" / "robots" / "kuka_lwr4.toml"
QUICK = ["--plant", "analytic", "--no-figures", "--set", "timing.duration=0.2"]


def cli(capsys, *argv) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def refused(capsys, *argv, says=()) -> str:
    """Runs the command; it must end in one error line naming `says`, exit 2,
    without having run (nothing on stdout)."""
    rc, out, err = cli(capsys, *argv)
    assert rc == 2, (rc, out, err)
    assert err.endswith("\n") and all(line.startswith("lwrsim: error: ") for line in err.splitlines()), err
    assert "Traceback" not in err and out == "", (out, err)
    for word in says:
        assert word in err, (word, err)
    return err


# --- 2, 3, 4: sizes and counts, checked before allocation ----------------------------


@pytest.mark.parametrize(
    "argv, says",
    [
        (["run", "cartesian", "--plant", "analytic", "--set", "timing.ts=1e-7"], ["timing.ts = 1e-7", "limit"]),
        (["reference", "joint", "--set", "timing.ts=1e-12"], ["timing.ts = 1e-12", "limit"]),
        (["run", "joint", "--set", "plant.substeps=100000000"], ["plant.substeps", "<= 1000"]),
        (["run", "joint", "--set", "plant.substeps=99999999999999999999"], ["plant.substeps", "<= 1000"]),
        (["run", "joint", "--set", "timing.delay_samples=5000"], ["timing.delay_samples", "<= 250"]),
        (["run", "joint", "--set", "output.dpi=100000"], ["output.dpi", "<= 600"]),
        (["run", "joint", "--set", "timing.duration=1e300"], ["timing.duration", "limit"]),
        (["run", "joint", "--set", "reference.qd_max_deg_s=1e-300"], ["timing.duration", "limit"]),
        (["run", "joint", "--set", "reference.dwell=1e300"], ["timing.duration", "limit"]),
        (["run", "cartesian", "--set", "reference.dwell=1e300"], ["timing.duration", "limit"]),
    ],
)
def test_sizes_are_refused_before_anything_runs(capsys, tmp_path, argv, says):
    refused(capsys, *argv, "--out", str(tmp_path / "out"), says=says)
    assert not (tmp_path / "out").exists()


def test_one_rule_for_the_sample_count():
    limits = _core.LIMITS
    assert _core.sample_count(10.0, 1e-3, 7) == 10001
    rows = limits["max_log_values"] // 7
    assert _core.sample_count(rows - 1, 1.0, 7) == rows
    for duration, ts in ((rows, 1.0), (1e300, 1e-3), (np.nan, 1e-3), (1.0, 0.0), (1.0, np.inf)):
        with pytest.raises(_core.LimitError) as e:
            _core.sample_count(duration, ts, 7)
        assert e.value.field in ("timing.duration", "timing.ts")
    # The sampler of a trajectory obeys the same rule (it used to allocate first).
    traj = _core.JointTrajectory(np.zeros((2, 7)), np.ones(7), np.ones(7))
    with pytest.raises(_core.LimitError):
        traj.sample(1e-3, t_end=1e300)


def test_stability_check_cost_is_bounded():
    # The largest delay allowed is checked in a fraction of a second (no hang).
    from lwrsim.scenario import ctc_spectral_radius

    d = _core.LIMITS["max_delay_samples"]
    assert ctc_spectral_radius(400.0, 40.0, 1e-3, d) > 1.0  # unstable with so much delay
    refused_msg = lwrsim.Scenario.load("joint").with_settings
    with pytest.raises(lwrsim.ScenarioError, match="unstable"):
        refused_msg({"timing.delay_samples": d})


# --- 5: names --------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["../../x", "/tmp/x", "a/b", "..", ".hidden", "a\\b", "", "x" * 65, "nul\0"])
def test_a_scenario_name_is_a_name(name, tmp_path, capsys, monkeypatch):
    doc = lwrsim.Scenario.load("joint").resolved | {"name": name}
    with pytest.raises(lwrsim.ScenarioError, match="field 'name'"):
        lwrsim.Scenario.from_dict(doc)
    # From a file, through the command line: refused, and nothing written anywhere.
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "s.toml"
    path.write_text(
        Path(lwrsim.__file__)
        .parent.joinpath("data/scenarios/joint.toml")
        .read_text()
        .replace('name = "joint"', f'name = "{name}"'.replace("\\", "\\\\").replace("\0", "\\u0000"))
    )
    refused(capsys, "run", str(path), *QUICK, says=["field 'name'"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_names_that_are_names_pass():
    for name in ("joint", "my-run_2", "v1.2+fast"):
        assert lwrsim.Scenario.from_dict(lwrsim.Scenario.load("joint").resolved | {"name": name}).name == name


# --- 6: output directories -------------------------------------------------------------


def test_output_is_refused_before_the_run(capsys, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    refused(capsys, "run", "joint", *QUICK, "--out", str(f), says=["not a directory"])
    refused(capsys, "run", "joint", *QUICK, "--out", str(f / "sub"), says=["not a directory"])
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    refused(capsys, "run", "joint", *QUICK, "--out", str(other), says=["not empty", "not an lwrsim output"])
    refused(capsys, "reference", "joint", "--out", str(other), says=["not empty"])
    refused(capsys, "compare", "joint", "--out", str(other), says=["not empty"])
    assert os.listdir(other) == ["notes.txt"] and f.read_text() == "x"
    refused(capsys, "run", "joint", *QUICK, "--out", str(tmp_path / ("n" * 300)), says=["too long"])


def test_a_run_that_fails_leaves_no_folders_behind(tmp_path):
    """The output's parent folders are made when the writing starts, not before the
    run: a run that stops on the way (here: its controller fails) leaves nothing."""

    def fails(t, m, ref):
        if t > 0.1:
            raise RuntimeError("the controller gave up")
        return np.zeros(7)

    with pytest.raises(RuntimeError, match="gave up"):
        lwrsim.run(
            "joint",
            plant="analytic",
            controller=fails,
            out=tmp_path / "runs" / "deep" / "r",
            timing__duration=0.3,
            output__figures=False,
        )
    assert list(tmp_path.iterdir()) == []


def test_a_previous_run_is_replaced_only_with_force(capsys, tmp_path):
    out = tmp_path / "run"
    assert cli(capsys, "run", "joint", *QUICK, "--out", str(out))[0] == 0
    assert (out / MARKER).is_file() and (out / "summary.json").is_file()
    (out / "stray.txt").write_text("from before")
    refused(capsys, "run", "joint", *QUICK, "--out", str(out), says=["--force"])
    assert (out / "stray.txt").exists()
    assert cli(capsys, "run", "joint", *QUICK, "--out", str(out), "--force")[0] == 0
    assert not (out / "stray.txt").exists() and (out / "summary.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temporary left behind
    empty = tmp_path / "empty"
    empty.mkdir()
    assert cli(capsys, "reference", "joint", "--no-figures", "--out", str(empty))[0] == 0


@pytest.mark.parametrize("mask", [0o022, 0o027])
def test_files_follow_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        lwrsim.run("joint", plant="analytic", out=tmp_path / "r", timing__duration=0.2, output__figures=False)
    finally:
        os.umask(old)
    for p in (tmp_path / "r").iterdir():
        assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask, p
    assert stat.S_IMODE((tmp_path / "r").stat().st_mode) == 0o777 & ~mask


def test_a_failure_while_writing_leaves_no_output(tmp_path):
    out = tmp_path / "r"
    with pytest.raises(OSError, match="disk full"):
        with output_directory(out, "run") as d:
            (d / "summary.json").write_text("{}")
            raise OSError(28, "disk full")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(OutputError):
        with output_directory(tmp_path / "..", "run"):
            pass


def test_a_killed_writer_never_leaves_a_complete_looking_directory(tmp_path):
    """SIGKILL in the middle of writing (no cleanup can run): the target does not
    exist; only a hidden .NAME.partial-* folder is left."""
    code = textwrap.dedent(f"""
        import sys, time
        from lwrsim.output.writer import output_directory
        with output_directory({str(tmp_path / "r")!r}, "run") as d:
            (d / "summary.json").write_text("{{}}")
            print("writing", flush=True)
            time.sleep(60)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "writing"
    p.kill()
    p.wait(timeout=30)
    left = [q.name for q in tmp_path.iterdir()]
    assert "r" not in left and len(left) == 1 and left[0].startswith(".r.partial-"), left


def _start_long_run(tmp_path: Path) -> subprocess.Popen:
    """A run of 2e6 samples (a few seconds), started and past its announcement line."""
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "lwrsim",
            "run",
            "joint",
            "--plant",
            "analytic",
            "--no-figures",
            "--set",
            "timing.duration=2000",
            "--out",
            str(tmp_path / "long"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
        env=env,
    )
    assert "2000001 samples" in p.stderr.readline()  # written just before the loop starts
    return p


@pytest.mark.parametrize(
    "sig, status, line", [(signal.SIGINT, 130, "lwrsim: interrupted\n"), (signal.SIGTERM, 128 + signal.SIGTERM, "")]
)
def test_an_interrupted_run_stops_with_one_line_and_writes_nothing(tmp_path, sig, status, line):
    p = _start_long_run(tmp_path)
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    assert p.returncode == status, (out, err)
    assert err == line and out == ""  # stopped in the loop: no summary printed, no traceback
    assert list(tmp_path.iterdir()) == []  # neither the run nor a temporary


# --- 7: every error a user can cause is one line, exit 2 --------------------------------


@pytest.mark.parametrize(
    "exc",
    [
        FileExistsError(17, "File exists", "x"),
        NotADirectoryError(20, "Not a directory"),
        PermissionError(13, "Permission denied", "/x"),
        OSError(36, "File name too long"),
        _core.SimulationError("diverged"),
        lwrsim.ScenarioError("bad"),
    ],
)
def test_the_error_boundary(capsys, monkeypatch, exc):
    def boom(args):
        raise exc

    monkeypatch.setattr("lwrsim.cli.model._cmd_list", boom)
    refused(capsys, "list")


@pytest.mark.parametrize(
    "exc",
    [
        OverflowError("int too big to convert"),
        MemoryError(),
        RecursionError("deep"),
        np.linalg.LinAlgError("Eigenvalues did not converge"),
        ValueError("plain"),
    ],
)
def test_anything_else_at_the_boundary_is_a_bug(capsys, monkeypatch, exc):
    """Every size is bounded and every input checked before use, so these reach
    the boundary only through a bug: reported as one (lwrsim.errors.USER_ERRORS)."""
    from lwrsim.cli.app import BUG_REPORT

    def boom(args):
        raise exc

    monkeypatch.setattr("lwrsim.cli.model._cmd_list", boom)
    rc, out, err = cli(capsys, "list")
    assert rc == 1 and "Traceback" in err and err.rstrip().endswith(BUG_REPORT)


def test_interrupt_at_the_boundary(capsys, monkeypatch):
    def stop(args):
        raise KeyboardInterrupt

    monkeypatch.setattr("lwrsim.cli.model._cmd_list", stop)
    assert cli(capsys, "list") == (130, "", "lwrsim: interrupted\n")


def _robot_with(tmp_path: Path, old: str, new: str) -> Path:
    text = ROBOT_FILE.read_text()
    assert old in text
    p = tmp_path / "robot.toml"
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.mark.parametrize(
    "old, new, says",
    [
        ("M = 4.1948152162", "M = 1e-300", "parameters.M"),
        ("r = 0.4", "r = 1e300", "mdh.r"),
        ("d = 0.0", "d = 2.7e11", "mdh.d"),
        ("XX = 0.0160015908", "XX = 1e200", "parameters.XX"),
        ('name = "kuka_lwr4"', 'name = "deep"\nx = ' + "[" * 100_000 + "]" * 100_000, "nested too deeply"),
        ("gravity = [0.0, 0.0, -9.81]", "gravity = [" + "1.0, " * 1_000_000 + "]", "gravity"),
    ],
)
def test_robot_files_out_of_physical_bounds(capsys, tmp_path, old, new, says):
    err = refused(capsys, "robot", str(_robot_with(tmp_path, old, new)), says=[says])
    assert len(err) < 600  # a message quotes the input briefly


def test_robot_built_directly_is_refused():
    r = lwrsim.Robot.load()
    with pytest.raises(TypeError, match="Robot.load"):
        lwrsim.Robot(r.name, r.joint_names, r.mdh, r.parameters(), np.zeros((7, 5)), r.gravity_vector, r.base, r.tool)


def test_command_arity_errors_are_exit_2(capsys):
    refused(capsys, "dgm", "0", "0", "0", says=["7 joints", "3 values"])
    refused(capsys, "igm", "0.5", "0", "0.3", "180", "15", "180", "--deg", "--seed", "1", "2", says=["--seed"])


# --- 9: the API ------------------------------------------------------------------------


def test_non_finite_results_are_errors():
    r = lwrsim.Robot.load()
    z = np.zeros(7)
    with pytest.raises(ValueError, match="idm"):
        r.idm(z, np.full(7, 1e200), z)
    with pytest.raises(ValueError, match="forward"):
        r.forward(z, z, np.full(7, 1e308))
    with pytest.raises(ValueError, match="idm_batch"):
        r.idm_batch(np.zeros((2, 7)), np.full((2, 7), 1e200), np.zeros((2, 7)))


def test_complex_input_is_refused_not_truncated():
    """numpy would cast a complex array to its real part with only a warning."""
    r = lwrsim.Robot.load()
    z = np.zeros(7)
    for call in (
        lambda: r.idm(z + 0j, z, z),
        lambda: r.inertia(z.astype(complex)),
        lambda: r.forward(z, z, [0, 0, 0, 0, 0, 0, 1j]),
        lambda: r.dgm(z + 1j),
        lambda: r.idm_batch(np.zeros((2, 7), complex), np.zeros((2, 7)), np.zeros((2, 7))),
    ):
        with pytest.raises(TypeError, match="real|complex"):
            call()
    assert np.array_equal(r.idm(z.astype(np.float32), [0] * 7, np.zeros(7, int)), r.idm(z, z, z))  # real dtypes convert


def test_igm_arguments():
    r = lwrsim.Robot.load()
    t = r.dgm(np.full(7, 0.3))
    with pytest.raises(ValueError, match="complex"):
        r.igm(t + 0j, np.zeros(7))
    bad = t.copy()
    bad[3] = [1, 0, 0, 1]
    with pytest.raises(ValueError, match="last row"):
        r.igm(bad, np.zeros(7))
    with pytest.raises(ValueError, match="max_iter"):
        r.igm(t, np.zeros(7), max_iter=-1)
    with pytest.raises(IndexError, match="joint index"):
        r.link_parameters(50)
    with pytest.raises(ValueError, match="samples"):
        r.base_parameters(samples=1)


# --- 11, 13: what a run writes and says -------------------------------------------------


def test_the_resolved_scenario_reruns_from_anywhere(tmp_path, monkeypatch, capsys):
    src = tmp_path / "src"
    (src / "robots").mkdir(parents=True)
    (src / "robots" / "mine.toml").write_text(ROBOT_FILE.read_text())
    (src / "s.toml").write_text(
        textwrap.dedent("""
        name = "relative"
        [robot]
        name = "robots/mine.toml"
        [reference]
        points_deg = [[0, 0, 0, 0, 0, 0, 0], [10, 10, 10, 10, 10, 10, 10]]
        qdd_max = 5.0
        [controller]
        type = "computed_torque"
        """)
    )
    monkeypatch.chdir(src)
    assert (
        cli(capsys, "run", "s.toml", "--no-figures", "--out", str(tmp_path / "a"), "--set", "controller.omega=30")[0]
        == 0
    )
    monkeypatch.chdir(tmp_path / "a")
    text = (tmp_path / "a" / "scenario.toml").read_text()
    assert "controller.omega = 30" in text and 'name = "robot.toml"' in text
    assert cli(capsys, "run", str(tmp_path / "a" / "scenario.toml"), "--out", str(tmp_path / "b"))[0] == 0
    a, b = np.load(tmp_path / "a" / "timeseries.npz"), np.load(tmp_path / "b" / "timeseries.npz")
    assert all(np.array_equal(a[k], b[k]) for k in a.files)


def test_what_a_run_writes_and_says(capsys, tmp_path):
    rc, out, _ = cli(capsys, "run", "joint", *QUICK, "--out", str(tmp_path / "r"))
    assert rc == 0 and "figures" not in out.splitlines()[-1]
    header = (tmp_path / "r" / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert "tau_ctrl_A1" in header
    body = (tmp_path / "r" / "timeseries.csv").read_text()
    assert ",-0," not in body and ",-0\n" not in body
    assert not list((tmp_path / "r").glob("*.png"))
    rc, out, _ = cli(capsys, "run", "joint", *QUICK, "--no-csv", "--out", str(tmp_path / "n"))
    assert rc == 0 and not (tmp_path / "n" / "timeseries.csv").exists() and (tmp_path / "n" / "timeseries.npz").exists()
    rc, out, _ = cli(capsys, "dgm", "0", "0", "0", "0", "0", "0", "0")
    assert rc == 0 and "-0.000000" not in out


def test_python_m_lwrsim_and_version():
    p = subprocess.run([sys.executable, "-m", "lwrsim", "--version"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and p.stdout.strip() == f"lwrsim {lwrsim.__version__}"


# --- 20: the MuJoCo release ------------------------------------------------------------


def test_mujoco_outside_the_tested_range_is_a_named_error(monkeypatch, capsys, tmp_path):
    import mujoco

    from lwrsim.plants import mujoco as mj

    mj.check_mujoco_version()  # the installed one is in range
    for version in ("3.0.0", "4.2.0", "5.0.1", "dev"):
        with pytest.raises(mj.MujocoVersionError, match=version):
            mj.check_mujoco_version(version)
    monkeypatch.setattr(mujoco, "__version__", "9.0.0")
    with pytest.raises(mj.MujocoVersionError):
        mj.MujocoPlant(lwrsim.Robot.load())
    refused(
        capsys,
        "run",
        "joint",
        "--set",
        "timing.duration=0.1",
        "--no-figures",
        "--out",
        str(tmp_path / "r"),
        says=["MuJoCo 9.0.0"],
    )
    # The requirement says the same range.
    import tomllib

    deps = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]["dependencies"]
    lo, hi = mj.MUJOCO_TESTED
    assert f"mujoco>={'.'.join(map(str, lo))},<{'.'.join(map(str, hi))}" in deps


# --- 16, 18: a run that is not tracking says so ----------------------------------------


def test_a_run_on_its_torque_limit_says_so(capsys, tmp_path):
    text = ROBOT_FILE.read_text()
    i = text.rindex("tau_max = ")
    weak = tmp_path / "weak.toml"
    weak.write_text(text[:i] + "tau_max = 3.0" + text[text.index("\n", i) :])  # A7's drive: 3 N*m
    rc, out, _ = cli(
        capsys, "run", "joint", "--plant", "analytic", "--set", f"robot.name={weak}", "--out", str(tmp_path / "r")
    )
    assert rc == 0 and "WARNING: joint A7: the command is on the torque limit" in out
    import json

    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert any("A7" in w and "torque limit" in w for w in summary["warnings"])
    # ... and on its figures, in red at the bottom.
    from matplotlib.image import imread

    img = imread(tmp_path / "r" / "torques.png")
    bottom = img[-int(img.shape[0] * 0.02) :, :, :3]
    red = (bottom[..., 0] > 0.8) & (bottom[..., 1] < 0.3) & (bottom[..., 2] < 0.3)
    assert red.sum() > 50


def test_run_warnings_for_joint_limits():
    from lwrsim.output.result import run_warnings

    robot = lwrsim.Robot.load()
    n, k = robot.dof, 1000
    arrays = {
        "t": np.arange(k) * 1e-3,
        "clipped": np.zeros((k, n), bool),
        "q_d": np.zeros((k, n)),
        "q": np.zeros((k, n)),
    }
    assert run_warnings(arrays, robot) == []
    arrays["q_d"][500:, 5] = robot.q_max[5]
    arrays["q"][600:, 5] = robot.q_max[5] + 0.01
    w = run_warnings(arrays, robot)
    assert any("A6" in x and "reference is on its position limit for 0.500 s" in x for x in w), w
    assert any("A6" in x and "past its limit" in x for x in w), w


# --- 15: one truth for X_d ---------------------------------------------------------------


def test_reference_and_run_write_the_same_desired_pose():
    ref = lwrsim.reference("cartesian")
    result = lwrsim.run("cartesian", plant="analytic")
    k = len(ref["t"])
    np.testing.assert_array_equal(ref["t"], result.t[:k])
    np.testing.assert_allclose(ref["x_d"], result.x_d[:k], rtol=0, atol=1e-12)
    # During the joint approach from q = 0 the tool is where q_d puts it (z = 0.79 m at t = 0).
    robot = lwrsim.Robot.load()
    np.testing.assert_allclose(ref["x_d"][0], robot.pose(ref["q_d"][0]), atol=1e-12)


# --- 14: the IGM report and the README's ik example --------------------------------------


def test_igm_reports_the_true_smallest_singular_value():
    r = lwrsim.Robot.load()
    x = np.array([0.5, 0.0, 0.3, np.pi, np.radians(15), np.pi])
    for seed in (np.zeros(7), np.where(np.arange(7) % 2, -0.5, 0.5), np.full(7, 0.3)):
        q, rep = r.igm(x, seed)
        sigma = np.linalg.svd(r.jacobian(q), compute_uv=False)[-1]
        assert rep.sigma_min == pytest.approx(sigma, rel=1e-9)


def test_the_readme_ik_example_gives_the_natural_posture(capsys):
    rc, out, _ = cli(capsys, "igm", "0.5", "0", "0.3", "180", "15", "180", "--deg")
    assert rc == 0
    line = next(x for x in out.splitlines() if x.startswith("q (deg)"))
    q = np.array([float(v) for v in line.split("[")[1].rstrip("]").split()])
    robot = lwrsim.Robot.load()
    np.testing.assert_allclose(q[[0, 2, 4, 6]], 0.0, atol=1e-3)  # no twist of the redundant joints
    assert np.all(np.radians(np.abs(q)) < np.minimum(-robot.q_min, robot.q_max) - 0.1)  # none near its limit


# --- 13: every mistake of a scenario file is reported --------------------------------------


def test_every_mistake_of_a_scenario_file_is_reported(capsys, tmp_path):
    doc = textwrap.dedent("""
        name = "several"
        colour = "blue"
        [plant]
        type = "analytic"
        substeps = 0
        [reference]
        points_deg = [[0, 0, 0, 0, 0, 0, 0], [10, 10, 10, 10, 10, 10, 10]]
        qd_max = -1
        [controller]
        type = "computed_torque"
        omega = "fast"
        [output]
        dpi = 5
        """)
    (tmp_path / "s.toml").write_text(doc)
    err = refused(capsys, "run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "r"))
    lines = err.splitlines()
    for field in ("'colour'", "'plant.substeps'", "'reference.qd_max'", "'controller.omega'", "'output.dpi'"):
        assert sum(field in line for line in lines) == 1, (field, err)
    with pytest.raises(lwrsim.ScenarioError) as e:
        lwrsim.Scenario.load(tmp_path / "s.toml")
    assert len(e.value.errors) == len(lines)


def test_a_cartesian_run_shorter_than_its_approach(capsys, tmp_path):
    # Found by the property tests: the Cartesian statistics of an empty phase.
    rc, out, err = cli(
        capsys,
        "run",
        "cartesian",
        "--plant",
        "analytic",
        "--no-figures",
        "--set",
        "timing.duration=0.05",
        "--out",
        str(tmp_path / "r"),
    )
    assert rc == 0, err
    import json

    assert (
        "before the Cartesian phase" in json.loads((tmp_path / "r" / "summary.json").read_text())["cartesian"]["note"]
    )


# --- 12: offsets at the torque limit, one rule on both plants ----------------------------


def test_offsets_at_the_torque_limit_are_the_same_on_both_plants():
    from lwrsim.plants.mujoco import MujocoPlant

    doc = tomllib_loads(ROBOT_FILE.read_text())
    doc["joints"][0]["parameters"]["offm"] = 5.0
    robot = lwrsim.Robot.from_dict(doc).without_friction()
    tau = -robot.tau_max  # a command on its limit (the loop has clipped it)
    q0, z = np.zeros(7), np.zeros(7)
    mj = MujocoPlant(robot, friction=False)
    mj.reset(q0, z)
    mj.step(tau, 1e-3)
    applied_mj = mj.data.qfrc_actuator.copy()
    an = _core.AnalyticPlant(robot)
    an.reset(q0, z)
    an.step(tau, 1e-3)
    # Both apply tau - offm unclipped: joint 1 gets -tau_max - 5 on MuJoCo, as in the analytic model.
    assert applied_mj[0] == pytest.approx(-robot.tau_max[0] - 5.0)
    qd_mj, qd_an = mj.measurement()[1], an.measurement()[1]
    np.testing.assert_allclose(qd_mj, qd_an, rtol=1e-3, atol=1e-9)


# --- 17: a Cartesian run reports its errors per phase ------------------------------------


def test_cartesian_errors_per_phase(capsys, tmp_path):
    rc, out, _ = cli(capsys, "run", "cartesian", "--plant", "analytic", "--no-figures", "--out", str(tmp_path / "r"))
    assert rc == 0
    assert any(line.startswith("approach (0.000 to ") for line in out.splitlines())
    assert any(line.startswith("cartesian (") and "at the tool" in line for line in out.splitlines())
    import json

    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    t0 = s["reference"]["cartesian_start"]
    assert s["phases"]["approach"]["end"] < t0 <= s["phases"]["cartesian"]["start"]
    assert t0 <= s["cartesian"]["t_max_orientation_error"] <= s["phases"]["cartesian"]["end"]
    worst = max(max(p["max_position_error"].values()) for p in s["phases"].values())
    assert worst == pytest.approx(s["max_position_error"])


def test_decimated_output(capsys, tmp_path):
    rc, _, _ = cli(capsys, "run", "joint", *QUICK, "--decimate", "10", "--out", str(tmp_path / "r"))
    assert rc == 0
    z = np.load(tmp_path / "r" / "timeseries.npz")
    assert len(z["t"]) == 21 and z["t"][1] == pytest.approx(0.01)  # 201 samples, every 10th kept
    assert len((tmp_path / "r" / "timeseries.csv").read_text().splitlines()) == 22
    refused(capsys, "run", "joint", *QUICK, "--decimate", "0", "--out", str(tmp_path / "s"), says=["output.decimate"])
