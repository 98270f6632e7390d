"""`lwrsim report`: one self-contained HTML file per run (or comparison) that
opens offline: the scenario, the summary table, interactive plots of every
signal (plotly.js, embedded inline), a 3-D replay of the arm's visual model
(the videos' links, housings and pedestal, drawn by arm3d.js) with a time slider,
the robot's parameters and the versions. No script, style or font is fetched.

The figures are written as plotly.js JSON directly (numbers as base64 float32
typed arrays, lines reduced to a min/max envelope per screen column), which
keeps a 10 s run's page small and fast to write."""

from __future__ import annotations

import base64
import functools
import html
import json
from pathlib import Path

import numpy as np

from ..errors import LwrsimError
from .decimate import envelope_indices
from .frames import frame_origins

REPLAY_FRAMES = 120
COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"]


class ReportError(LwrsimError, ValueError):
    """An output that cannot be written."""


@functools.cache
def plotly_js() -> str:
    """plotly.js, vendored in lwrsim/data/plotly.min.js.gz (its version and MIT
    licence in plotly.min.js.txt beside it): no network, no plotly package."""
    import gzip
    from importlib.resources import files

    return gzip.decompress((files("lwrsim") / "data" / "plotly.min.js.gz").read_bytes()).decode("utf-8")


def _typed(x) -> dict:
    a = np.ascontiguousarray(np.asarray(x, dtype=np.float32))
    return {"dtype": "f4", "bdata": base64.b64encode(a.tobytes()).decode("ascii")}


def _units(revolute: np.ndarray):
    """(scale, unit, error scale, error unit) per joint: deg and mdeg, or m and mm."""
    return [(np.degrees(1.0), "deg", np.degrees(1.0) * 1e3, "mdeg") if r else (1.0, "m", 1e3, "mm") for r in revolute]


def _ax(letter: str, k: int, key: bool = False) -> str:
    """plotly's names: axis k is "x", "x2", ... (layout keys "xaxis", "xaxis2", ...)."""
    suffix = "" if k == 1 else str(k)
    return f"{letter}axis{suffix}" if key else f"{letter}{suffix}"


def _grid(n_rows: int, n_cols: int, height_per_row: int = 130) -> dict:
    """A layout of n_rows × n_cols axes sharing x per column."""
    layout = {
        "height": 90 + height_per_row * n_rows,
        "margin": {"l": 70, "r": 20, "t": 70, "b": 40},
        "showlegend": True,
        "legend": {"orientation": "h", "x": 0, "y": 1.0, "yanchor": "bottom"},
        "hovermode": "x unified",
    }
    gap = 0.04 if n_rows > 1 else 0.0
    h = (1 - gap * (n_rows - 1)) / n_rows
    wgap = 0.08
    w = (1 - wgap * (n_cols - 1)) / n_cols
    for r in range(n_rows):
        for c in range(n_cols):
            k = r * n_cols + c + 1
            y0 = 1 - (r + 1) * h - r * gap
            layout[_ax("x", k, True)] = {
                "domain": [c * (w + wgap), c * (w + wgap) + w],
                "anchor": _ax("y", k),
                "matches": _ax("x", c + 1) if k > n_cols else None,
                "showticklabels": r == n_rows - 1,
                "title": {"text": "time (s)"} if r == n_rows - 1 else None,
            }
            layout[_ax("y", k, True)] = {"domain": [y0, y0 + h], "anchor": _ax("x", k)}
    return {
        k: ({kk: vv for kk, vv in v.items() if vv is not None} if isinstance(v, dict) else v) for k, v in layout.items()
    }


def _line(t, y, k: int, name: str, color: str, dash: str = "solid", legend: bool = False, width: float = 1.4) -> dict:
    """One line, reduced to its own min/max envelope (every peak kept)."""
    idx = envelope_indices(len(t), y=y)
    return {
        "type": "scatter",
        "mode": "lines",
        "x": _typed(t[idx]),
        "y": _typed(y[idx]),
        "xaxis": _ax("x", k),
        "yaxis": _ax("y", k),
        "name": name,
        "legendgroup": name,
        "showlegend": legend,
        "line": {"color": color, "dash": dash, "width": width},
    }


def tracking_plot(
    t,
    ref,
    meas,
    names,
    units,
    quantity: str,
    suffix: str,
    ref_label="reference",
    meas_label="measured",
    err_label="reference − measured",
) -> dict:
    """Left: reference and measured per joint; right: their difference."""
    n = ref.shape[1]
    data, layout = [], _grid(n, 2)
    for j in range(n):
        s, u, es, eu = units[j]
        k = 2 * j + 1
        data.append(_line(t, ref[:, j] * s, k, ref_label, "#555", "dash", j == 0))
        data.append(_line(t, meas[:, j] * s, k, meas_label, COLORS[0], legend=j == 0))
        data.append(_line(t, (ref[:, j] - meas[:, j]) * es, k + 1, err_label, COLORS[3], legend=j == 0))
        layout[_ax("y", k, True)]["title"] = {"text": f"{names[j]} ({u}{suffix})"}
        layout[_ax("y", k + 1, True)]["title"] = {"text": f"error ({eu}{suffix})"}
    layout["title"] = {"text": f"{quantity}: {ref_label} and {meas_label} (left), {err_label} (right)"}
    return {"data": data, "layout": layout}


def torque_plot(t, a: dict, names, tau_max, revolute) -> dict:
    n = a["tau_cmd"].shape[1]
    data, layout = [], _grid(n, 1)
    t_ends = [float(t[0]), float(t[-1])]
    for j in range(n):
        k = j + 1
        data.append(_line(t, a["tau_cmd"][:, j], k, "motor command τ_cmd", COLORS[0], legend=j == 0))
        data.append(_line(t, a["tau_applied"][:, j], k, "applied (after clipping)", COLORS[1], "dot", j == 0))
        data.append(_line(t, a["tau_s"][:, j], k, "sensor τ_s", COLORS[2], legend=j == 0))
        for sgn in (-1, 1):
            data.append(
                {
                    "type": "scatter",
                    "mode": "lines",
                    "x": t_ends,
                    "y": [sgn * tau_max[j]] * 2,
                    "xaxis": _ax("x", k),
                    "yaxis": _ax("y", k),
                    "name": "limit ±τ_max",
                    "legendgroup": "limit",
                    "showlegend": j == 0 and sgn == 1,
                    "hoverinfo": "skip",
                    "line": {"color": "#999", "dash": "dot", "width": 1},
                }
            )
        clipped = np.flatnonzero(a["clipped"][:, j])
        if clipped.size:
            keep = clipped[np.unique(np.linspace(0, clipped.size - 1, min(clipped.size, 2000)).astype(int))]
            data.append(
                {
                    "type": "scatter",
                    "mode": "markers",
                    "x": _typed(t[keep]),
                    "y": _typed(a["tau_cmd"][keep, j]),
                    "xaxis": _ax("x", k),
                    "yaxis": _ax("y", k),
                    "name": "clipped samples",
                    "legendgroup": "clip",
                    "showlegend": True,
                    "marker": {"color": "red", "size": 4},
                }
            )
        layout[_ax("y", k, True)]["title"] = {"text": f"{names[j]} ({'N·m' if revolute[j] else 'N'})"}
    layout["title"] = {"text": "torques, with the limits ±τ_max (red dots: samples clipped to the limit)"}
    return {"data": data, "layout": layout}


def pose_plot(t, x_d, x, x_err, t0: float) -> dict:
    data, layout = [], _grid(6, 2)
    from .frames import relative_rotvec

    x_d, x = relative_rotvec(t, t0, x_d, x)
    labels = ["x (m)", "y (m)", "z (m)", "rot. vector x (deg)", "rot. vector y (deg)", "rot. vector z (deg)"]
    err = [
        "x error (mm)",
        "y error (mm)",
        "z error (mm)",
        "rot. vector x (mdeg)",
        "rot. vector y (mdeg)",
        "rot. vector z (mdeg)",
    ]
    for c in range(6):
        s, es = (1.0, 1e3) if c < 3 else (np.degrees(1.0), np.degrees(1.0) * 1e3)
        k = 2 * c + 1
        data.append(_line(t, x_d[:, c] * s, k, "desired X_d", "#555", "dash", c == 0))
        data.append(_line(t, x[:, c] * s, k, "measured X", COLORS[0], legend=c == 0))
        data.append(_line(t, x_err[:, c] * es, k + 1, "pose error", COLORS[3], legend=c == 0))
        layout[_ax("y", k, True)]["title"] = {"text": labels[c]}
        layout[_ax("y", k + 1, True)]["title"] = {"text": err[c]}
    layout["title"] = {
        "text": "tool pose (orientation: rotation vector of R R₀ᵀ, R₀ = R_d where the Cartesian motion "
        "starts) and pose error (position; rotation vector of R_d Rᵀ)"
    }
    return {"data": data, "layout": layout}


def replay_view(robot, t, q_a, q_b, label_a="measured", label_b="reference", frames: int = REPLAY_FRAMES) -> dict:
    """The 3-D replay's data: the arm's visual model (`lwrsim.viz.shapes`: the
    links, housings and pedestal the videos show), the world transforms of its
    frames at `frames` instants for arm a (drawn solid) and arm b (a translucent
    ghost), both tool paths; drawn by arm3d.js with a time slider and play."""
    from .shapes import arm_shapes
    from .shapes import frames as frame_transforms

    ks = np.unique(np.linspace(0, len(t) - 1, min(frames, len(t))).astype(int))
    path_idx = np.unique(np.linspace(0, len(t) - 1, min(len(t), 2000)).astype(int))
    pa, pb = frame_origins(robot, q_a[path_idx]), frame_origins(robot, q_b[path_idx])

    def rows(x):
        return np.round(x, 6).tolist()

    return {
        "model": arm_shapes(robot),
        "t": [float(t[k]) for k in ks],
        "a": rows(frame_transforms(robot, q_a[ks]).reshape(len(ks), -1)),
        "b": rows(frame_transforms(robot, q_b[ks]).reshape(len(ks), -1)),
        "paths": [
            {"points": rows(pb[:, -1]), "color": "#5aa6ff", "dash": True, "width": 2},
            {"points": rows(pa[:, -1]), "color": "#d62728", "width": 2},
        ],
        "labels": [label_a, label_b],
    }


def _replay_div(replay: dict) -> str:
    a, b = (html.escape(x) for x in replay["labels"])
    return (
        f'<div id="fig_replay"><canvas id="replay3d" width="1000" height="560"></canvas><br>'
        f'<button id="replay-play">play</button> <input type="range" id="replay-t" min="0" '
        f'max="{len(replay["t"]) - 1}" value="0" style="width:700px"> <span id="replay-time"></span><br>'
        f"<small>solid: the arm ({a}); blue ghost: {b}; red: the tool path ({a}); dashed blue: {b}'s. "
        f"Drag to turn the view, scroll to zoom.</small></div>"
    )


REPLAY_JS = """
(function(){const R=REPLAY;if(!R)return;const view=new Arm3D(document.getElementById('replay3d'),R.model);
const sl=document.getElementById('replay-t'),lab=document.getElementById('replay-time'),btn=document.getElementById('replay-play');
const show=(i)=>{lab.textContent='t = '+R.t[i].toFixed(2)+' s';view.draw([{frames:R.b[i],rgb:[0.35,0.65,1.0],alpha:0.35,arm_only:true},
{frames:R.a[i],rgb:null,alpha:1}],R.paths);};
sl.addEventListener('input',()=>show(Number(sl.value)));let timer=null;
const dt=Math.max(16,1000*(R.t[R.t.length-1]-R.t[0])/Math.max(R.t.length-1,1));
btn.addEventListener('click',()=>{if(timer){clearInterval(timer);timer=null;btn.textContent='play';return;}
if(Number(sl.value)>=R.t.length-1)sl.value='0';btn.textContent='pause';timer=setInterval(()=>{const i=Number(sl.value)+1;
if(i>=R.t.length){clearInterval(timer);timer=null;btn.textContent='play';return;}sl.value=String(i);show(i);},dt);});show(0);})();
"""


def _table(rows: list[list], header: list[str]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def lab_note(result) -> str:
    """How to open the run's experiment in the lab page (`lwrsim lab`), where it can
    be changed and re-run in the browser; nothing for a run the lab cannot re-run."""
    from .lab import LabError, scenario_for_lab

    try:
        scenario_for_lab(result.scenario)
    except LabError:
        return ""
    where = Path(result.out_dir) / "scenario.toml" if result.out_dir is not None else "SCENARIO.toml"
    return (
        f"<p>Change this experiment (controller, delay, trajectory, model error) and re-run it in a browser: "
        f"<code>lwrsim lab {html.escape(str(where))}</code> writes the lab page, the core inside it.</p>"
    )


def summary_table(result) -> str:
    s = result.summary
    units = _units(result.robot.revolute)
    rows = []
    for j, (name, js) in enumerate(s["joints"].items()):
        _, u, es, eu = units[j]
        rows.append(
            [
                name,
                f"{js['max_position_error'] * es:.4g} {eu}",
                f"{js['rms_position_error'] * es:.4g} {eu}",
                f"{js['max_velocity_error'] * es:.4g} {eu}/s",
                f"{js['max_torque']:.4g}",
                f"{js['torque_limit']:.4g}",
                js["clipped_samples"],
            ]
        )
    head = ["joint", "max |e|", "rms e", "max |ė|", "max |τ_cmd| (N·m)", "τ_max (N·m)", "clipped samples"]
    info = [
        ["scenario", s.get("scenario", result.scenario.name)],
        ["plant", s.get("plant", "")],
        ["controller", s.get("controller", "")],
        ["simulated time", f"{s['simulated_time']:.3f} s"],
        ["samples", s["samples"]],
        ["wall time", f"{s['wall_time'] * 1e3:.1f} ms"],
        ["real-time factor", f"{s['real_time_factor']:.0f}×"],
    ]
    if "max_position_error" in s.get("cartesian", {}):  # none when the run ends before the Cartesian phase
        c = s["cartesian"]
        info += [
            ["max tool position error", f"{c['max_position_error'] * 1e3:.4g} mm"],
            ["max tool orientation error", f"{np.degrees(c['max_orientation_error']) * 1e3:.4g} mdeg"],
        ]
    return _table(info, ["", ""]) + _table(rows, head)


def _scenario_text(result) -> str:
    import tomli_w

    from ..output.result import _toml_safe

    return tomli_w.dumps(_toml_safe(result.scenario.resolved))


def _versions(result) -> dict:
    if result.out_dir is not None and (Path(result.out_dir) / "versions.json").is_file():
        try:
            return json.loads((Path(result.out_dir) / "versions.json").read_text())
        except (OSError, ValueError):
            pass
    from ..output.result import versions

    return versions()


CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0 auto;max-width:1200px;padding:0 16px;color:#222}
h1{font-size:1.5em;margin-top:1em} h2{font-size:1.2em;margin-top:1.6em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em} td,th{border:1px solid #ddd;padding:3px 8px;text-align:right}
th{background:#f4f4f4} td:first-child{text-align:left}
pre{background:#f7f7f7;padding:8px;overflow:auto;font-size:.8em;max-height:28em}
nav a{margin-right:1em} .plot{width:100%} canvas{border:1px solid #ddd;cursor:grab;touch-action:none}
"""


def _page(title: str, sections: list[tuple[str, str]], figures: dict[str, dict], replay: dict | None = None) -> str:
    nav = " ".join(
        f'<a href="#{sid}">{html.escape(h)}</a>' for sid, h in ((f"s{i}", h) for i, (h, _) in enumerate(sections))
    )
    body = "".join(f'<h2 id="s{i}">{html.escape(h)}</h2>{content}' for i, (h, content) in enumerate(sections))
    figs = json.dumps(figures, separators=(",", ":")).replace("</", "<\\/")
    from importlib.resources import files

    arm3d = (files("lwrsim") / "data" / "lab" / "arm3d.js").read_text(encoding="utf-8")
    rp = json.dumps(replay, separators=(",", ":")).replace("</", "<\\/") if replay else "null"
    script = (
        "const FIGS="
        + figs
        + ";\n"
        + "const REPLAY="
        + rp
        + ";\n"
        + arm3d
        + REPLAY_JS
        + "const CONFIG={responsive:true,displaylogo:false};\n"
        "window.lwrsimReady=Promise.all(Object.entries(FIGS).map(([id,f])=>"
        "Plotly.newPlot(id,f.data,f.layout,CONFIG).then(gd=>f.frames?Plotly.addFrames(gd,f.frames):gd)));\n"
    )
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{CSS}</style>"
        f"<script>{plotly_js()}</script></head><body>"
        f"<h1>{html.escape(title)}</h1><nav>{nav}</nav>{body}"
        f"<script>{script}</script></body></html>\n"
    )


def _div(fid: str) -> str:
    return f'<div id="{fid}" class="plot"></div>'


def run_figures(result) -> dict[str, dict]:
    a, robot = result.arrays, result.robot
    t, names, rev = a["t"], robot.joint_names, robot.revolute
    units = _units(rev)
    figs = {
        "fig_positions": tracking_plot(t, a["q_d"], a["q"], names, units, "joint positions", ""),
        "fig_velocities": tracking_plot(t, a["qd_d"], a["qd"], names, units, "joint velocities", "/s"),
        "fig_accelerations": tracking_plot(t, a["qdd_d"], a["qdd"], names, units, "joint accelerations", "/s²"),
        "fig_torques": torque_plot(t, a, names, robot.tau_max, rev),
    }
    if "x_d" in a:
        figs["fig_pose"] = pose_plot(t, a["x_d"], a["x"], a["x_err"], result.summary["reference"]["cartesian_start"])
    return figs


def _robot_section(robot) -> str:
    from ..model.report import robot_report as _robot_report

    return f"<pre>{html.escape(_robot_report(robot))}</pre>"


def _write(out: Path, text: str, force: bool = False) -> Path:
    """The report, whole or not at all (lwrsim.output.writer); an existing file only with force."""
    from ..output.writer import output_files

    out = Path(out)
    if not out.parent.is_dir():
        raise ReportError(f"{out}: the folder {out.parent} does not exist")
    with output_files([out], force) as (tmp,):
        tmp.write_text(text, encoding="utf-8")
    return out


def report(result, out: str | Path | None = None, force: bool = False) -> Path:
    """Writes the run's HTML report (default RUN_DIR/report.html); returns its
    path. An existing file is replaced only with force=True."""
    if out is None:
        if result.out_dir is None:
            raise ReportError("no output file: give out= (the result has no run directory)")
        out = Path(result.out_dir) / "report.html"
    figs = run_figures(result)
    a = result.arrays
    replay = replay_view(result.robot, a["t"], a["q"], a["q_d"])
    s = result.summary
    title = f"lwrsim run: {s.get('scenario', result.scenario.name)} on the {s.get('plant', '')} plant"
    sections = [
        ("summary", summary_table(result) + lab_note(result)),
        ("3-D replay", _replay_div(replay)),
        ("joint positions", _div("fig_positions")),
        ("joint velocities", _div("fig_velocities")),
        ("joint accelerations", _div("fig_accelerations")),
        ("torques", _div("fig_torques")),
    ]
    if "fig_pose" in figs:
        sections.append(("tool pose", _div("fig_pose")))
    sections += [
        ("scenario (resolved)", f"<pre>{html.escape(_scenario_text(result))}</pre>"),
        ("robot", _robot_section(result.robot)),
        ("versions", _table([[k, v] for k, v in _versions(result).items()], ["", ""])),
    ]
    return _write(Path(out), _page(title, sections, figs, replay), force)


def comparison_report(comp, out: str | Path, force: bool = False) -> Path:
    """Both plants' runs overlaid, their differences, both arms in the replay."""
    plants = list(comp.results)
    a, b = (comp.results[p] for p in plants)
    robot, t = a.robot, a.arrays["t"]
    names, units = robot.joint_names, _units(robot.revolute)
    diff = f"{plants[0]} − {plants[1]}"
    replay = replay_view(robot, t, a.arrays["q"], b.arrays["q"], plants[0], plants[1])
    figs: dict[str, dict] = {}
    for key, sig, label, suffix in (("fig_q", "q", "joint positions", ""), ("fig_qd", "qd", "joint velocities", "/s")):
        figs[key] = tracking_plot(
            t,
            a.arrays[sig],
            b.arrays[sig],
            names,
            units,
            label,
            suffix,
            ref_label=plants[0],
            meas_label=plants[1],
            err_label=diff,
        )
    nm = [(1.0, "N·m", 1.0, "N·m")] * robot.dof
    figs["fig_tau"] = tracking_plot(
        t,
        a.arrays["tau_cmd"],
        b.arrays["tau_cmd"],
        names,
        nm,
        "motor torques",
        "",
        ref_label=plants[0],
        meas_label=plants[1],
        err_label=diff,
    )
    s = comp.summary
    rows = []
    for j, name in enumerate(names):
        _, _, es, eu = units[j]
        rows.append(
            [
                name,
                f"{s['signals']['q'][name]['max'] * es:.4g} {eu}",
                f"{s['signals']['q'][name]['rms'] * es:.4g} {eu}",
                f"{s['signals']['qd'][name]['max'] * es:.4g} {eu}/s",
                f"{s['signals']['tau_cmd'][name]['max']:.4g} N·m",
            ]
        )
    table = _table(rows, ["joint", f"max |{diff}| q", "rms", "max q̇", "max τ_cmd"])
    track = _table(
        [
            [p, f"{np.degrees(v['max_position_error']) * 1e3:.4g} mdeg", f"{v['wall_time'] * 1e3:.1f} ms"]
            for p, v in s["tracking"].items()
        ],
        ["plant", "max tracking error", "wall time"],
    )
    title = f"lwrsim comparison: {s['scenario']} on the {plants[0]} and {plants[1]} plants"
    sections = [
        ("differences", table + track),
        ("3-D replay (solid: " + plants[0] + ", ghost: " + plants[1] + ")", _replay_div(replay)),
        ("joint positions", _div("fig_q")),
        ("joint velocities", _div("fig_qd")),
        ("motor torques", _div("fig_tau")),
        ("scenario (resolved)", f"<pre>{html.escape(_scenario_text(a))}</pre>"),
        ("robot", _robot_section(robot)),
        ("versions", _table([[k, v] for k, v in _versions(a).items()], ["", ""])),
    ]
    return _write(Path(out), _page(title, sections, figs, replay), force)
