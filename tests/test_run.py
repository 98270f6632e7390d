"""End to end: scenarios run through the core loop, results on disk, the command."""

import json
import subprocess
import sys

import numpy as np
import pytest
from figure_pixels import blend_mask, colour_mask, image

import lwrsim
from lwrsim.output.result import SIGNALS


@pytest.fixture(scope="module")
def validate_result():
    return lwrsim.run("validate")


@pytest.fixture(scope="module")
def joint_analytic(tmp_path_factory):
    out = tmp_path_factory.mktemp("joint")
    return lwrsim.run("joint", plant="analytic", out=out), out


def test_validate_error_is_of_the_lab_order(validate_result):
    # The lab reports position errors of the order of 1e-3 rad for its PID.
    s = validate_result.summary
    assert 1e-4 < s["max_position_error"] < 5e-3, s["max_position_error"]
    assert s["clipped_samples"] == 0


def test_validate_torque_peaks_where_reference_changes(validate_result):
    # Torque peaks sit where the reference starts and stops (its acceleration jumps
    # from 0): the largest |Δτ| per sample falls within a segment's first or last
    # 15 % (or its dwell), never in the middle of the smooth motion.
    r = validate_result
    t = r.t
    ref = r.summary["reference"]
    dtau = np.max(np.abs(np.diff(r.tau_cmd, axis=0)), axis=1)
    k = int(np.argmax(dtau))
    starts = np.cumsum([0.0] + [d + r.scenario["reference"]["dwell"] for d in ref["segment_durations"]])
    durations = ref["segment_durations"]
    inside_middle = any(s0 + 0.15 * d < t[k] < s0 + 0.85 * d for s0, d in zip(starts, durations))
    assert not inside_middle, (t[k], starts)


def test_summary_agrees_with_the_arrays(joint_analytic):
    result, out = joint_analytic
    a = result.arrays
    # Errors recomputed from the logged positions, not from the logged errors.
    e = a["q_d"] - a["q"]
    np.testing.assert_allclose(a["e"], e, rtol=0, atol=1e-15)
    for j, name in enumerate(result.robot.joint_names):
        js = result.summary["joints"][name]
        # The largest error is one of the logged ones; the RMS lies between the mean |e| and the max.
        assert js["max_position_error"] in np.abs(e[:, j])
        assert np.mean(np.abs(e[:, j])) <= js["rms_position_error"] <= js["max_position_error"]
        assert js["max_torque"] <= result.robot.tau_max[j] + 1e-9
    ts = result.scenario["timing"]["ts"]
    np.testing.assert_allclose(np.diff(a["t"]), ts, rtol=1e-9)
    assert a["t"][-1] >= result.summary["reference"]["duration"]


def test_summary_of_known_errors():
    # Closed forms: e = A sin(2π t / T) over whole periods has max A and RMS A/√2; a
    # square wave ±B has max and RMS B; a command on its limit in 3 of 400 samples.
    from lwrsim.output.result import summarize

    robot = lwrsim.Robot.load()
    n, samples = robot.dof, 400
    t = np.arange(samples) * 1e-3
    amp = 1e-3 * np.arange(1, n + 1)
    e = amp * np.sin(2 * np.pi * 10 * np.arange(samples) / samples)[:, None]  # 40 samples a period: the peak is one
    ed = np.where(np.arange(samples) % 2 == 0, 2e-2, -2e-2)[:, None] * np.ones(n)
    tau = np.zeros((samples, n))
    tau[10, 2] = -7.5
    clipped = np.zeros((samples, n), dtype=bool)
    clipped[[5, 6, 7], 4] = True
    q = np.zeros((samples, n))
    arrays = {"t": t, "e": e, "ed": ed, "tau_cmd": tau, "clipped": clipped, "q": q, "q_d": q + e}
    s = summarize(arrays, robot, wall_time=0.1)
    for j, name in enumerate(robot.joint_names):
        js = s["joints"][name]
        assert js["max_position_error"] == pytest.approx(amp[j], rel=1e-12)
        assert js["rms_position_error"] == pytest.approx(amp[j] / np.sqrt(2), rel=1e-12)
        assert js["max_velocity_error"] == js["rms_velocity_error"] == pytest.approx(2e-2, rel=1e-15)
        assert js["max_torque"] == (7.5 if j == 2 else 0.0)
        assert js["clipped_samples"] == (3 if j == 4 else 0)
    assert s["max_position_error"] == pytest.approx(amp[-1], rel=1e-12)
    assert s["clipped_samples"] == 3 and s["samples"] == samples
    assert s["simulated_time"] == pytest.approx(0.4, rel=1e-12)
    assert s["real_time_factor"] == pytest.approx(4.0, rel=1e-12)


def test_run_directory(joint_analytic):
    result, out = joint_analytic
    for name in (
        "scenario.toml",
        "robot.toml",
        "versions.json",
        "summary.json",
        "timeseries.csv",
        "timeseries.npz",
        "positions.png",
        "velocities.png",
        "accelerations.png",
        "torques.png",
    ):
        assert (out / name).is_file(), name
        assert (out / name).stat().st_size > 0, name
    # What the figures show: the measurement (C0) beside the reference in the left
    # column, the error (C3) alone in the right one; the torque command (C0).
    for name in ("positions", "velocities", "accelerations"):
        img = image(out / f"{name}.png")
        half = img.shape[1] // 2
        meas, err = blend_mask(img, "C0"), blend_mask(img, "C3")  # (drawn anti-aliased)
        assert meas[:, :half].sum() > 1000 and err[:, half:].sum() > 1000, name
        assert meas[:, half:].sum() < 50 and err[:, :half].sum() < 50, name  # (the legend's samples)
    assert blend_mask(image(out / "torques.png"), "C0").sum() > 1000
    summary = json.loads((out / "summary.json").read_text())
    assert summary["max_position_error"] == result.summary["max_position_error"]
    table = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t" and f"q_{result.robot.joint_names[0]}" in header
    assert table.shape == (len(result.t), 1 + len(SIGNALS) * result.robot.dof)
    assert np.all(np.isfinite(table))
    col = header.index("q_A3")
    np.testing.assert_allclose(table[:, col], result.q[:, 2], rtol=1e-9, atol=1e-12)
    npz = np.load(out / "timeseries.npz")
    np.testing.assert_array_equal(npz["tau_cmd"], result.tau_cmd)


def test_resolved_scenario_reproduces_the_run(joint_analytic):
    result, out = joint_analytic
    again = lwrsim.run(out / "scenario.toml")
    np.testing.assert_array_equal(again.q, result.q)
    np.testing.assert_array_equal(again.tau_cmd, result.tau_cmd)


def test_settings_override(validate_result):
    slower = lwrsim.run("validate", reference__qd_max_deg_s=45, output__figures=False)
    assert slower.summary["reference"]["duration"] > validate_result.summary["reference"]["duration"]


def test_model_error_degrades_tracking():
    exact = lwrsim.run("joint", plant="analytic")
    wrong = lwrsim.run("joint", plant="analytic", model_error__robot="kuka_lwr4_cad")
    assert wrong.summary["max_position_error"] > 2 * exact.summary["max_position_error"]


def test_command_line(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "lwrsim.cli",
            "run",
            "validate",
            "--out",
            str(out),
            "--no-figures",
            "--set",
            "timing.settle=0.2",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert "max position error" in proc.stdout and str(out) in proc.stdout
    assert (out / "summary.json").is_file() and not (out / "positions.png").exists()
    bad = subprocess.run(
        [sys.executable, "-m", "lwrsim.cli", "run", "validate", "--set", "timing.ts=-1"], capture_output=True, text=True
    )
    assert bad.returncode == 2
    assert "timing.ts" in bad.stderr and "> 0" in bad.stderr
    listing = subprocess.run([sys.executable, "-m", "lwrsim.cli", "list"], capture_output=True, text=True)
    assert "joint" in listing.stdout and "validate" in listing.stdout and "kuka_lwr4" in listing.stdout


@pytest.fixture(scope="module")
def cartesian_result():
    return lwrsim.run("cartesian", plant="analytic")


def test_cartesian_tracking(cartesian_result):
    # Issue target: max position error <= 0.1 mm, orientation error <= 1 mrad.
    c = cartesian_result.summary["cartesian"]
    assert c["max_position_error"] <= 1e-4, c
    assert c["max_orientation_error"] <= 1e-3, c
    # The IGM solved every sample to its tolerance: DGM(q_d) = X_d (checked afresh here).
    assert c["igm"]["worst_position_residual"] < 1e-9
    assert c["igm"]["worst_orientation_residual"] < 1e-9
    # It starts from the singular upright pose (sigma_min = 0) and leaves it.
    assert c["igm"]["min_sigma_whole_run"] < 1e-9
    assert c["igm"]["min_sigma_cartesian_phase"] > 0.05


def test_cartesian_q_d_is_continuous(cartesian_result):
    # No jump: each sample's change of q_d is what the reference's own rate explains,
    # |Δq_d| ≈ |q̇_d| Ts to second order (a jump from a substituted solution would not be).
    r = cartesian_result
    ts = r.scenario["timing"]["ts"]
    dq = np.diff(r.q_d, axis=0)
    mid = 0.5 * (r.qd_d[1:] + r.qd_d[:-1]) * ts
    assert np.max(np.abs(dq - mid)) < 1e-6
    assert np.all(np.isfinite(r.q_d))


@pytest.mark.slow
def test_cartesian_pose_arrays(cartesian_result, tmp_path):
    r = cartesian_result
    # X from the logged q, recomputed here through the DGM at a few samples.
    for k in (0, len(r.t) // 2, len(r.t) - 1):
        t = r.robot.dgm(r.q[k])
        np.testing.assert_allclose(r.x[k, :3], t[:3, 3], atol=1e-12)
        np.testing.assert_allclose(lwrsim.bryant_to_rotation(r.x[k, 3:]), t[:3, :3], atol=1e-12)
    out = r.save(tmp_path / "cart")
    cart, path = image(out / "cartesian.png"), image(out / "path.png")
    half = cart.shape[1] // 2
    assert colour_mask(cart, "C0")[:, :half].sum() > 1000 and colour_mask(cart, "C3")[:, half:].sum() > 1000
    assert colour_mask(path, "C0").sum() > 200  # the measured tool path
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert "x_d_theta2" in header and "x_err_rz" in header


def test_cartesian_on_mujoco():
    # The built-in cartesian scenario runs on MuJoCo by default; the target
    # (max position error <= 0.1 mm, orientation <= 1 mrad) holds there too.
    r = lwrsim.run("cartesian", output__figures=False)
    assert r.summary["plant"] == "mujoco"
    c = r.summary["cartesian"]
    assert c["max_position_error"] <= 1e-4 and c["max_orientation_error"] <= 1e-3, c


def test_lab_example_is_refused_before_running():
    # The lab's X_initial = [2, 2, 2, 2, 2, 2]: 3.46 m from the shoulder, reach 0.79 m.
    sc = lwrsim.Scenario.load("cartesian")
    with pytest.raises(lwrsim.ScenarioError) as info:
        sc.with_settings(
            {"reference.positions": [[2, 2, 2], [0.5, 0, 0.3]], "reference.orientations": [[2, 2, 2], [0, 0, 0]]}
        )
    msg = str(info.value)
    assert "out of reach" in msg and "3.4641 m" in msg and "0.7900 m" in msg


def test_too_fast_cartesian_path_is_refused():
    with pytest.raises(lwrsim.ScenarioError, match=r"joint \d \(A\d\) for .* rad/s at t = .* velocity limit"):
        lwrsim.run(
            "cartesian",
            reference__v_max=2.0,
            reference__a_max=20.0,
            reference__w_max_deg_s=300,
            reference__wd_max_deg_s2=3000,
        )


@pytest.mark.slow
def test_reference_alone(tmp_path):
    arrays = lwrsim.reference("cartesian", out=tmp_path)
    for name in ("reference.csv", "reference.npz", "reference_joints.png", "reference_pose.png"):
        assert (tmp_path / name).is_file()
    for name in ("reference_joints", "reference_pose"):  # a trace (C0) in every axes
        assert colour_mask(image(tmp_path / f"{name}.png"), "C0").sum() > 2000, name
    assert arrays["q_d"].shape[1] == 7 and arrays["x_d"].shape[1] == 6
    np.testing.assert_allclose(arrays["q_d"][0], 0.0, atol=1e-15)  # starts at the singular q = 0
    proc = subprocess.run(
        [sys.executable, "-m", "lwrsim.cli", "reference", "joint", "--out", str(tmp_path / "j"), "--no-figures"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    table = np.loadtxt(tmp_path / "j" / "reference.csv", delimiter=",", skiprows=1)
    assert np.all(np.isfinite(table)) and table.shape[1] == 1 + 3 * 7


def test_rk4_without_enough_substeps_is_refused():
    # tanh(q̇/ε) with ε = 1e-3 is stiff on the LWR's wrist friction: explicit RK4 at
    # one step per millisecond would chatter, so the scenario is refused up front.
    with pytest.raises(lwrsim.ScenarioError, match=r"plant.substeps.*at least \d+ sub-steps"):
        lwrsim.run("joint", plant="analytic", plant__integrator="rk4")


@pytest.mark.slow
def test_joint_on_mujoco_and_compare(tmp_path):
    # The default joint scenario runs on MuJoCo, the independent engine: docs/model.md §22
    # expects errors of order 1e-4 rad and 1e-3 rad/s or better.
    mj = lwrsim.run("joint")
    assert mj.summary["plant"] == "mujoco"
    assert mj.summary["max_position_error"] < 1e-4
    assert mj.summary["max_velocity_error"] < 2e-3
    assert mj.mjcf and "<mujoco" in mj.mjcf
    out = mj.save(tmp_path / "mj")
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(out / "model.xml"))  # loads by itself
    assert model.nv == 7
    # Friction off and RK4 on both plants: the two engines agree to 1e-5 rad (issue
    # target); with friction on the difference is reported (soft constraint).
    comp = lwrsim.compare("joint", plant__friction=False, plant__integrator="rk4", out=tmp_path / "cmp")
    assert comp.summary["signals"]["q"]["all_joints_max"] < 1e-5
    for name in (
        "comparison.json",
        "compare_positions.png",
        "compare_torques.png",
        "analytic/summary.json",
        "mujoco/model.xml",
    ):
        assert (tmp_path / "cmp" / name).is_file(), name
    for name in ("compare_positions", "compare_torques"):  # both plants' traces (C0, C1) and their difference (C3)
        img = image(tmp_path / "cmp" / f"{name}.png")
        assert all(colour_mask(img, c).sum() > 500 for c in ("C0", "C1", "C3")), name
    with_friction = lwrsim.compare("joint", output__figures=False)
    assert 0 < with_friction.summary["signals"]["q"]["all_joints_max"] < 1e-3
