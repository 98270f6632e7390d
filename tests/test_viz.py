"""Looking at runs: the visual model (no effect on the dynamics), saved runs
read back, offscreen frames checked by their pixels, videos, the viewer's
refusal without a display, and the HTML report opened in headless Chromium.

Rendering needs OpenGL (EGL or OSMesa; .ci/run installs Mesa's) and the browser
test needs Chromium (Debian's `chromium`, driven by playwright): each is skipped
with the reason printed where it is missing."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import lwrsim
from lwrsim.plants.mujoco import load_model
from lwrsim.viz.model import MeshFileError

SHORT = {"timing.duration": 3.0}


def cli(*args, env=None):
    return subprocess.run(
        [sys.executable, "-m", "lwrsim.cli", *map(str, args)], capture_output=True, text=True, env=env, timeout=600
    )


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("viz") / "joint"
    lwrsim.run("joint", plant="analytic", out=out, **{"timing__duration": 3.0, "output__figures": False})
    return out


# --- the visual model ----------------------------------------------------------------


def test_visual_geoms_are_massless_contact_free_and_grouped():
    robot = lwrsim.Robot.load()
    m = load_model(robot)
    assert m.ngeom >= 2 * robot.dof + 3  # housing and ring per joint, links, base, floor
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    arm = m.geom_bodyid > 0
    assert set(m.geom_group[arm]) == {1}
    # Body masses are the robot's, not geometry's (the dynamics tests check the rest).
    masses = [c.mass for c in robot.consistency()]
    np.testing.assert_allclose(m.body_mass[1:], masses, rtol=0, atol=0)
    # About 0.12 m across, as an LWR 4.
    assert 0.11 <= 2 * m.geom_size[arm, 0].max() <= 0.13


def _tetra_stl(path: Path) -> None:
    """A binary STL tetrahedron (MuJoCo reads binary STL)."""
    import struct

    v = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], dtype=np.float32)
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    data = b"\0" * 80 + struct.pack("<I", len(faces))
    for f in faces:
        data += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *v[i]) for i in f) + b"\0\0"
    path.write_bytes(data)


def _robot_with_mesh(tmp_path: Path, mesh: str) -> Path:
    src = Path(lwrsim.Robot.load().source).read_text()
    marker = "[[joints]]"
    first = src.index(marker)
    second = src.index(marker, first + 1)
    text = src[:second] + f'[joints.visual]\nmesh = "{mesh}"\nscale = 2.0\n\n' + src[second:]
    path = tmp_path / "arm.toml"
    path.write_text(text)
    return path


def test_mesh_per_link_and_missing_mesh_named(tmp_path):
    _tetra_stl(tmp_path / "link1.stl")
    robot = lwrsim.Robot.load(_robot_with_mesh(tmp_path, "link1.stl"))
    m = load_model(robot)
    import mujoco

    g = m.geom("link1")
    assert g.type[0] == mujoco.mjtGeom.mjGEOM_MESH and m.geom_contype[g.id] == 0
    np.testing.assert_allclose(m.body_mass[1:], [c.mass for c in robot.consistency()], rtol=0, atol=0)
    (tmp_path / "link1.stl").unlink()
    with pytest.raises(MeshFileError, match=r"joint 1 \(A1\): visual mesh file .*link1\.stl not found"):
        load_model(lwrsim.Robot.load(tmp_path / "arm.toml"))
    with pytest.raises(lwrsim.RobotFileError, match=r"visual.mesh.*\.stl or \.obj"):
        lwrsim.Robot.load(_robot_with_mesh(tmp_path, "link1.ply"))


# --- saved runs come back -------------------------------------------------------------


def test_load_run_gives_back_the_result(run_dir):
    r = lwrsim.load_run(run_dir)
    assert isinstance(r, lwrsim.Result)
    with np.load(run_dir / "timeseries.npz") as z:
        np.testing.assert_array_equal(r.q, z["q"])
        np.testing.assert_array_equal(r.tau_cmd, z["tau_cmd"])
    assert r.summary == json.loads((run_dir / "summary.json").read_text())
    assert r.scenario.name == "joint" and r.robot.dof == 7
    assert {"positions", "torques"} <= set(r.plot())


@pytest.mark.parametrize("damage", ["no_summary", "bad_summary", "bad_npz", "no_robot", "short_array"])
def test_load_run_names_missing_or_corrupt_files(run_dir, tmp_path, damage):
    d = tmp_path / "run"
    shutil.copytree(run_dir, d)
    if damage == "no_summary":
        (d / "summary.json").unlink()
        match = "summary.json: missing"
    elif damage == "bad_summary":
        (d / "summary.json").write_text("{not json")
        match = "summary.json: corrupt"
    elif damage == "bad_npz":
        (d / "timeseries.npz").write_bytes(b"garbage")
        match = "timeseries.npz: corrupt"
    elif damage == "no_robot":
        (d / "robot.toml").unlink()
        match = "robot.toml: missing"
    else:
        with np.load(d / "timeseries.npz") as z:
            arrays = {k: z[k] for k in z.files}
        arrays["q"] = arrays["q"][:-1]
        np.savez(d / "timeseries.npz", **arrays)
        match = "array 'q' has shape"
    with pytest.raises(lwrsim.RunDirError, match=match):
        lwrsim.load_run(d)
    proc = cli("report", d)
    assert proc.returncode == 2 and proc.stderr.startswith("lwrsim: error:") and match.split(":")[0] in proc.stderr
    assert not (d / "report.html").exists()


# --- frames by their pixels ------------------------------------------------------------


@pytest.fixture(scope="module")
def replay_factory():
    from lwrsim.viz.render import RenderError, Replay

    def make(result, **kw):
        try:
            return Replay(result, width=320, height=180, **kw)
        except RenderError as e:
            pytest.skip(f"no offscreen OpenGL here: {e}")

    return make


def _mask(img, background, threshold=12):
    return np.abs(img.astype(int) - background.astype(int)).max(axis=2) > threshold


def test_frames_show_the_arm_moving(run_dir, replay_factory):
    r = lwrsim.load_run(run_dir)
    with replay_factory(r) as rp:
        k_mid = len(r.t) // 2
        bg = rp.frame(0, arm=False, ghost=False, trace=False, overlay=False)
        a0 = rp.frame(0, ghost=False, trace=False, overlay=False)
        a1 = rp.frame(k_mid, ghost=False, trace=False, overlay=False)
    m0, m1 = _mask(a0, bg), _mask(a1, bg)
    for m in (m0, m1):
        assert 0.005 < m.mean() < 0.5  # the arm is there, not the whole picture
        ys, xs = np.nonzero(m)
        # in frame: not cut by the picture's edges
        assert xs.min() > 0 and xs.max() < m.shape[1] - 1 and ys.min() > 0
    # it moved between the two instants
    assert (m0 ^ m1).mean() > 0.01
    # the arm is orange-ish: red well above blue inside its silhouette
    px = a1[m1].astype(int)
    assert np.median(px[:, 0] - px[:, 2]) > 30


def test_ghost_coincides_with_the_arm_when_the_error_is_zero(run_dir, replay_factory):
    r = lwrsim.load_run(run_dir)
    k = len(r.t) // 2

    def coverage(result):
        with replay_factory(result) as rp:
            bg = rp.frame(k, arm=False, ghost=False, trace=False, overlay=False)
            arm = _mask(rp.frame(k, ghost=False, trace=False, overlay=False), bg)
            ghost = _mask(rp.frame(k, arm=False, trace=False, overlay=False), bg, threshold=6)
        return (arm & ghost).sum() / arm.sum(), ghost.mean()

    exact = lwrsim.Result(r.scenario, r.robot, {**r.arrays, "q_d": r.q.copy()}, r.summary)
    off = lwrsim.Result(r.scenario, r.robot, {**r.arrays, "q_d": r.q + 0.4}, r.summary)
    cov_exact, ghost_px = coverage(exact)
    cov_off, _ = coverage(off)
    assert ghost_px > 0.005
    assert cov_exact > 0.97, cov_exact  # the ghost covers the arm where they coincide
    assert cov_off < 0.7, cov_off


def _own_robot(tmp_path: Path) -> Path:
    """A user's 3-joint arm (yaw, then two pitch joints; 0.45 m and 0.35 m links)
    and a joint scenario for it."""
    link = """[joints.parameters]
Ia = 0.5
Fvm = 1.0
Fcm = 0.5
offm = 0.0
XX = 0.05
XY = 0.0
XZ = 0.0
YY = 0.05
YZ = 0.0
ZZ = 0.02
MX = 0.0
MY = 0.0
MZ = 0.0
M = 2.0
Fvl = 0.1
Fcl = 0.1
offl = 0.0
[joints.limits]
q_min_deg = -170
q_max_deg = 170
qd_max_deg_s = 120
tau_max = 150.0
"""
    mdh = [(0, 0.0), (90, 0.0), (0, 0.45)]
    text = 'name = "my_arm"\ngravity = [0.0, 0.0, -9.81]\n[base]\ntranslation = [0.0, 0.0, 0.4]\n'
    text += "[tool]\ntranslation = [0.35, 0.0, 0.0]\n"
    for j, (alpha, d) in enumerate(mdh):
        text += (
            f'[[joints]]\nname = "J{j + 1}"\n[joints.mdh]\nsigma = 0\nalpha_deg = {alpha}\nd = {d}\nr = 0.0\n' + link
        )
    (tmp_path / "my_arm.toml").write_text(text)
    scenario = tmp_path / "my_run.toml"
    scenario.write_text("""name = "mine"
[robot]
name = "my_arm.toml"
[plant]
type = "analytic"
[timing]
ts = 0.001
settle = 0.2
[reference]
type = "joint"
points_deg = [[0, 0, 0], [60, 40, -70], [0, 0, 0]]
qd_max_deg_s = 90
qdd_max_deg_s2 = 180
[controller]
type = "computed_torque"
omega = 40.0
zeta = 1.0
""")
    return scenario


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_a_users_own_robot_is_replayed(tmp_path, replay_factory, plant):
    scenario = _own_robot(tmp_path)
    out = tmp_path / "run"
    proc = cli("run", scenario, "--plant", plant, "--no-figures", "--out", out)
    assert proc.returncode == 0, proc.stderr
    r = lwrsim.load_run(out)
    assert r.robot.name == "my_arm" and r.robot.dof == 3
    with replay_factory(r) as rp:
        bg = rp.frame(0, arm=False, ghost=False, trace=False, overlay=False)
        m0 = _mask(rp.frame(0, ghost=False, trace=False, overlay=False), bg)
        m1 = _mask(rp.frame(len(r.t) // 3, ghost=False, trace=False, overlay=False), bg)
    for m in (m0, m1):
        ys, xs = np.nonzero(m)
        assert m.mean() > 0.005 and xs.min() > 0 and xs.max() < m.shape[1] - 1 and ys.min() > 0
    assert (m0 ^ m1).mean() > 0.01


# --- the commands ---------------------------------------------------------------------


def test_animate_writes_mp4(run_dir, tmp_path, replay_factory):
    replay_factory(lwrsim.load_run(run_dir)).close()  # skips without OpenGL
    imageio_ffmpeg = pytest.importorskip(
        "imageio_ffmpeg",
        reason="imageio-ffmpeg (the video extra: pip install 'lwrsim[video]') is not installed: "
        "MP4 is not written, so this test of it is skipped (test_mp4_without_the_video_extra_is_a_named_error runs)",
    )

    mp4 = tmp_path / "a.mp4"
    proc = cli("animate", run_dir, "--out", mp4, "--fps", 4, "--speed", 1.5, "--size", "320x180")
    assert proc.returncode == 0, proc.stderr
    reader = imageio_ffmpeg.read_frames(str(mp4))
    meta = reader.__next__()
    assert tuple(meta["size"]) == (320, 180) and meta["codec"] == "h264"
    frames = [np.frombuffer(f, np.uint8).reshape(180, 320, 3) for f in reader]
    assert len(frames) == int(np.floor(3.0 / 1.5 * 4)) + 1
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.5  # it moves


def test_animate_writes_gif(run_dir, tmp_path, replay_factory):
    replay_factory(lwrsim.load_run(run_dir)).close()  # skips without OpenGL
    gif = tmp_path / "a.gif"
    assert cli("animate", run_dir, "--out", gif, "--fps", 3, "--size", "160x90").returncode == 0
    from PIL import Image

    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == 10 and im.size == (160, 90)


def test_mp4_without_the_video_extra_is_a_named_error(run_dir, tmp_path, monkeypatch, replay_factory):
    # The video extra absent (its import made to fail): an MP4 is refused before any
    # rendering, naming the extra, and nothing is written; a GIF needs no extra.
    from lwrsim.errors import MissingExtraError

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    result = lwrsim.load_run(run_dir)
    with pytest.raises(
        MissingExtraError,
        match=r"an MP4 \(H.264\) needs ffmpeg, from the video extra: "
        r"pip install 'lwrsim\[video\]'",
    ):
        result.animate(tmp_path / "a.mp4")
    assert not list(tmp_path.iterdir())
    replay_factory(result).close()  # the GIF needs OpenGL: skips without it
    gif = result.animate(tmp_path / "a.gif", fps=2, size="96x54")
    from PIL import Image

    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == 7 and im.size == (96, 54)
        im.seek(0)
        first = np.asarray(im.convert("RGB")).astype(int)
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB")).astype(int)
    assert first.std() > 10 and np.abs(first - last).mean() > 0.5  # a picture, and it moves


def test_still_png(run_dir, tmp_path, replay_factory):
    replay_factory(lwrsim.load_run(run_dir)).close()  # skips without OpenGL
    from PIL import Image

    out = tmp_path / "arm.png"
    proc = cli("animate", run_dir, "--out", out, "--size", "320x180", "--at", 1.0)
    assert proc.returncode == 0, proc.stderr
    with Image.open(out) as im:
        a = np.asarray(im.convert("RGB")).astype(int)
    assert a.shape == (180, 320, 3) and a.std() > 10
    proc = cli("animate", run_dir, "--out", out, "--at", 99)
    assert proc.returncode == 2 and "outside the run" in proc.stderr


def test_run_with_report(tmp_path):
    out = tmp_path / "run"
    proc = cli("run", "validate", "--no-figures", "--set", "timing.duration=0.5", "--report", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert (out / "report.html").stat().st_size > 1e6  # plotly.js inside
    assert "report:" in proc.stdout


def test_animate_and_view_refuse_bad_input(run_dir, tmp_path):
    for args, message in (
        (["--size", "960by540"], "expected WIDTHxHEIGHT"),
        (["--size", "961x540"], "must be even"),
        (["--out", tmp_path / "a.avi"], "expected .mp4 (H.264) or .gif"),
        (["--out", tmp_path / "missing" / "a.mp4"], "does not exist"),
        (["--fps", "0"], "--fps"),
    ):
        proc = cli("animate", run_dir, *args)
        assert proc.returncode == 2 and message in proc.stderr, (args, proc.stderr)
    assert not list(tmp_path.iterdir())
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = cli("view", run_dir, env=env)
    assert proc.returncode == 2 and "animate" in proc.stderr and "report" in proc.stderr


@pytest.mark.slow
def test_view_plays_in_a_window(run_dir):
    """`lwrsim view` on a virtual X display (Xvfb): the window shows the arm
    and the picture changes while the run plays."""
    import time

    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("no Xvfb here (Debian: apt-get install xvfb): the viewer test is skipped")
    from PIL import ImageGrab

    read, write = os.pipe()
    server = subprocess.Popen(
        [xvfb, "-displayfd", str(write), "-screen", "0", "1280x800x24"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    viewer = None
    try:
        display = ":" + os.read(read, 16).decode().strip()
        env = dict(os.environ, DISPLAY=display)
        env.pop("MUJOCO_GL", None)
        viewer = subprocess.Popen(
            [sys.executable, "-m", "lwrsim.cli", "view", str(run_dir)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            shot = np.asarray(ImageGrab.grab(xdisplay=display))
        except OSError as e:
            pytest.skip(f"Pillow cannot read the X display here: {e}")
        deadline = time.monotonic() + 90
        while shot.std() < 20 and time.monotonic() < deadline and viewer.poll() is None:
            time.sleep(1.0)
            shot = np.asarray(ImageGrab.grab(xdisplay=display))
        assert viewer.poll() is None, viewer.communicate()[1]
        assert shot.std() > 20  # a window with a scene in it
        rgb = shot[..., :3].astype(int)
        orange = (rgb[..., 0] - rgb[..., 2] > 50) & (rgb[..., 0] > 110)
        assert orange.mean() > 0.003  # the arm is drawn
        # It plays: the picture changes. Software OpenGL on a busy machine may take a
        # while between frames, so look again for up to 30 s rather than once.
        changed, deadline = 0.0, time.monotonic() + 30
        while changed <= 0.5 and time.monotonic() < deadline and viewer.poll() is None:
            time.sleep(1.5)
            later = np.asarray(ImageGrab.grab(xdisplay=display))
            changed = float(np.abs(later.astype(int) - shot.astype(int)).max(axis=2).mean())
        assert changed > 0.5, viewer.poll()
    finally:
        if viewer is not None:
            viewer.terminate()
            viewer.wait(timeout=30)
        server.terminate()
        server.wait(timeout=30)
        os.close(read)


def test_no_opengl_is_a_named_error(run_dir):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MUJOCO_GL"] = "glfw"  # a windowed backend and no display: no OpenGL
    out = Path(run_dir).parent / "nogl.mp4"
    proc = cli("animate", run_dir, "--out", out, env=env)
    assert proc.returncode == 2 and "no OpenGL for offscreen rendering" in proc.stderr, proc.stderr
    assert not out.exists() and not list(Path(run_dir).parent.glob(".nogl*"))


def test_plotly_js_is_vendored_and_needs_no_plotly_package(monkeypatch):
    # The pages embed plotly.js from lwrsim/data (gzip), not from the plotly package:
    # it is read with that package made unimportable, and its version and licence are
    # the ones the notice beside it states.
    import re
    from importlib.resources import files

    from lwrsim.viz import report

    monkeypatch.setitem(sys.modules, "plotly", None)
    report.plotly_js.cache_clear()
    js = report.plotly_js()
    version = re.match(r"/\*\*\n\* plotly\.js v(\d+\.\d+\.\d+)\n", js)
    assert version and "Licensed under the MIT license" in js[:300] and len(js) > 1e6
    notice = (files("lwrsim") / "data" / "plotly.min.js.txt").read_text()
    assert f"plotly.js v{version[1]}" in notice and "Permission is hereby granted, free of charge" in notice


def test_report_is_one_offline_file(run_dir, tmp_path):
    out = tmp_path / "r.html"
    proc = cli("report", run_dir, "--out", out)
    assert proc.returncode == 0, proc.stderr
    text = out.read_text()
    assert out.stat().st_size < 15e6
    assert "<script src" not in text and "<link" not in text and "@import" not in text
    for needle in (
        "fig_replay",
        "fig_positions",
        "fig_torques",
        "max |e|",
        "scenario (resolved)",
        "Standard parameters",
        "numpy",
    ):
        assert needle in text


# --- the report in a real browser ------------------------------------------------------


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("no Chromium here (Debian: apt-get install chromium): the report's browser test is skipped")


def _browse(html: Path, shots: Path):
    """Opens the page; returns (console errors, external requests, page)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install playwright): the browser test is skipped")
    return sync_playwright, _chromium()


def _rgb(png: bytes) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def _blank(png: bytes) -> bool:
    return _rgb(png).std() < 3


def _links(png: bytes) -> np.ndarray:
    """Where the arm's orange links are drawn, shaded (red high, blue low)."""
    a = _rgb(png)
    return (a[..., 0] > 90) & (a[..., 0] > 1.6 * a[..., 1]) & (a[..., 2] < 0.25 * a[..., 0])


def _thickest(mask: np.ndarray) -> int:
    """The longest run of True along any row or column: a link's drawn width."""
    best = 0
    for m in (mask, mask.T):
        for row in m:
            if row.any():
                edges = np.flatnonzero(np.diff(np.concatenate([[0], row.astype(int), [0]])))
                best = max(best, int((edges[1::2] - edges[::2]).max()))
    return best


def _open(p, exe, html: Path):
    browser = p.chromium.launch(
        executable_path=exe,
        args=["--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--ignore-gpu-blocklist"],
    )
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    errors, external = [], []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))

    def route(r):
        if r.request.url.startswith(("file:", "data:", "blob:")):
            r.continue_()
        else:
            external.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.goto(html.as_uri(), timeout=180_000)  # a loaded 2-core machine takes 40 s to lay out the plots
    page.evaluate("window.lwrsimReady")
    return browser, page, errors, external


@pytest.mark.slow
def test_report_in_headless_chromium(run_dir, tmp_path):
    sync_playwright, exe = _browse(None, tmp_path)
    html = tmp_path / "r.html"
    assert cli("report", run_dir, "--out", html).returncode == 0
    with sync_playwright() as p:
        browser, page, errors, external = _open(p, exe, html)
        try:
            assert errors == [] and external == []
            for fid in ("fig_positions", "fig_torques"):
                el = page.locator(f"#{fid}")
                assert page.locator(f"#{fid} .scatterlayer .trace").count() >= 7
                assert not _blank(el.screenshot())
            # The 3-D replay draws the arm's visual model (solid orange links with their
            # thickness, not a line through the joint origins), moved by its time slider.
            replay = page.locator("#replay3d")
            replay.scroll_into_view_if_needed()
            before_png = replay.screenshot()
            assert not _blank(before_png)
            arm_before = _links(before_png)
            assert arm_before.sum() > 3000 and _thickest(arm_before) >= 15
            page.evaluate("""() => { const s = document.getElementById('replay-t'); s.value = String(Math.floor(0.6 * s.max));
                                     s.dispatchEvent(new Event('input')); }""")
            arm_after = _links(replay.screenshot())
            assert arm_after.sum() > 3000 and (arm_before ^ arm_after).sum() > 1000  # drawn elsewhere
            assert errors == [] and external == []
        finally:
            browser.close()


@pytest.mark.slow
def test_compare_writes_a_comparison_report(tmp_path):
    out = tmp_path / "cmp"
    proc = cli("compare", "joint", "--no-figures", "--set", "timing.duration=1.0", "--out", out)
    assert proc.returncode == 0, proc.stderr
    text = (out / "report.html").read_text()
    assert "lwrsim comparison" in text and "analytic − mujoco" in text
    try:
        sync_playwright, exe = _browse(None, tmp_path)
    except pytest.skip.Exception:
        return
    with sync_playwright() as p:
        browser, page, errors, external = _open(p, exe, out / "report.html")
        try:
            assert errors == [] and external == []
            assert not _blank(page.locator("#fig_q").screenshot())
        finally:
            browser.close()
