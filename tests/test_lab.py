"""The lab page (`lwrsim lab`): the core compiled to WebAssembly in one offline
HTML file. Checked against the native package as the independent reference:
the pose and σ_min against Robot.dgm and numpy's SVD (1e-12), the IGM against
Robot.igm with the same seed (1e-9 rad), a re-run against lwrsim.run on the
analytic plant (bit for bit at every sample: the core's own sines and cosines on
both sides), the page's scenario.toml run again by lwrsim.run; and the committed
.wasm rebuilt from the source, byte for byte.

The browser test needs Chromium (Debian's `chromium`) and playwright, the
rebuild needs cargo with the wasm32-unknown-unknown target: each skips saying
why where it is missing."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import lwrsim
from lwrsim.viz import labwasm


def cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "lwrsim.cli", *map(str, args)], capture_output=True, text=True, timeout=600
    )


def test_lab_command_writes_one_offline_page_under_10_mb(tmp_path):
    out = tmp_path / "lab.html"
    proc = cli("lab", "joint", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert "written to" in proc.stdout
    text = out.read_text()
    assert out.stat().st_size <= 10e6
    # Everything inline: no script, stylesheet or module fetched from anywhere.
    assert "<script src" not in text and "<link" not in text
    assert "WebAssembly.instantiate" in text and "lab_robot" in text


def test_lab_refuses_what_it_cannot_rerun(tmp_path):
    proc = cli("lab", "cartesian", "--out", tmp_path / "c.html")
    assert proc.returncode == 2
    assert "reference.type" in proc.stderr and "joint" in proc.stderr
    assert not (tmp_path / "c.html").exists()


def test_a_report_names_the_lab_command_of_its_run(tmp_path):
    from lwrsim.viz.report import report

    out = tmp_path / "run"
    result = lwrsim.run("joint", plant="analytic", out=out, timing__duration=0.5, output__figures=False)
    text = report(result).read_text()
    assert f"lwrsim lab {out / 'scenario.toml'}" in text
    proc = cli("lab", out / "scenario.toml", "--out", tmp_path / "lab.html")  # the command it names works
    assert proc.returncode == 0, proc.stderr
    cart = lwrsim.run("cartesian", plant="analytic", timing__duration=0.05, output__figures=False)
    assert "lwrsim lab" not in report(cart, tmp_path / "c.html").read_text()  # not a run the lab re-runs


def test_robot_description_is_the_rust_models_numbers():
    from lwrsim.viz.lab import robot_description

    robot = lwrsim.Robot.load()
    x = np.frombuffer(robot_description(robot), dtype="<f8")
    n = robot.dof
    assert x[0] == n and len(x) == 1 + 3 + 32 + n * (5 + 17 + 5)
    joints = x[36:].reshape(n, -1)
    np.testing.assert_array_equal(joints[:, 5:22].ravel(), robot.parameters())
    np.testing.assert_array_equal(joints[:, 22 + 4], robot.tau_max)


def test_the_cores_gain_refusal_writes_numbers_as_python_does():
    """The stability refusal's message is the core's (the scenario check and the lab
    page both show it): its numbers written digit for digit as Python's format
    would write them (the independent reference: the f-string of the wording)."""
    rng = np.random.default_rng(7)
    for _ in range(300):
        kp, kv = 10.0 ** rng.uniform(-6, 9), 10.0 ** rng.uniform(-6, 6)
        ts, delay = float(rng.choice([1e-3, 2e-3, 5e-4, 1.25e-4, 0.01])), int(rng.integers(0, 4))
        rho = lwrsim.scenario.ctc_spectral_radius(kp, kv, ts, delay)
        got = lwrsim._core.ctc_refusal([kp], [kv], ts, delay)
        if rho < 1.0:
            assert got is None
            continue
        assert got == (
            f"joint 1: gains Kp = {kp:.4g}, Kv = {kv:.4g} are unstable at Ts = {ts:g} s with a "
            f"{delay}-sample delay and the plant's own integration step (sampled error loop spectral "
            f"radius {rho:.3f} >= 1); lower omega or Ts"
        )
        ki, inertia = 10.0 ** rng.uniform(-3, 4), 10.0 ** rng.uniform(-3, 1)
        rho = lwrsim.scenario.pid_spectral_radius(kp, ki, kv, inertia, ts, delay)
        got = lwrsim._core.pid_refusal(["A1"], [kp], [ki], [kv], [inertia], [inertia], ts, delay)
        if rho >= 1.0:
            assert got == (
                f"joint 1 (A1): gains kp = {kp:.4g}, ki = {ki:.4g}, kd = {kv:.4g} are unstable on an "
                f"inertia of {inertia:.3g} kg*m^2 at Ts = {ts:g} s with a {delay}-sample delay (sampled "
                f"loop spectral radius {rho:.3f} >= 1): lower kd or kp, or Ts"
            )


# --- the committed module, rebuilt from the source ------------------------------------------


def _wasm_toolchain() -> None:
    if shutil.which("cargo") is None or shutil.which("rustc") is None:
        pytest.skip("no cargo here: the lab's WebAssembly module cannot be rebuilt to check it")
    sysroot = subprocess.run(["rustc", "--print", "sysroot"], capture_output=True, text=True).stdout.strip()
    if not (Path(sysroot) / "lib" / "rustlib" / labwasm.TARGET).is_dir():
        pytest.skip(
            f"the Rust target {labwasm.TARGET} is not installed (rustup target add {labwasm.TARGET}): "
            "the lab's WebAssembly module cannot be rebuilt to check it"
        )


@pytest.mark.slow
def test_committed_wasm_is_built_from_this_source():
    root = labwasm.repo_root()
    if root is None:
        pytest.skip("an installed package: the crates are not here to rebuild the lab's module from")
    _wasm_toolchain()
    wasm, rec_path = labwasm.committed()
    rec = json.loads(rec_path.read_text())
    assert rec["sha256"] == hashlib.sha256(wasm.read_bytes()).hexdigest(), "lwrsim_wasm.json is not the module's"
    if labwasm.rustc_version() != rec["rustc"]:
        pytest.skip(
            f"the module was built with {rec['rustc']}, this toolchain is {labwasm.rustc_version()}: "
            "the bytes can only be compared with the same compiler"
        )
    built = labwasm.build(root, root / "target" / "lab-wasm").read_bytes()
    assert hashlib.sha256(built).hexdigest() == rec["sha256"], (
        "the committed lwrsim/data/lab/lwrsim_wasm.wasm is not what crates/lwrsim-wasm builds: "
        "run `python -m lwrsim.viz.labwasm` and commit the module"
    )


# --- the page in a real browser ------------------------------------------------------------


def _playwright():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install playwright): the lab's browser test is skipped")
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return sync_playwright, path
    pytest.skip("no Chromium here (Debian: apt-get install chromium): the lab's browser test is skipped")


def _open(p, exe, page_file: Path):
    browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
    page = browser.new_page(viewport={"width": 1300, "height": 1000})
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
    page.goto(page_file.as_uri(), timeout=180_000)  # slow on a loaded machine
    page.evaluate("window.lwrsimReady.then(() => true)")
    return browser, page, errors, external


def _orange(png: bytes) -> np.ndarray:
    """Where the arm's orange links are drawn (shaded: red high, blue low)."""
    import io

    from PIL import Image

    a = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    return (a[..., 0] > 90) & (a[..., 0] > 1.6 * a[..., 1]) & (a[..., 2] < 0.25 * a[..., 0])


def _slide(page, j: int, value_deg: float) -> None:
    page.evaluate(f"""() => {{ const s = document.getElementById('q{j}'); s.value = '{value_deg}';
                      s.dispatchEvent(new Event('input', {{bubbles: true}})); }}""")


@pytest.fixture(scope="module")
def lab_page(tmp_path_factory):
    out = tmp_path_factory.mktemp("lab") / "lab.html"
    from lwrsim.viz.lab import lab

    return lab("joint", out)


@pytest.mark.slow
def test_lab_in_headless_chromium(lab_page, tmp_path):
    sync_playwright, exe = _playwright()
    robot = lwrsim.Robot.load()
    with sync_playwright() as p:
        browser, page, errors, external = _open(p, exe, lab_page)
        try:
            assert errors == [] and external == []
            view = page.locator("#teach3d")

            # teach: the arm's pixels move with a slider; the pose is Robot.dgm's.
            before = _orange(view.screenshot())
            assert before.sum() > 2000  # solid links, not a line
            for j, deg in ((1, 40.0), (3, -70.0), (5, 35.5)):
                _slide(page, j, deg)
            after = _orange(view.screenshot())
            assert after.sum() > 2000 and (before ^ after).sum() > 1500
            q = np.array(page.evaluate("lab.q"))
            assert q[1] == pytest.approx(np.radians(40.0), abs=1e-15)
            shown = json.loads(page.locator("#pose").get_attribute("data-pose"))
            t = robot.dgm(q)
            np.testing.assert_allclose(shown[:3], t[:3, 3], rtol=0, atol=1e-12)
            np.testing.assert_allclose(shown[3:], lwrsim._core.rotation_to_bryant(t[:3, :3]), rtol=0, atol=1e-12)
            sigma = json.loads(page.locator("#pose").get_attribute("data-sigma"))
            assert sigma == pytest.approx(np.linalg.svd(robot.jacobian(q), compute_uv=False)[-1], rel=0, abs=1e-12)

            # an IGM target typed in: Robot.igm's solution from the same seed (the sliders). A
            # target a few Newton steps from the seed: from far away the redundant arm's path
            # through its null space turns on the last bit of every step (natively too: a
            # 1e-15 change of the seed moves the solution by 1e-5 there), docs/visualising.md.
            target = [-0.6722, -0.2007, 0.1433, 169.9679, -56.3103, -169.8018]
            for k, v in zip(("x", "y", "z", "t1", "t2", "t3"), target):
                page.fill(f"#igm-{k}", str(v))
            seed = np.array(page.evaluate("lab.q"))
            page.click("#igm-solve")
            out = page.locator("#igm-out")
            assert out.get_attribute("class") == "solved", out.text_content()
            q_page = np.array(json.loads(out.get_attribute("data-q")))
            x = np.array(target[:3] + list(np.radians(target[3:])))
            q_ref, _ = robot.igm(x, seed)
            np.testing.assert_allclose(q_page, q_ref, rtol=0, atol=1e-9)
            np.testing.assert_allclose(page.evaluate("lab.q"), q_page, rtol=0, atol=0)  # the sliders went there

            # an unreachable one: the IGM's own refusal.
            far = [1.5, 0.0, 0.3, 180.0, 0.0, 180.0]
            for k, v in zip(("x", "y", "z", "t1", "t2", "t3"), far):
                page.fill(f"#igm-{k}", str(v))
            seed = np.array(page.evaluate("lab.q"))
            page.click("#igm-solve")
            assert out.get_attribute("class") == "refused"
            with pytest.raises(lwrsim._core.IgmError) as e:
                robot.igm(np.array(far[:3] + list(np.radians(far[3:]))), seed)
            assert out.text_content() == str(e.value) and "out of reach" in str(e.value)

            # re-run with ω changed: lwrsim.run's q(t) at every sample.
            page.fill("#ctl-omega", "30")
            replay = page.locator("#replay3d")
            page.click("#rerun")
            status = page.locator("#run-status")
            assert status.get_attribute("class") == "solved", status.text_content()
            ref = lwrsim.run("joint", plant="analytic", controller__omega=30.0).arrays
            q_run = np.array(page.evaluate("Array.from(lab.lastRun.log.q)")).reshape(-1, robot.dof)
            t_run = np.array(page.evaluate("Array.from(lab.lastRun.log.t)"))
            assert q_run.shape == ref["q"].shape
            np.testing.assert_array_equal(t_run, ref["t"])
            np.testing.assert_array_equal(q_run, ref["q"])  # bit for bit: the same arithmetic
            summary = page.evaluate("lab.lastRun.summary")
            res = lwrsim.run("joint", plant="analytic", controller__omega=30.0)
            js = list(res.summary["joints"].values())
            np.testing.assert_array_equal(summary["max_position_error"], [v["max_position_error"] for v in js])
            assert page.locator("#summary tbody tr").count() == robot.dof
            # The plots: drawn when scrolled into view (a re-run draws only the plots on screen).
            page.locator("#plot-q").scroll_into_view_if_needed()
            page.wait_for_function(
                f"document.querySelectorAll('#plot-q .scatterlayer .trace').length === {2 * robot.dof}", timeout=60_000
            )
            page.locator("#plot-e").scroll_into_view_if_needed()
            page.wait_for_function("!!document.getElementById('plot-e').data", timeout=60_000)
            y = page.evaluate("Array.from(document.getElementById('plot-e').data[0].y)")
            e_mdeg = np.degrees(ref["e"][:, 0]) * 1e3  # its envelope keeps the error's extremes
            assert max(y) == pytest.approx(e_mdeg.max(), rel=1e-12) and min(y) == pytest.approx(e_mdeg.min(), rel=1e-12)

            # the replay: the measured arm drawn solid, moved by the time slider.
            r0 = _orange(replay.screenshot())
            page.evaluate("""() => { const s = document.getElementById('replay-t'); s.value = String(Math.floor(s.max * 0.3));
                                     s.dispatchEvent(new Event('input')); }""")
            r1 = _orange(replay.screenshot())
            assert r0.sum() > 1000 and (r0 ^ r1).sum() > 500

            # the scenario of what is on screen: lwrsim run gives the page's run again.
            page.click("#toml-btn")
            toml = page.locator("#toml-out").text_content()
            path = tmp_path / "from_lab.toml"
            path.write_text(toml)
            again = lwrsim.run(path).arrays
            np.testing.assert_array_equal(again["q"], q_run)

            # a refusal of the core shows in the page with the core's message.
            page.fill("#ctl-omega", "-5")
            page.click("#rerun")
            assert status.get_attribute("class") == "refused"
            assert "omega" in status.text_content()
            assert errors == [] and external == []
        finally:
            browser.close()


def _cli_refusal(*args) -> str:
    """What `lwrsim run ...` prints when the scenario check refuses it (the message after
    'lwrsim: error: ')."""
    proc = cli("run", *args)
    assert proc.returncode != 0 and "lwrsim: error: " in proc.stderr, proc.stderr
    return proc.stderr.strip().splitlines()[-1].split("lwrsim: error: ", 1)[1]


@pytest.mark.slow
def test_lab_refuses_unstable_gains_and_follows_a_dragged_target(lab_page):
    """Gains the sampled loop cannot hold are refused in the page with the message
    `lwrsim run` gives (the scenario check's rule, the core's wording), and nothing
    runs; the IGM target dragged in the 3-D view: each step is Robot.igm from the
    previous step's solution, and the arm goes there."""
    sync_playwright, exe = _playwright()
    robot = lwrsim.Robot.load()
    with sync_playwright() as p:
        browser, page, errors, external = _open(p, exe, lab_page)
        try:
            status = page.locator("#run-status")
            assert status.get_attribute("class") == "solved"
            rows = page.evaluate("lab.lastRun.rows")
            page.fill("#ctl-omega", "900")
            page.click("#rerun")
            assert status.get_attribute("class") == "refused"
            shown = status.text_content()
            printed = _cli_refusal("joint", "--plant", "analytic", "--set", "controller.omega=900")
            # The command line names the file and the fields set before the field's message.
            assert shown.startswith("field 'controller.omega': joint 1: gains Kp = 8.1e+05, Kv = 1800 are unstable")
            assert printed.endswith(": " + shown), (printed, shown)
            assert page.evaluate("lab.lastRun.status") == 1 and page.evaluate("lab.lastRun.log === undefined")
            assert page.evaluate("lab.replay.res.rows") == rows  # the replay (and plots) still show the last run
            page.fill("#ctl-omega", "30")
            page.click("#rerun")
            assert status.get_attribute("class") == "solved"

            # Drag the target: first put the arm somewhere regular (the target goes with the tool).
            for j, deg in ((1, 40.0), (3, -70.0), (5, 35.5)):
                _slide(page, j, deg)
            start = np.array(page.evaluate("lab.target"))
            np.testing.assert_allclose(start[:3], robot.dgm(np.array(page.evaluate("lab.q")))[:3, 3], atol=1e-12)
            view = page.locator("#teach3d")
            before = _orange(view.screenshot())
            box = view.bounding_box()
            x0, y0 = page.evaluate("lab.teachView.targetOnCanvas()")
            # 50 px towards where the base's vertical axis is drawn at the target's height: within reach.
            xa, ya = page.evaluate("lab.teachView.view.project([0, 0, lab.target[2]]).slice(0, 2)")
            d = np.array([xa - x0, ya - y0]) * 50 / np.hypot(xa - x0, ya - y0)
            page.mouse.move(box["x"] + x0, box["y"] + y0)
            page.mouse.down()
            page.mouse.move(box["x"] + x0 + d[0], box["y"] + y0 + d[1], steps=12)
            page.mouse.up()
            log = page.evaluate("lab.targetLog")
            assert len(log) >= 10 and all("q" in e for e in log), [e["refused"] for e in log if "refused" in e]
            target = np.array(page.evaluate("lab.target"))
            assert np.linalg.norm(target[:3] - start[:3]) > 0.03  # it moved (some cm)
            np.testing.assert_array_equal(target[3:], start[3:])  # the orientation kept
            previous = None
            for e in log:
                if previous is not None:
                    np.testing.assert_array_equal(e["seed"], previous)  # warm-started: the last solution
                    assert np.abs(np.array(e["q"]) - previous).max() < 0.1  # small steps, no jump
                q_ref, _ = robot.igm(np.array(e["target"]), np.array(e["seed"]))
                np.testing.assert_allclose(e["q"], q_ref, rtol=0, atol=1e-9)
                previous = np.array(e["q"])
            np.testing.assert_array_equal(page.evaluate("lab.q"), previous)  # the arm is at the last solution
            np.testing.assert_allclose(robot.dgm(previous)[:3, 3], target[:3], atol=1e-9)
            assert (before ^ _orange(view.screenshot())).sum() > 300  # and it is drawn there

            # The arrow keys move it too; a target out of reach shows the IGM's refusal, the arm stays.
            page.evaluate("lab.targetLog.length = 0")
            view.focus()
            page.keyboard.press("ArrowUp")
            e = page.evaluate("lab.targetLog")[-1]
            np.testing.assert_allclose(np.array(e["target"][:3]) - target[:3], [0, 0.005, 0], atol=1e-15)
            q_ref, _ = robot.igm(np.array(e["target"]), np.array(e["seed"]))
            np.testing.assert_allclose(e["q"], q_ref, rtol=0, atol=1e-9)
            q_before = page.evaluate("lab.q")
            page.evaluate("lab.teachView.onTarget([1.5, 0.0, 0.3])")
            out = page.locator("#igm-out")
            assert out.get_attribute("class") == "refused"
            e = page.evaluate("lab.targetLog")[-1]
            with pytest.raises(lwrsim._core.IgmError) as err:
                robot.igm(np.array(e["target"]), np.array(e["seed"]))
            assert out.text_content() == str(err.value) and "out of reach" in str(err.value)
            assert page.evaluate("lab.q") == q_before
            assert errors == [] and external == []
        finally:
            browser.close()


@pytest.mark.slow
def test_lab_pid_scenario_runs_as_lwrsim_run(tmp_path):
    """The PID path (the validation scenario: integrator clamp, derivative filter):
    the run the page makes as it opens is lwrsim.run's, and so is one with Ki changed."""
    sync_playwright, exe = _playwright()
    from lwrsim.viz.lab import lab

    page_file = lab("validate", tmp_path / "pid.html")
    with sync_playwright() as p:
        browser, page, errors, external = _open(p, exe, page_file)
        try:
            assert page.locator("#ctl-type").input_value() == "pid"
            ref = lwrsim.run("validate", plant="analytic").arrays
            q = np.array(page.evaluate("Array.from(lab.lastRun.log.q)")).reshape(ref["q"].shape)
            np.testing.assert_array_equal(q, ref["q"])
            ki = lwrsim.Scenario.load("validate")["controller"]["ki"]
            page.fill("#ctl-ki", ", ".join(str(0.5 * k) for k in ki))
            page.click("#rerun")
            ref = lwrsim.run("validate", plant="analytic", controller__ki=[0.5 * k for k in ki]).arrays
            q = np.array(page.evaluate("Array.from(lab.lastRun.log.q)")).reshape(ref["q"].shape)
            np.testing.assert_array_equal(q, ref["q"])
            # PID gains unstable on the inertias along the reference: the scenario check's refusal.
            page.fill("#ctl-ki", ", ".join(str(k) for k in ki))  # the scenario's again
            page.fill("#ctl-kd", "3000")
            page.click("#rerun")
            status = page.locator("#run-status")
            assert status.get_attribute("class") == "refused"
            shown = status.text_content()
            assert shown.startswith("field 'controller': joint 3 (A3): gains kp = 1.312e+04")
            assert _cli_refusal("validate", "--plant", "analytic", "--set", "controller.kd=3000").endswith(": " + shown)
            assert page.evaluate("lab.lastRun.status") == 1
            assert errors == [] and external == []
        finally:
            browser.close()
