"""`lwrsim lab`: one offline HTML page with the core inside, compiled to
WebAssembly (crates/lwrsim-wasm; the committed build, checked against the
source by tests/test_lab.py: see `lwrsim.viz.labwasm`).

*teach*: a slider per joint, the tool pose and σ_min of the Jacobian as the
sliders move, a tool target solved by the core's IGM (or its refusal).
*re-run*: the scenario's controller, delay, trajectory and model error changed
and the closed loop re-simulated on the analytic plant in the page, as
`lwrsim.run(..., plant="analytic")` runs it; plots, the summary table and a 3-D
replay; the scenario.toml of what is on screen, which `lwrsim run` reproduces.

No network: the wasm (base64), the scripts and plotly.js are all inline."""

from __future__ import annotations

import base64
import html
import json
from importlib.resources import files
from pathlib import Path

import numpy as np

from ..errors import LwrsimError
from ..scenario import Scenario
from .report import _write, plotly_js
from .shapes import arm_shapes


class LabError(LwrsimError, ValueError):
    """A scenario the lab page cannot re-run (it says which field and why)."""


def _asset(name: str) -> str:
    return (files("lwrsim") / "data" / "lab" / name).read_text(encoding="utf-8")


def wasm_bytes() -> bytes:
    """The lab's WebAssembly module (the committed build of crates/lwrsim-wasm)."""
    return (files("lwrsim") / "data" / "lab" / "lwrsim_wasm.wasm").read_bytes()


def robot_description(robot) -> bytes:
    """The robot as lwrsim-wasm's `lab_robot` reads it (float64, little-endian):
    n, gravity, base and tool (row-major), then per joint sigma, alpha, d, theta,
    r, the 17 standard parameters and the limits q_min, q_max, qd_max, qdd_max,
    tau_max: the numbers of the Rust model, bit for bit."""
    n = robot.dof
    chi = np.asarray(robot.parameters(), dtype=float).reshape(n, -1)
    lim = np.column_stack([robot.q_min, robot.q_max, robot.qd_max, robot.qdd_max, robot.tau_max])
    joints = np.hstack([np.asarray(robot.mdh, dtype=float), chi, lim])
    x = np.concatenate(
        [[n], robot.gravity_vector, np.asarray(robot.base).ravel(), np.asarray(robot.tool).ravel(), joints.ravel()]
    )
    return np.ascontiguousarray(x, dtype="<f8").tobytes()


def scenario_for_lab(sc: Scenario) -> dict:
    """What the page re-runs: the scenario's joint reference, its controller and
    timing, on the analytic plant (refused, naming the field, where the page
    cannot run what `lwrsim run` would)."""
    r = sc.resolved
    where = f"{sc.source}"
    if r["reference"]["type"] != "joint":
        raise LabError(
            f"{where}: field 'reference.type': the lab re-runs joint trajectories (\"joint\"), "
            f"got {r['reference']['type']!r}"
        )
    c = r["controller"]
    if c["type"] not in ("pid", "computed_torque"):
        raise LabError(
            f"{where}: field 'controller.type': the lab runs the pid and computed_torque controllers, got {c['type']!r}"
        )
    for section in ("sensors", "payload", "external_wrench"):
        if r.get(section):
            raise LabError(
                f"{where}: section [{section}]: the lab runs exact measurements without loads; "
                f"remove the section to open this scenario in the lab"
            )
    if r["model_error"].get("robot"):
        raise LabError(
            f"{where}: field 'model_error.robot': the lab's model error is a scale of the plant's "
            f"parameters (model_error.scale); a model from another robot file is not supported"
        )
    if not r["plant"].get("friction", True):
        raise LabError(f"{where}: field 'plant.friction': the lab's analytic plant has the robot's friction")
    t = r["timing"]
    ref = r["reference"]
    robot_name = r["robot"]["name"]
    if isinstance(robot_name, str) and (robot_name.endswith((".toml", ".urdf")) or "/" in robot_name):
        robot_name = str((sc.base_dir / robot_name).resolve())
    return {
        "name": sc.name,
        "robot_name": robot_name,
        "ts": t["ts"],
        "settle": t["settle"],
        "duration": t.get("duration"),
        "delay_samples": t["delay_samples"],
        "points": ref["points"],
        "kv": ref["qd_max"],
        "ka": ref["qdd_max"],
        "dwell": ref["dwell"],
        "controller": c,
        "model_scale": r["model_error"]["scale"],
        "plant": {k: r["plant"][k] for k in ("integrator", "substeps", "friction_epsilon")},
    }


def lab_data(scenario: str | Path | Scenario = "joint") -> dict:
    """Everything the page needs, as JSON: the robot (the Rust model's numbers),
    the scenario's settings on the analytic plant, the visual model, the module."""
    from ..runner.plan import apply_overrides, as_scenario

    sc = apply_overrides(as_scenario(scenario), "analytic")
    robot = sc.robot()
    s = scenario_for_lab(sc)
    finite = lambda v: [float(x) if np.isfinite(x) else None for x in v]  # noqa: E731 (JSON has no inf)
    return {
        "robot": {
            "name": robot.name,
            "n": robot.dof,
            "joint_names": list(robot.joint_names),
            "description": base64.b64encode(robot_description(robot)).decode("ascii"),
            "revolute": [bool(x) for x in robot.revolute],
            "q_min": [float(x) if np.isfinite(x) else -np.pi for x in robot.q_min],
            "q_max": [float(x) if np.isfinite(x) else np.pi for x in robot.q_max],
            "tau_max": finite(robot.tau_max),
            "tool_p": [float(x) for x in np.asarray(robot.tool)[:3, 3]],
            "q_start": [float(x) for x in s["points"][0]],
        },
        "scenario": s,
        "shapes": arm_shapes(robot),
        "wasm": base64.b64encode(wasm_bytes()).decode("ascii"),
    }


CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0 auto;max-width:1280px;padding:0 16px;color:#222}
h1{font-size:1.5em;margin-top:.8em} h2{font-size:1.2em;margin-top:1.4em;border-bottom:1px solid #ddd}
.row{display:flex;gap:20px;flex-wrap:wrap;align-items:flex-start} .row>div{max-width:660px} canvas{border:1px solid #ddd;cursor:grab;touch-action:none}
.slider{display:flex;gap:8px;align-items:center;font-size:.9em;margin:2px 0} .slider label{width:3em} .slider input{width:260px}
.slider span{width:4.5em;text-align:right;font-variant-numeric:tabular-nums}
#pose,#sigma{font-family:ui-monospace,monospace;font-size:.9em;margin:.4em 0}
.form{display:grid;grid-template-columns:max-content 1fr;gap:4px 10px;font-size:.9em;align-items:center}
.form{max-width:640px} .form input[type=text],.form select{width:20em} textarea{width:20em;height:6.5em;font-family:ui-monospace,monospace;font-size:.85em}
.refused{color:#a40000;background:#fff0f0;padding:6px;border:1px solid #f2b8b8;white-space:pre-wrap}
.solved{color:#14532d;background:#f0fff4;padding:6px;border:1px solid #b7e4c7}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em} td,th{border:1px solid #ddd;padding:3px 8px;text-align:right}
th{background:#f4f4f4} td:first-child{text-align:left}
pre{background:#f7f7f7;padding:8px;overflow:auto;font-size:.8em;max-height:28em} .plot{width:100%;min-height:330px}
button{font-size:.95em;padding:3px 12px} .igm input{width:6em}
"""


def _body(data: dict) -> str:
    sc = data["scenario"]
    friction = "".join(f'<option value="{f}">{f}</option>' for f in _friction_names())
    integ = html.escape(f"{sc['plant']['integrator']}, {sc['plant']['substeps']} sub-step(s)")
    igm = "".join(
        f'<label>{a} <input type="text" id="igm-{k}"></label> '
        for a, k in (
            ("x (m)", "x"),
            ("y (m)", "y"),
            ("z (m)", "z"),
            ("θ1 (deg)", "t1"),
            ("θ2 (deg)", "t2"),
            ("θ3 (deg)", "t3"),
        )
    )
    return f"""
<h1>lwrsim lab: {html.escape(sc["name"])} on the analytic plant, the core running in this page</h1>
<p>Everything below is computed here by lwrsim's Rust core compiled to WebAssembly: no server, no network.
Drag a 3-D view to turn it, scroll to zoom.</p>
<h2 id="teach">teach: move the joints, solve a tool target</h2>
<div class="row"><canvas id="teach3d" width="560" height="460"></canvas>
<div><div id="sliders"></div><div id="pose"></div><div id="sigma"></div>
<p class="igm"><b>IGM target</b> (Bryant angles, seed: the sliders; or drag its ring in the 3-D view, or click
the view and use the arrow keys and page up/down: the arm follows)<br>{igm}<button id="igm-solve">solve</button></p>
<div id="igm-out"></div></div></div>
<h2 id="rerun-h">re-run: change the controller, the delay, the trajectory, the model error</h2>
<div class="row"><div class="form">
<label for="ctl-type">controller</label><select id="ctl-type"><option value="ct-omega">computed torque (ω, ζ)</option>
<option value="ct-gains">computed torque (Kp, Kv)</option><option value="pid">PID</option></select>
<label data-kind="ct-omega" for="ctl-omega">ω (rad/s)</label><input data-kind="ct-omega" type="text" id="ctl-omega">
<label data-kind="ct-omega" for="ctl-zeta">ζ</label><input data-kind="ct-omega" type="text" id="ctl-zeta">
<label data-kind="ct-gains pid" for="ctl-kp">Kp</label><input data-kind="ct-gains pid" type="text" id="ctl-kp">
<label data-kind="ct-gains" for="ctl-kvg">Kv</label><input data-kind="ct-gains" type="text" id="ctl-kvg">
<label data-kind="pid" for="ctl-ki">Ki</label><input data-kind="pid" type="text" id="ctl-ki">
<label data-kind="pid" for="ctl-kd">Kd</label><input data-kind="pid" type="text" id="ctl-kd">
<label data-kind="pid" for="ctl-fc">fc (Hz)</label><input data-kind="pid" type="text" id="ctl-fc">
<label data-kind="pid" for="ctl-imax">i_max (rad·s, empty: none)</label><input data-kind="pid" type="text" id="ctl-imax">
<label data-kind="pid" for="ctl-gravity">gravity compensation</label><input data-kind="pid" type="checkbox" id="ctl-gravity">
<label data-kind="ct-omega ct-gains" for="ctl-friction">friction compensation</label><select data-kind="ct-omega ct-gains" id="ctl-friction">{friction}</select>
<label for="delay">delay (samples)</label><input type="text" id="delay">
<label for="points">points (deg, one a line)</label><textarea id="points"></textarea>
<label for="ref-kv">velocity limit (deg/s)</label><input type="text" id="ref-kv">
<label for="ref-ka">acceleration limit (deg/s²)</label><input type="text" id="ref-ka">
<label for="dwell">dwell (s)</label><input type="text" id="dwell">
<label for="settle">settle (s)</label><input type="text" id="settle">
<label for="model-scale">model error (scale of the controller's model)</label><input type="text" id="model-scale">
<span></span><span>plant: analytic ({integ}), Ts = {sc["ts"]} s. One value: every joint; or one per joint.</span>
<span></span><span><button id="rerun">re-run</button> <button id="toml-btn">scenario.toml of this</button></span>
</div>
<div style="max-width:570px"><canvas id="replay3d" width="560" height="430"></canvas><br>
<button id="replay-play">play</button> <input type="range" id="replay-t" min="0" max="0" value="0" style="width:380px">
<span id="replay-time"></span><br><small>solid: measured arm; blue ghost: the reference; red: the tool path;
dashed blue: the reference's</small></div></div>
<div id="run-status"></div>
<div id="summary"></div>
<pre id="toml-out"></pre>
<div id="plot-q" class="plot"></div><div id="plot-e" class="plot"></div><div id="plot-tau" class="plot"></div>
"""


def _friction_names() -> list[str]:
    from .. import _core

    return list(_core.NAMES["friction"])


def lab_page(scenario: str | Path | Scenario = "joint") -> str:
    data = lab_data(scenario)
    blob = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    title = f"lwrsim lab: {data['scenario']['name']}"
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{CSS}</style>"
        f"<script>{plotly_js()}</script></head><body>{_body(data)}"
        f'<script type="application/json" id="lab-data">{blob}</script>'
        f"<script>{_asset('arm3d.js')}</script><script>{_asset('lab.js')}</script></body></html>\n"
    )


def lab(scenario: str | Path | Scenario = "joint", out: str | Path = "lab.html", force: bool = False) -> Path:
    """Writes the lab page for `scenario` (default the joint experiment) to `out`, whole or
    not at all (an existing file only with force); returns its path."""
    return _write(Path(out), lab_page(scenario), force)


__all__ = ["lab", "lab_page", "lab_data", "robot_description", "scenario_for_lab", "LabError"]
