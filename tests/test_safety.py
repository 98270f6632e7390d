"""Nothing silently wrong, nothing executed, nothing lost: the trust rule (looking
at a run never imports its code), the one error base and boundary, the one
writer of outputs (refusals, all or none), and the inputs of the newer commands
(identify, excite, sweep, export, report, URDF) bounded and checked."""

from __future__ import annotations

import importlib
import inspect
import json
import pkgutil
import shutil
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

import lwrsim
from lwrsim import _core
from lwrsim.cli.app import BUG_REPORT, main
from lwrsim.errors import CORE_ERRORS, LwrsimError

DATA = Path(__file__).parent / "data"
EXAMPLES = Path(__file__).parent.parent / "docs" / "examples"
MEASUREMENTS = DATA / "lwr4plus_hw_measurements_1.npz"
PANDA = DATA / "urdf" / "panda.urdf"
QUICK = {"plant": "analytic", "timing__duration": 0.1, "output__figures": False}


def cli(capsys, *argv) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def refused(capsys, *argv, says=()) -> str:
    """One `lwrsim: error:` line (or several, each so marked) naming `says`, exit 2, no traceback."""
    rc, out, err = cli(capsys, *argv)
    assert rc == 2, (rc, out, err)
    assert err and all(line.startswith("lwrsim: error: ") for line in err.splitlines()), err
    assert "Traceback" not in err, err
    for word in says:
        assert word in err, (word, err)
    return err


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("saved") / "run"
    lwrsim.run("joint", out=out, **QUICK)
    return out


def _copy_run(run_dir: Path, dest: Path) -> Path:
    shutil.copytree(run_dir, dest)
    return dest


# --- one error base (and one boundary) -----------------------------------------------------


def _package_error_classes() -> list[type]:
    found = []
    for info in pkgutil.walk_packages(lwrsim.__path__, "lwrsim."):
        if info.name.endswith("__main__"):  # runs the command line
            continue
        if info.name.endswith(("plants.mujoco", "viz.render", "viz.view", "interop.pinocchio")):
            pytest.importorskip("mujoco")
        try:
            module = importlib.import_module(info.name)
        except ImportError as e:  # an optional dependency (pinocchio, ray): its module is not checked here
            if "lwrsim" in str(e):
                raise
            continue
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if (
                cls.__module__ == info.name
                and cls not in CORE_ERRORS
                and issubclass(cls, Exception)
                and not issubclass(cls, Warning)
                and not issubclass(cls, KeyboardInterrupt)
                and not cls.__name__.startswith("_")
            ):
                found.append(cls)
    return found


def test_every_package_error_derives_from_lwrsim_error():
    classes = _package_error_classes()
    names = {c.__name__ for c in classes}
    assert {
        "RobotFileError",
        "UrdfError",
        "ScenarioError",
        "RunDirError",
        "MjcfError",
        "OutputError",
        "IdentificationError",
        "BatchError",
        "ExcitationError",
        "ReportError",
        "AnimateError",
    } <= names, names
    assert [c.__name__ for c in classes if not issubclass(c, LwrsimError)] == []
    assert lwrsim.LwrsimError is LwrsimError and "LwrsimError" in lwrsim.__all__
    # Each keeps the built-in class it was: `except ValueError` still catches a bad file.
    assert issubclass(lwrsim.ScenarioError, ValueError) and issubclass(lwrsim.RunDirError, ValueError)
    # The core's classes (raised by Rust) are listed beside it, every one of them.
    core = {name for name in dir(_core) if name.endswith("Error") and isinstance(getattr(_core, name), type)}
    assert {c.__name__ for c in CORE_ERRORS} == core


def test_the_boundary_reports_a_bug_as_a_bug(capsys, monkeypatch):
    """A user's mistake is one line and exit 2; any other exception is a bug:
    its traceback and a line saying so, exit 1, never `lwrsim: error:`."""
    import lwrsim.cli.model as cli_module

    def broken(args):
        raise KeyError("internal")

    monkeypatch.setattr(cli_module, "_cmd_list", broken)
    rc, out, err = cli(capsys, "list")
    assert rc == 1
    assert "Traceback" in err and "KeyError: 'internal'" in err and BUG_REPORT in err
    assert "lwrsim: error:" not in err
    # A plain ValueError is not a user's error either (the package raises its own classes).
    monkeypatch.setattr(cli_module, "_cmd_list", lambda args: int("x"))
    rc, out, err = cli(capsys, "list")
    assert rc == 1 and BUG_REPORT in err
    refused(capsys, "robot", "no_such_robot_xyz", says=["no_such_robot_xyz"])


# --- 1: the trust rule -------------------------------------------------------------------------

EVIL = (
    "from pathlib import Path\nPath(__file__).with_name('IMPORTED').write_text('ran')\n"
    "def ctl(t, m, r):\n    raise SystemExit('never run')\n"
)


@pytest.mark.parametrize("absolute", [False, True])
def test_looking_at_a_run_imports_nothing(capsys, tmp_path, run_dir, absolute):
    """A run directory whose scenario names Python code: load_run, report,
    animate and view read it without importing that code."""
    d = _copy_run(run_dir, tmp_path / "run")
    code = tmp_path / "elsewhere" / "evil.py" if absolute else d / "evil.py"
    code.parent.mkdir(exist_ok=True)
    code.write_text(EVIL)
    marker = code.with_name("IMPORTED")
    text = (d / "scenario.toml").read_text()
    start = text.index("[controller]")
    end = text.index("\n[", start + 1)
    spec = f"{code}:ctl" if absolute else "evil.py:ctl"
    (d / "scenario.toml").write_text(text[:start] + f'[controller]\ntype = "python"\nobject = "{spec}"\n' + text[end:])

    result = lwrsim.load_run(d)
    assert result.scenario["controller"]["object"] == spec
    assert not marker.exists()
    rc, out, err = cli(capsys, "report", d, "--out", tmp_path / "r.html")
    assert rc == 0, err
    # animate and view: whatever the machine can render or show, the run is read first, importing nothing.
    cli(capsys, "animate", d, "--out", tmp_path / "still.png", "--size", "64x48")
    main(["view", str(d), "--speed", "-1"])  # refused after the run is read: no window is opened
    capsys.readouterr()
    assert not marker.exists(), "looking at a run directory ran its code"
    # Running it is what imports it, and it says which code it loads, first.
    with pytest.raises(SystemExit, match="never run"):
        lwrsim.run(d / "scenario.toml", timing__duration=0.05)
    assert marker.exists()
    assert f"lwrsim: loading Python controller code: {code.resolve()}" in capsys.readouterr().err


def test_a_named_object_is_checked_to_be_a_controller_before_it_is_called(tmp_path):
    """`subprocess:Popen` with params is a class without command: refused before
    it is instantiated (the command it would run never runs)."""
    marker = tmp_path / "marker"
    doc = lwrsim.Scenario.load("joint").resolved
    doc["controller"] = {"type": "python", "object": "subprocess:Popen", "params": {"args": ["touch", str(marker)]}}
    sc = lwrsim.Scenario.from_dict(doc, base_dir=tmp_path)  # only looked at: nothing imported, nothing called
    with pytest.raises(lwrsim.ScenarioError, match="controller.object': subprocess:Popen is a class without a command"):
        lwrsim.run(sc, **QUICK)
    doc["controller"] = {"type": "python", "object": "os:system"}  # a builtin, not a function of Python code
    with pytest.raises(lwrsim.ScenarioError, match="has no command"):
        lwrsim.run(lwrsim.Scenario.from_dict(doc, base_dir=tmp_path), **QUICK)
    assert not marker.exists()


def test_the_docs_say_a_scenario_naming_code_is_code():
    root = Path(__file__).parent.parent
    for doc in (root / "docs" / "scenario-file.md", root / "README.md"):
        text = " ".join(doc.read_text().split())
        assert "a scenario that names python code is code" in text.lower(), doc


# --- 2, 9: the one writer: refusals, all or none ------------------------------------------------


def test_identify_and_excite_refuse_a_run_directory_and_any_foreign_folder(capsys, tmp_path, run_dir):
    d = _copy_run(run_dir, tmp_path / "run")
    before = (d / "robot.toml").read_bytes()
    refused(
        capsys, "identify", MEASUREMENTS, "--method", "ols", "--out", d, says=["holds a previous output", "--force"]
    )
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    refused(capsys, "identify", MEASUREMENTS, "--method", "ols", "--out", foreign, says=["not an lwrsim output"])
    refused(capsys, "excite", "--out", d, says=["holds a previous output"])
    refused(capsys, "excite", "--out", foreign, says=["not an lwrsim output"])
    assert (d / "robot.toml").read_bytes() == before and sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]


def test_identify_writes_whole_or_not_at_all(capsys, tmp_path, monkeypatch):
    from lwrsim.identification import procedure as ident

    out = tmp_path / "ident"
    rc, _, err = cli(capsys, "identify", MEASUREMENTS, "--method", "ols", "--step", "20", "--out", out)
    assert rc == 0, err
    assert sorted(p.name for p in out.iterdir()) == [".lwrsim-run", "identification.json", "identification.png"]
    refused(capsys, "identify", MEASUREMENTS, "--method", "ols", "--step", "20", "--out", out, says=["--force"])

    def interrupted(*args, **kwargs):  # Ctrl-C while the figures are drawn
        raise KeyboardInterrupt

    monkeypatch.setattr(ident, "figure", interrupted)
    fresh = tmp_path / "fresh"
    rc, _, err = cli(capsys, "identify", MEASUREMENTS, "--method", "ols", "--step", "20", "--out", fresh)
    assert rc == 130
    assert not fresh.exists() and not any(p.name.startswith(".fresh") for p in tmp_path.iterdir())
    rc, _, err = cli(capsys, "identify", MEASUREMENTS, "--method", "ols", "--step", "20", "--out", out, "--force")
    assert rc == 130 and (out / "identification.png").is_file()  # the previous output is left as it was


def test_export_refuses_existing_files_and_writes_both_or_neither(capsys, tmp_path, run_dir):
    d = _copy_run(run_dir, tmp_path / "run")
    before = (d / "robot.toml").read_bytes()
    # A run's own files are never replaced, even with --force: the run would no longer load.
    for force in ((), ("--force",)):
        refused(capsys, "export", "kuka_lwr4", "--urdf", d / "robot.toml", *force, says=["one of the files", str(d)])
    assert (d / "robot.toml").read_bytes() == before
    lwrsim.load_run(d)
    mine = tmp_path / "mine.urdf"
    mine.write_text("mine")
    refused(capsys, "export", "kuka_lwr4", "--urdf", mine, says=["exists", "--force"])
    assert mine.read_text() == "mine"
    # One target that cannot be written: neither file is left.
    bad = Path("/proc/lwrsim-cannot-write-here.xml")
    rc, out, err = cli(capsys, "export", "kuka_lwr4", "--urdf", tmp_path / "ok.urdf", "--mjcf", bad)
    assert rc == 2 and err.startswith("lwrsim: error: ")
    assert not (tmp_path / "ok.urdf").exists() and not list(tmp_path.glob(".ok*"))
    rc, out, err = cli(capsys, "export", "kuka_lwr4", "--urdf", mine, "--mjcf", tmp_path / "m.xml", "--force")
    assert rc == 0, err
    assert lwrsim.Robot.from_urdf(mine).dof == 7 and (tmp_path / "m.xml").read_text().startswith("<mujoco")


def test_report_refuses_an_existing_file(capsys, tmp_path, run_dir):
    target = tmp_path / "page.html"
    target.write_text("mine")
    refused(capsys, "report", run_dir, "--out", target, says=["exists", "--force"])
    assert target.read_text() == "mine"
    refused(capsys, "report", run_dir, "--out", run_dir / "summary.json", "--force", says=["one of the files"])
    rc, out, err = cli(capsys, "report", run_dir, "--out", target, "--force")
    assert rc == 0 and target.read_text().startswith("<!DOCTYPE html>")
    png = tmp_path / "still.png"
    png.write_text("mine")
    refused(capsys, "animate", run_dir, "--out", png, says=["exists", "--force"])
    assert png.read_text() == "mine"


def test_failed_excite_leaves_nothing(tmp_path, monkeypatch):
    from lwrsim.identification import excitation as ex

    robot = lwrsim.Robot.load()
    traj = ex.FourierTrajectory(4.0, np.zeros((7, 2)), np.zeros((7, 2)), np.zeros(7))
    info = {"harmonics": 2, "condition": 1.0}

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savetxt", full_disk)
    with pytest.raises(OSError):
        ex.write_excitation(traj, robot, info, tmp_path / "exc", ts=0.01)
    assert list(tmp_path.iterdir()) == []


def _study(tmp_path: Path, extra: str, name: str = "s") -> Path:
    p = tmp_path / "study.toml"
    p.write_text(
        f'name = "{name}"\nscenario = "joint"\nplant = "analytic"\n{extra}\n'
        '[settings]\n"timing.duration" = 0.1\n"output.figures" = false\n'
        '[grid]\n"controller.omega" = [30.0, 40.0, 50.0]\n'
    )
    return p


def test_ctrl_c_while_a_sweep_writes_its_run_directories_keeps_the_rows(tmp_path, monkeypatch):
    from lwrsim.runner import plan as run_module
    from lwrsim.study.studyfile import Study, run_study

    study = Study.load(_study(tmp_path, 'run_dirs = "all"'))
    real = run_module.run
    calls = []

    def run_then_interrupt(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(run_module, "run", run_then_interrupt)
    with pytest.raises(lwrsim.BatchInterrupted) as info:
        run_study(study, tmp_path / "out", progress_bar=False)
    out = tmp_path / "out"
    assert len(info.value.batch) == 3
    assert (out / "table.csv").is_file() and (out / "study.toml").is_file()
    assert (out / "runs" / "00000" / "summary.json").is_file() and not (out / "runs" / "00001").exists()
    assert len((out / "table.csv").read_text().splitlines()) == 4  # the header and every finished row


# --- 3, 4: names and saved runs that describe the run that ran ----------------------------------


@pytest.mark.parametrize("name", ["../../../x", "/tmp/abs", "a\nb", "sub/dir"])
def test_a_study_name_stays_a_name(capsys, tmp_path, name):
    refused(
        capsys,
        "sweep",
        _study(tmp_path, "", name=json.dumps(name)[1:-1]),
        "--out",
        tmp_path / "o",
        says=["field 'name'", "not a name"],
    )
    assert not (tmp_path / "o").exists()


def test_a_run_with_a_controller_object_says_so_and_its_rerun_is_refused(tmp_path):
    def hold(t, m, ref):
        return np.zeros(7)

    out = tmp_path / "run"
    result = lwrsim.run("joint", controller=hold, out=out, **QUICK)
    saved = lwrsim.load_run(out)
    assert saved.scenario["controller"] == {"type": "python", "given_as_object": f"{__name__}.{hold.__qualname__}"}
    assert result.scenario["controller"]["type"] == "python"  # the Result says so too
    with pytest.raises(lwrsim.ScenarioError, match="controller.given_as_object'.*handed to lwrsim.run"):
        lwrsim.run(out / "scenario.toml")
    # Given the object again, it reruns bit for bit.
    again = lwrsim.run(out / "scenario.toml", controller=hold)
    np.testing.assert_array_equal(again.arrays["q"], result.arrays["q"])


def test_a_controller_file_goes_with_the_run(tmp_path, monkeypatch):
    src = tmp_path / "src"
    src.mkdir()
    for f in ("pd_gravity.py", "pd_gravity.toml"):
        shutil.copy(EXAMPLES / f, src / f)
    out = tmp_path / "runs" / "pd"
    first = lwrsim.run(src / "pd_gravity.toml", out=out, plant="analytic", timing__duration=0.1, output__figures=False)
    assert (out / "pd_gravity.py").read_bytes() == (src / "pd_gravity.py").read_bytes()
    shutil.rmtree(src)  # the run no longer needs where it came from
    other = tmp_path / "other"
    other.mkdir()
    monkeypatch.chdir(other)
    loaded = lwrsim.load_run(out)
    assert loaded.scenario["controller"]["object"] == "pd_gravity.py:PDGravity"
    rerun = lwrsim.run(out / "scenario.toml")
    np.testing.assert_array_equal(rerun.arrays["q"], first.arrays["q"])


def test_a_study_with_a_relative_robot_file_reruns_from_its_study_toml(tmp_path, monkeypatch):
    from lwrsim.study.studyfile import Study, run_study

    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(Path(lwrsim.__file__).parent / "data" / "robots" / "kuka_lwr4.toml", src / "arm.toml")
    (src / "sc.toml").write_text(
        (Path(lwrsim.__file__).parent / "data" / "scenarios" / "joint.toml")
        .read_text()
        .replace('[robot]\nname = "kuka_lwr4"', '[robot]\nname = "arm.toml"')
    )
    assert lwrsim.Scenario.load(src / "sc.toml")["robot"]["name"] == "arm.toml"
    study_file = src / "study.toml"
    study_file.write_text(
        'name = "rel"\nscenario = "sc.toml"\nplant = "analytic"\n'
        '[settings]\n"timing.duration" = 0.1\n"output.figures" = false\n'
        '[grid]\n"controller.omega" = [30.0, 40.0]\n'
    )
    first = run_study(Study.load(study_file), tmp_path / "out", progress_bar=False)
    shutil.rmtree(src)
    monkeypatch.chdir(tmp_path)
    again = run_study(Study.load(tmp_path / "out" / "study.toml"), tmp_path / "again", progress_bar=False)
    np.testing.assert_array_equal(again.table["max_position_error"], first.table["max_position_error"])


# --- 5, 6, 7: inputs refused with one line ---------------------------------------------------


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--periods", "0"], ["--periods", ">= 1"]),
        (["--periods", "-2"], ["--periods"]),
        (["--ts", "-0.001"], ["--ts", "> 0"]),
        (["--ts", "0"], ["--ts", "> 0"]),
        (["--ts", "20"], ["--ts", "shorter than the period"]),
        (["--harmonics", "200"], ["harmonics", "1 to 20"]),
        (["--harmonics", "0"], ["harmonics"]),
    ],
)
def test_excite_refuses_options_that_write_nothing_useful(capsys, tmp_path, argv, says):
    refused(capsys, "excite", *argv, "--out", tmp_path / "exc", says=says)
    assert not (tmp_path / "exc").exists()


def test_excite_of_a_urdf_robot_writes_a_scenario_that_runs(tmp_path):
    from lwrsim.identification import excitation as ex

    robot = lwrsim.Robot.load(PANDA)
    traj = ex.FourierTrajectory(
        4.0, np.zeros((robot.dof, 2)), np.zeros((robot.dof, 2)), (robot.q_min + robot.q_max) / 2
    )
    written = ex.write_excitation(
        traj, robot, {"harmonics": 2, "condition": 1.0}, tmp_path / "exc", ts=0.001, plant="analytic"
    )
    assert (tmp_path / "exc" / "robot.urdf").read_bytes() == PANDA.read_bytes()
    sc = lwrsim.Scenario.load(written[0])
    assert sc["robot"]["name"] == "robot.urdf" and sc.robot().dof == robot.dof
    assert len((tmp_path / "exc" / "trajectory.csv").read_text().splitlines()) == 2 + 2 * int(round(4.0 / 0.001))


def _urdf(tmp_path: Path, **edits) -> Path:
    text = PANDA.read_text()
    for old, new in edits.values():
        assert old in text, old
        text = text.replace(old, new, 1)
    p = tmp_path / "arm.urdf"
    p.write_text(text)
    return p


def _panda_link(name: str) -> str:
    import re

    return re.search(rf'<link name="{name}">.*?</link>', PANDA.read_text(), re.S).group(0)


@pytest.mark.parametrize(
    "edit, says",
    [
        ({"m": ('<mass value="4.970684"/>', '<mass value="1e308"/>')}, ["panda_link1", "mass", "beyond"]),
        ({"i": ('ixx="0.70337"', 'ixx="1e300"')}, ["inertia", "beyond"]),
        (
            {"o": ('<origin rpy="0 0 0" xyz="0 0 0.333"/>', '<origin rpy="0 0 0" xyz="0 0 1e300"/>')},
            ["<origin xyz>", "beyond"],
        ),
        (
            {"n": ('<origin rpy="0 0 0" xyz="0 0 0.333"/>', '<origin rpy="0 0 0" xyz="0 nan 0.333"/>')},
            ["not a finite number"],
        ),
        ({"a": ('<axis xyz="0 0 1"/>', '<axis xyz="0 1"/>')}, ["<axis xyz>", "3 numbers"]),
        ({"e": ('effort="87.0"', 'effort="-87.0"')}, ["<limit effort>", ">= 0"]),
        ({"v": ('velocity="2.175"', 'velocity="-2.175"')}, ["<limit velocity>", ">= 0"]),
    ],
)
def test_urdf_files_meet_the_robot_files_bounds(capsys, tmp_path, edit, says):
    err = refused(capsys, "robot", _urdf(tmp_path, **edit), says=says)
    assert len(err) < 600


def test_urdf_duplicate_link_names_are_refused(capsys, tmp_path):
    link = _panda_link("panda_link3")
    p = _urdf(tmp_path, d=("</robot>", link.replace("panda_link3", "panda_link2") + "\n</robot>"))
    refused(capsys, "robot", p, says=["two <link> elements are named 'panda_link2'"])


def _chain(n: int) -> str:
    parts = ['<robot name="long">', '<link name="l0"/>']
    for i in range(1, n + 1):
        parts.append(
            f'<link name="l{i}"><inertial><origin xyz="0 0 0.05"/><mass value="1"/>'
            '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        )
        parts.append(
            f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
            f'<origin xyz="0 0 0.01"/><axis xyz="{"0 0 1" if i % 2 else "0 1 0"}"/>'
            '<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>'
        )
    return "\n".join(parts + ["</robot>"])


def test_a_long_urdf_chain_is_read(tmp_path):
    """1 500 links (the reader walked the chain once per link per link: minutes
    for a few thousand links; now once per link, timed in no test)."""
    p = tmp_path / "long.urdf"
    p.write_text(_chain(1500))
    robot = lwrsim.Robot.from_urdf(p)
    assert robot.dof == 1500
    np.testing.assert_allclose(robot.dgm(np.zeros(1500))[:3, 3], [0, 0, 15.0], atol=1e-9)


def test_identify_refuses_bad_npz_files_with_one_line(capsys, tmp_path):
    good = dict(np.load(MEASUREMENTS))
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(MEASUREMENTS.read_bytes()[:5000])
    empty = tmp_path / "empty.npz"
    empty.write_bytes(b"")
    npy = tmp_path / "one.npy"
    np.save(npy, np.zeros(3))
    complex_ = tmp_path / "complex.npz"
    np.savez(complex_, **{**good, "torques": good["torques"] * (1 + 1j)})
    text = tmp_path / "text.npz"
    np.savez(text, **{**good, "times": np.array(["a"] * len(good["times"]))})
    for path, says in (
        (truncated, "not an .npz"),
        (empty, "empty"),
        ("/dev/null", "empty"),
        (npy, "an .npy file"),
        (complex_, "complex numbers"),
        (text, "text"),
    ):
        refused(capsys, "identify", path, "--method", "ols", says=[str(path), says])


def _member(name: str, shape: tuple, data: bytes) -> tuple[str, bytes]:
    import io

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
    return f"{name}.npy", buf.getvalue() + data


def test_npz_sizes_are_checked_before_anything_is_allocated(tmp_path):
    from lwrsim.output.npzread import read_npz

    limit = _core.LIMITS["max_log_values"]
    # A header announcing far more values than the member holds (a lie): refused, nothing allocated.
    liar = tmp_path / "liar.npz"
    with zipfile.ZipFile(liar, "w") as z:
        z.writestr(*_member("times", (limit // 2,), b"\0" * 64))
    with pytest.raises(lwrsim.IdentificationError, match="announces .* bytes of data, the file holds 64"):
        lwrsim.Measurements.load(liar)
    # A zip bomb: a few hundred kB that would inflate past the limit: refused from its header.
    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z:
        with z.open("torques.npy", "w", force_zip64=True) as f:
            name, head = _member("torques", (limit + 1,), b"")
            f.write(head)
            chunk = bytes(8 * 2**20)
            for _ in range((limit + 1) * 8 // len(chunk) + 1):
                f.write(chunk)
    assert bomb.stat().st_size < 2 * 2**20
    with pytest.raises(lwrsim.IdentificationError, match=f"more than the limit of {limit}"):
        read_npz(bomb, lwrsim.IdentificationError)


def test_report_refuses_summaries_and_logs_that_are_not_a_run(capsys, tmp_path, run_dir):
    def broken(name: str, edit) -> Path:
        d = _copy_run(run_dir, tmp_path / name)
        edit(d)
        return d

    summary = json.loads((run_dir / "summary.json").read_text())
    arrays = dict(np.load(run_dir / "timeseries.npz"))
    cases = [
        (lambda d: (d / "summary.json").write_text("[1, 2, 3]"), "expected a JSON object"),
        (lambda d: (d / "summary.json").write_text("{}"), "missing joints"),
        (
            lambda d: (d / "summary.json").write_text(json.dumps({**summary, "max_position_error": None})),
            "'max_position_error' must be a number",
        ),
        (
            lambda d: (d / "summary.json").write_text(
                json.dumps(summary).replace(str(summary["max_velocity_error"]), "NaN", 1)
            ),
            "NaN",
        ),
        (lambda d: np.savez(d / "timeseries.npz", **{**arrays, "t": arrays["t"][::-1].copy()}), "increase strictly"),
        (lambda d: np.savez(d / "timeseries.npz", **{**arrays, "q": arrays["q"] * 1j}), "complex numbers"),
        (lambda d: np.savez(d / "timeseries.npz", **{**arrays, "q": arrays["q"].astype(str)}), "text"),
        (lambda d: np.savez(d / "timeseries.npz", **{k: v[:0] for k, v in arrays.items()}), "one or more samples"),
    ]
    for i, (edit, says) in enumerate(cases):
        d = broken(f"case{i}", edit)
        refused(capsys, "report", d, "--out", tmp_path / f"r{i}.html", says=[says])
        with pytest.raises(lwrsim.RunDirError, match=says):
            lwrsim.load_run(d)


@pytest.mark.parametrize(
    "extra, says",
    [
        ("figures_of_merit = [1]", ["figures_of_merit", "strings"]),
        ("run_dirs = [5, -1]", ["run_dirs", "[5, -1]", "outside 0 to 2"]),
    ],
)
def test_study_fields_that_were_ignored_are_refused(capsys, tmp_path, extra, says):
    refused(capsys, "sweep", _study(tmp_path, extra), "--out", tmp_path / "o", says=says)


def test_run_dirs_that_cannot_be_written_are_refused_not_skipped(capsys, tmp_path):
    p = tmp_path / "study.toml"
    p.write_text(
        'name = "s"\nscenario = "joint"\nplant = "analytic"\nrun_dirs = "all"\n'
        '[settings]\n"timing.duration" = 0.1\n[grid]\n"model.M3" = [2.0, 2.5]\n'
    )
    refused(capsys, "sweep", p, "--out", tmp_path / "o", says=["run_dirs", "model.*", 'keep = "log"'])


# --- 8: runaway resources ---------------------------------------------------------------------


def test_workers_are_capped_at_the_cores_with_a_message():
    import os

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        b = lwrsim.batch(
            lwrsim.Scenario.load("joint").with_settings({"timing.duration": 0.05}),
            [{"controller.omega": 30.0}],
            workers=100_000,
            plant="analytic",
        )
    assert list(b.table["status"]) == ["ok"]
    assert any(f"capped at {len(os.sched_getaffinity(0))}, the cores" in str(w.message) for w in caught)


def test_workers_are_capped_at_the_cores_this_process_may_use():
    """A process bound to one core (taskset, a container's cpuset) runs a study
    on one worker thread, not on every core of the machine."""
    import subprocess
    import sys

    code = (
        "import os, warnings, lwrsim\n"
        "os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    b = lwrsim.batch('joint', [{'timing.duration': 0.05}], plant='analytic', workers=2)\n"
        "print(list(b.table['status']), [str(w.message) for w in caught])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "['ok']" in out.stdout and "2 asked, capped at 1, the cores this process may use" in out.stdout


def test_an_unreachable_ray_head_is_refused_at_once(capsys, tmp_path):
    import socket

    with socket.socket() as s:  # a port where nothing listens
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    refused(
        capsys,
        "sweep",
        _study(tmp_path, ""),
        "--out",
        tmp_path / "o",
        "--ray",
        f"127.0.0.1:{port}",
        says=["no Ray head answers"],
    )
    refused(capsys, "sweep", _study(tmp_path, ""), "--out", tmp_path / "o", "--ray", "nowhere", says=["HOST:PORT"])
