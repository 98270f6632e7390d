// The lab page: the core compiled to WebAssembly (crates/lwrsim-wasm, C-ABI
// functions over linear memory) driven from plain JS. LAB_DATA (written by
// lwrsim.viz.lab) holds the robot, the scenario as resolved, the visual model
// and the .wasm in base64. window.lab is the page's API (the tests and the
// benchmark call it; the controls call it too).
"use strict";

const D2R = Math.PI / 180; // degrees → rad as Python's math.radians: x * (pi / 180)

function b64bytes(s) {
  const bin = atob(s), out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}

class Core {
  constructor(instance) {
    this.x = instance.exports;
    this.utf8 = new TextDecoder();
  }

  // Calls export `name` with numbers (and text); {status, out (Float64Array copy), message}.
  call(name, input = [], text = null, ...args) {
    const x = this.x;
    const ptr = x.lab_input(input.length);
    new Float64Array(x.memory.buffer, ptr, input.length).set(input);
    if (text !== null) {
      const bytes = new TextEncoder().encode(text);
      const tp = x.lab_text_input(bytes.length);
      new Uint8Array(x.memory.buffer, tp, bytes.length).set(bytes);
    }
    const status = x[name](...args);
    const out = new Float64Array(x.memory.buffer, x.lab_output_ptr(), x.lab_output_len()).slice();
    const message = this.utf8.decode(new Uint8Array(x.memory.buffer, x.lab_message_ptr(), x.lab_message_len()));
    return { status, out, message };
  }

  // Column k of the last run's log (lab_log_ptr): one copy out of the module's memory.
  logColumn(k) {
    const x = this.x;
    return new Float64Array(x.memory.buffer, x.lab_log_ptr(k), x.lab_log_len(k)).slice();
  }
}

// "1, 2, 3" or "2" → n numbers (one value: every joint); an Error naming the field otherwise.
function perJoint(text, n, field, scale = 1) {
  const parts = text.split(/[\s,;]+/).filter((s) => s.length);
  const v = parts.map(Number);
  if (!v.length || v.some((x) => !Number.isFinite(x))) throw new Error(`${field}: expected numbers, got "${text}"`);
  if (v.length !== 1 && v.length !== n) throw new Error(`${field}: expected 1 or ${n} values (one per joint), got ${v.length}`);
  return (v.length === 1 ? new Array(n).fill(v[0]) : v).map((x) => x * scale);
}

function oneNumber(text, field) {
  const v = Number(text.trim());
  if (!text.trim().length || !Number.isFinite(v)) throw new Error(`${field}: expected a number, got "${text}"`);
  return v;
}

// A list shown as one value when all are equal (in its own unit: as JS writes it, which reads back
// exactly; converted: to 12 digits, the field keeping the exact numbers while its text is unchanged).
function listText(v, scale = 1) {
  const s = v.map((x) => (scale === 1 ? x : +(x / scale).toPrecision(12)));
  return s.every((x) => x === s[0]) ? String(s[0]) : s.join(", ");
}

const fmt = (x, d = 6) => (Number.isFinite(x) ? x.toFixed(d) : String(x));

class Lab {
  constructor(core, data) {
    this.core = core;
    this.data = data;
    const r = data.robot;
    this.n = r.n;
    const st = core.call("lab_robot", Array.from(new Float64Array(b64bytes(r.description).buffer)), [r.name, ...r.joint_names].join("\n"));
    if (st.status !== 0) throw new Error(`the robot: ${st.message}`);
    this.q = r.q_start.slice();
    this.fields = {};   // input id → [text shown, exact values]: untouched fields keep their exact numbers
    this.lastRun = null;
    this.timings = {};
  }

  // --- teach ---------------------------------------------------------------------------
  pose(q) {
    const r = this.core.call("lab_pose", q);
    if (r.status !== 0) throw new Error(r.message);
    return { x: Array.from(r.out.slice(0, 6)), sigma_min: r.out[6] };
  }

  frames(q) {
    const r = this.core.call("lab_frames", q);
    if (r.status !== 0) throw new Error(r.message);
    return r.out;
  }

  // The tool point of each frame set (frames of rows of q).
  toolPoints(fr, rows) {
    const n = this.n, tp = this.data.robot.tool_p, out = [];
    for (let k = 0; k < rows; k++) {
      const o = 12 * (k * n + n - 1), R = fr.subarray(o, o + 9);
      out.push([0, 1, 2].map((i) => fr[o + 9 + i] + R[3 * i] * tp[0] + R[3 * i + 1] * tp[1] + R[3 * i + 2] * tp[2]));
    }
    return out;
  }

  igm(target, seed) {
    const r = this.core.call("lab_igm", [...target, ...seed]);
    if (r.status !== 0) return { refused: r.message };
    const n = this.n, o = r.out;
    return { q: Array.from(o.slice(0, n)), iterations: o[n], residual_p: o[n + 1], residual_o: o[n + 2], sigma_min: o[n + 3], restarts: o[n + 4] };
  }

  // --- re-run ----------------------------------------------------------------------------
  // settings: {ts, duration (null: reference + settle), settle, delay_samples, points (rows), kv, ka, dwell,
  // model_scale, controller: {type, omega, zeta | kp, kv | kp, ki, kd, fc, i_max, gravity_compensation, friction},
  // plant: {integrator, substeps, friction_epsilon}}. Returns {status, message, duration, log, summary}.
  run(s) {
    const n = this.n, c = s.controller, x = [];
    x.push(s.ts, s.duration === null ? NaN : s.duration, s.settle, s.delay_samples, s.points.length);
    for (const p of s.points) x.push(...p);
    x.push(...s.kv, ...s.ka, s.dwell, s.model_scale);
    if (c.type === "pid") {
      x.push(0, ...c.kp, ...c.ki, ...c.kd, c.fc, c.i_max ? 1 : 0, ...(c.i_max || new Array(n).fill(0)), c.gravity_compensation ? 1 : 0);
    } else if (c.omega) {
      x.push(1, ...c.omega, ...c.zeta);
    } else {
      x.push(2, ...c.kp, ...c.kv);
    }
    x.push(s.plant.substeps, s.plant.friction_epsilon);
    const t0 = performance.now();
    const r = this.core.call("lab_run", x, `${c.friction || "none"}\n${s.plant.integrator}`);
    const ms = performance.now() - t0;
    const out = { status: r.status, message: r.message, duration: r.out[0], ms, settings: s };
    if (r.status !== 1) {
      // The columns the page shows (the plots, the replay), each copied once out of the module.
      const col = (k) => this.core.logColumn(k);
      out.log = { t: col(0), q_d: col(1), q: col(4), qd: col(5), tau_cmd: col(8), e: col(11) };
      out.rows = out.log.t.length;
      if (out.rows) {
        const sm = this.core.call("lab_summary").out, names = ["max_position_error", "rms_position_error", "max_velocity_error",
          "rms_velocity_error", "max_torque", "clipped_samples"];
        out.summary = { samples: sm[0] };
        names.forEach((name, i) => { out.summary[name] = Array.from(sm.slice(1 + i * n, 1 + (i + 1) * n)); });
      }
    }
    out.log_ms = performance.now() - t0 - ms;
    this.timings.run_ms = ms;
    return out;
  }
}

// --- the page ---------------------------------------------------------------------------
function byId(id) { return document.getElementById(id); }

function setupTeach(lab) {
  const r = lab.data.robot, n = lab.n, view = new Arm3D(byId("teach3d"), lab.data.shapes);
  const sliders = byId("sliders");
  const show = () => {
    const t0 = performance.now();
    const p = lab.pose(lab.q);
    lab.timings.pose_ms = performance.now() - t0;
    const pe = byId("pose");
    pe.dataset.pose = JSON.stringify(p.x);
    pe.dataset.sigma = JSON.stringify(p.sigma_min);
    pe.textContent = `p = [${p.x.slice(0, 3).map((v) => fmt(v, 4)).join(", ")}] m   Bryant angles = [${p.x.slice(3).map((v) => fmt(v / D2R, 2)).join(", ")}] deg`;
    byId("sigma").textContent = `σ_min(J) = ${p.sigma_min.toPrecision(4)}`;
    view.draw([{ frames: lab.frames(lab.q), rgb: null, alpha: 1 }]);
    for (let j = 0; j < n; j++) byId(`qv${j}`).textContent = `${(lab.q[j] / (r.revolute[j] ? D2R : 1)).toFixed(2)}`;
  };
  for (let j = 0; j < n; j++) {
    const row = document.createElement("div");
    row.className = "slider";
    const unit = r.revolute[j] ? "deg" : "m", k = r.revolute[j] ? D2R : 1;
    row.innerHTML = `<label for="q${j}">${r.joint_names[j]}</label><input type="range" id="q${j}" min="${r.q_min[j] / k}" max="${r.q_max[j] / k}" step="0.01" value="${lab.q[j] / k}"><span id="qv${j}"></span> ${unit}`;
    sliders.appendChild(row);
    row.querySelector("input").addEventListener("input", (e) => {
      lab.q[j] = Number(e.target.value) * k;
      lab.targetAtTool();
      show();
    });
  }
  lab.setJoints = (q) => {
    lab.q = q.slice();
    for (let j = 0; j < n; j++) byId(`q${j}`).value = String(q[j] / (r.revolute[j] ? D2R : 1));
    show();
  };
  // The IGM target: typed in, or dragged in the 3-D view (its ring) or moved by the arrow keys there. Each
  // solve starts from the joints shown (the sliders: after a drag step, the previous step's solution), so
  // the arm follows a moving target continuously.
  const out = byId("igm-out");
  const showTarget = (x) => {
    ["x", "y", "z"].forEach((a, i) => { byId(`igm-${a}`).value = fmt(x[i], 4); });
    [1, 2, 3].forEach((i) => { byId(`igm-t${i}`).value = fmt(x[2 + i] / D2R, 2); });
  };
  lab.solveTarget = (target) => {
    lab.target = target.slice();
    const seed = lab.q.slice(), res = lab.igm(target, seed);
    out.dataset.seed = JSON.stringify(seed);
    out.dataset.target = JSON.stringify(target);
    view.target = { p: target.slice(0, 3), ok: !res.refused };
    lab.targetLog.push(res.refused ? { target, seed, refused: res.refused } : { target, seed, q: res.q });
    if (lab.targetLog.length > 1000) lab.targetLog.shift();
    if (res.refused) {
      out.className = "refused";
      out.textContent = res.refused;
      delete out.dataset.q;
      show();
      return res;
    }
    out.className = "solved";
    out.dataset.q = JSON.stringify(res.q);
    out.textContent = `q = [${res.q.map((v, j) => fmt(v / (r.revolute[j] ? D2R : 1), 3)).join(", ")}] (deg; ${res.iterations} iterations, ` +
      `residual ${res.residual_p.toExponential(1)} m, ${res.residual_o.toExponential(1)} rad)`;
    lab.setJoints(res.q);
    return res;
  };
  // A slider moved: the target goes with the tool (a drag then starts from where the tool is).
  lab.targetAtTool = () => {
    lab.target = lab.pose(lab.q).x;
    view.target = { p: lab.target.slice(0, 3), ok: true };
    showTarget(lab.target);
  };
  lab.targetLog = [];
  lab.teachView = view;
  lab.targetAtTool();
  view.onTarget = (p) => {
    const target = [...p, ...lab.target.slice(3)];
    showTarget(target);
    lab.solveTarget(target);
  };
  byId("igm-solve").addEventListener("click", () => {
    let target;
    try {
      target = [...["x", "y", "z"].map((a) => oneNumber(byId(`igm-${a}`).value, a)),
        ...[1, 2, 3].map((i) => oneNumber(byId(`igm-t${i}`).value, `θ${i}`) * D2R)];
    } catch (e) {
      out.className = "refused";
      out.textContent = e.message;
      return;
    }
    lab.solveTarget(target);
  });
  show();
}

function field(lab, id, text, values) {
  byId(id).value = text;
  lab.fields[id] = [text, values];
}

// The field's numbers: the exact ones it was filled with while its text is unchanged.
function valuesOf(lab, id, parse) {
  const el = byId(id), f = lab.fields[id];
  return f && el.value === f[0] ? f[1] : parse(el.value);
}

function setupRerun(lab) {
  const sc = lab.data.scenario, n = lab.n, c = sc.controller;
  byId("ctl-type").value = c.type === "pid" ? "pid" : c.omega ? "ct-omega" : "ct-gains";
  const listField = (id, v, scale = 1) => v && field(lab, id, listText(v, scale), v);
  listField("ctl-omega", c.omega || new Array(n).fill(62.83));
  listField("ctl-zeta", c.zeta || new Array(n).fill(1));
  listField("ctl-kp", c.kp || new Array(n).fill(1));
  listField("ctl-kvg", c.type === "computed_torque" ? c.kv || new Array(n).fill(1) : new Array(n).fill(1));
  listField("ctl-ki", c.ki || new Array(n).fill(0));
  listField("ctl-kd", c.kd || new Array(n).fill(0));
  listField("ctl-imax", c.i_max || null);
  field(lab, "ctl-fc", String(c.fc || 50), c.fc || 50);
  byId("ctl-gravity").checked = !!c.gravity_compensation;
  byId("ctl-friction").value = c.friction || "desired";
  field(lab, "delay", String(sc.delay_samples), sc.delay_samples);
  const pointsText = sc.points.map((p) => p.map((x, j) => +(x / (lab.data.robot.revolute[j] ? D2R : 1)).toFixed(9)).join(", ")).join("\n");
  field(lab, "points", pointsText, sc.points);
  listField("ref-kv", sc.kv, D2R);
  listField("ref-ka", sc.ka, D2R);
  field(lab, "dwell", String(sc.dwell), sc.dwell);
  field(lab, "settle", String(sc.settle), sc.settle);
  field(lab, "model-scale", String(sc.model_scale), sc.model_scale);
  const showKind = () => {
    const k = byId("ctl-type").value;
    document.querySelectorAll("[data-kind]").forEach((el) => { el.style.display = el.dataset.kind.split(" ").includes(k) ? "" : "none"; });
  };
  byId("ctl-type").addEventListener("change", showKind);
  showKind();
  const replay = new Replay(lab);
  byId("rerun").addEventListener("click", () => rerun(lab, replay));
  byId("toml-btn").addEventListener("click", () => {
    try {
      byId("toml-out").textContent = scenarioToml(lab, settingsOnScreen(lab));
    } catch (e) {
      byId("toml-out").textContent = e.message;
    }
  });
  lab.replay = replay;
}

// What the controls say, as the settings of Lab.run (an Error naming the field when one is bad).
function settingsOnScreen(lab) {
  const n = lab.n, sc = lab.data.scenario, kind = byId("ctl-type").value, rev = lab.data.robot.revolute;
  const list = (id, name, scale = 1) => valuesOf(lab, id, (t) => perJoint(t, n, name, scale));
  const num = (id, name) => valuesOf(lab, id, (t) => oneNumber(t, name));
  const points = valuesOf(lab, "points", (t) => t.split("\n").filter((l) => l.trim()).map((l, i) => {
    const v = l.split(/[\s,;]+/).filter((s) => s.length).map(Number);
    if (v.length !== n || v.some((x) => !Number.isFinite(x))) throw new Error(`reference.points: point ${i + 1} must have ${n} numbers (deg), got "${l}"`);
    return v.map((x, j) => x * (rev[j] ? D2R : 1));
  }));
  const controller = { type: kind === "pid" ? "pid" : "computed_torque" };
  if (kind === "ct-omega") Object.assign(controller, { omega: list("ctl-omega", "controller.omega"), zeta: list("ctl-zeta", "controller.zeta") });
  if (kind === "ct-gains") Object.assign(controller, { kp: list("ctl-kp", "controller.kp"), kv: list("ctl-kvg", "controller.kv") });
  if (kind !== "pid") controller.friction = byId("ctl-friction").value;
  if (kind === "pid") {
    Object.assign(controller, { kp: list("ctl-kp", "controller.kp"), ki: list("ctl-ki", "controller.ki"), kd: list("ctl-kd", "controller.kd"),
      fc: num("ctl-fc", "controller.fc"), gravity_compensation: byId("ctl-gravity").checked });
    if (byId("ctl-imax").value.trim()) controller.i_max = list("ctl-imax", "controller.i_max");
  }
  const delay = num("delay", "timing.delay_samples");
  if (!(Number.isInteger(delay) && delay >= 0)) throw new Error(`timing.delay_samples: expected a whole number >= 0, got ${delay}`);
  return {
    ts: sc.ts, duration: sc.duration, settle: num("settle", "timing.settle"), delay_samples: delay, points,
    kv: list("ref-kv", "reference.qd_max (deg/s)", D2R), ka: list("ref-ka", "reference.qdd_max (deg/s²)", D2R), dwell: num("dwell", "reference.dwell"),
    model_scale: num("model-scale", "model_error.scale"), controller, plant: sc.plant,
  };
}

function tomlList(v) { return `[${v.map((x) => (Number.isInteger(x) ? x.toFixed(1) : String(x))).join(", ")}]`; }
function tomlNum(x) { return Number.isInteger(x) ? x.toFixed(1) : String(x); }

// The scenario of what is on screen: `lwrsim run` reproduces the page's run (numbers written exactly, in rad).
function scenarioToml(lab, s) {
  const sc = lab.data.scenario, c = s.controller, lines = [];
  lines.push(`# Written by the lwrsim lab page from scenario "${sc.name}": lwrsim run this-file.toml`);
  lines.push(`name = ${JSON.stringify(sc.name + "_lab")}`, "");
  lines.push("[robot]", `name = ${JSON.stringify(sc.robot_name)}`, "");
  lines.push("[plant]", 'type = "analytic"', `integrator = ${JSON.stringify(s.plant.integrator)}`, `substeps = ${s.plant.substeps}`,
    `friction_epsilon = ${tomlNum(s.plant.friction_epsilon)}`, "");
  lines.push("[timing]", `ts = ${tomlNum(s.ts)}`, `settle = ${tomlNum(s.settle)}`, `delay_samples = ${s.delay_samples}`);
  if (s.duration !== null) lines.push(`duration = ${tomlNum(s.duration)}`);
  lines.push("", "[reference]", 'type = "joint"', `points = [${s.points.map(tomlList).join(", ")}]`, `qd_max = ${tomlList(s.kv)}`,
    `qdd_max = ${tomlList(s.ka)}`, `dwell = ${tomlNum(s.dwell)}`, "");
  lines.push("[controller]", `type = ${JSON.stringify(c.type)}`);
  for (const k of ["omega", "zeta", "kp", "kv", "ki", "kd", "i_max"]) if (c[k]) lines.push(`${k} = ${tomlList(c[k])}`);
  if (c.type === "pid") lines.push(`fc = ${tomlNum(c.fc)}`, `gravity_compensation = ${c.gravity_compensation}`);
  else lines.push(`friction = ${JSON.stringify(c.friction)}`);
  lines.push("", "[model_error]", `scale = ${tomlNum(s.model_scale)}`, "");
  return lines.join("\n");
}

function rerun(lab, replay) {
  const started = performance.now(), status = byId("run-status");
  let s;
  try {
    s = settingsOnScreen(lab);
  } catch (e) {
    status.className = "refused";
    status.textContent = e.message;
    return null;
  }
  const res = lab.run(s);
  lab.lastRun = res;
  if (res.status === 1) {
    status.className = "refused";
    status.textContent = res.message;
    return res;
  }
  status.className = res.status === 2 ? "refused" : "solved";
  status.textContent = (res.status === 2 ? `the run stopped ${res.message}. ` : "") +
    `${res.rows} samples (${(res.rows ? res.log.t[res.rows - 1] : 0).toFixed(3)} s simulated) re-simulated in ${res.ms.toFixed(1)} ms in this page`;
  if (res.rows) {
    // Where a re-run's time goes (ms): the run in the module, the log copied out, the table, the plots, the replay.
    const ph = { run: res.ms, log: res.log_ms };
    let t0 = performance.now();
    summaryTable(lab, res);
    ph.table = performance.now() - t0;
    t0 = performance.now();
    plots(lab, res);
    ph.plots = performance.now() - t0;
    t0 = performance.now();
    replay.load(res);
    ph.replay = performance.now() - t0;
    ph.total = performance.now() - started;
    res.phases = ph;
  }
  return res;
}

function summaryTable(lab, res) {
  const r = lab.data.robot, s = res.summary, rows = [];
  for (let j = 0; j < lab.n; j++) {
    const es = r.revolute[j] ? 1e3 / D2R : 1e3, eu = r.revolute[j] ? "mdeg" : "mm";
    rows.push(`<tr><td>${r.joint_names[j]}</td><td>${(s.max_position_error[j] * es).toPrecision(4)} ${eu}</td>` +
      `<td>${(s.rms_position_error[j] * es).toPrecision(4)} ${eu}</td><td>${(s.max_velocity_error[j] * es).toPrecision(4)} ${eu}/s</td>` +
      `<td>${s.max_torque[j].toPrecision(4)}</td><td>${r.tau_max[j]}</td><td>${s.clipped_samples[j]}</td></tr>`);
  }
  byId("summary").innerHTML = "<table><thead><tr><th>joint</th><th>max |e|</th><th>rms e</th><th>max |ė|</th><th>max |τ_cmd| (N·m)</th>" +
    `<th>τ_max (N·m)</th><th>clipped samples</th></tr></thead><tbody>${rows.join("")}</tbody></table>`;
}

// One signal decimated for a plot: per bucket of samples its smallest and largest value, in
// time order (the envelope: every peak of the full signal is drawn), as typed arrays.
function envelope(t, a, n, j, s, N, buckets) {
  const per = Math.max(1, Math.ceil(N / buckets)), x = [], y = [];
  for (let b = 0; b < N; b += per) {
    const e = Math.min(N, b + per);
    let lo = b, hi = b;
    for (let k = b + 1; k < e; k++) {
      const v = a[k * n + j];
      if (v < a[lo * n + j]) lo = k;
      if (v > a[hi * n + j]) hi = k;
    }
    for (const k of lo === hi ? [lo] : lo < hi ? [lo, hi] : [hi, lo]) { x.push(t[k]); y.push(a[k * n + j] * s); }
  }
  return { x: Float64Array.from(x), y: Float64Array.from(y) };
}

// The three plots: each signal's envelope over ~600 buckets (at most 1200 points a trace, typed
// arrays), updated in place by Plotly.react. A plot out of view is drawn when it scrolls into
// view (an IntersectionObserver), so a re-run draws only what is on screen.
function plots(lab, res) {
  const r = lab.data.robot, n = lab.n, L = res.log, N = res.rows, B = 600;
  const colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"];
  const deg = (j) => (r.revolute[j] ? 1 / D2R : 1);
  const lay = (title, y) => ({ title: { text: title }, height: 330, margin: { l: 60, r: 10, t: 40, b: 40 }, xaxis: { title: { text: "time (s)" } },
    yaxis: { title: { text: y } } });
  const traces = {
    "plot-q": () => {
      const q = [];
      for (let j = 0; j < n; j++) {
        const c = colors[j % colors.length];
        q.push({ ...envelope(L.t, L.q_d, n, j, deg(j), N, B), name: `${r.joint_names[j]} reference`, line: { color: c, dash: "dash", width: 1 }, legendgroup: j });
        q.push({ ...envelope(L.t, L.q, n, j, deg(j), N, B), name: `${r.joint_names[j]} measured`, line: { color: c, width: 1.5 }, legendgroup: j });
      }
      return [q, lay("joint positions: reference (dashed) and measured", "q (deg)")];
    },
    "plot-e": () => [Array.from({ length: n }, (_, j) => ({ ...envelope(L.t, L.e, n, j, 1e3 * deg(j), N, B), name: r.joint_names[j],
      line: { color: colors[j % colors.length], width: 1.2 } })), lay("position error q_d − q", "e (mdeg)")],
    "plot-tau": () => [Array.from({ length: n }, (_, j) => ({ ...envelope(L.t, L.tau_cmd, n, j, 1, N, B), name: r.joint_names[j],
      line: { color: colors[j % colors.length], width: 1.2 } })), lay("motor command τ_cmd", "τ (N·m)")],
  };
  if (!lab.plotState) {
    lab.plotState = { pending: {}, visible: {} };
    const st = lab.plotState, io = new IntersectionObserver((entries) => {
      for (const e of entries) {
        st.visible[e.target.id] = e.isIntersecting;
        if (e.isIntersecting && st.pending[e.target.id]) lab.drawPlot(e.target.id);
      }
    });
    Object.keys(traces).forEach((id) => { st.visible[id] = isOnScreen(byId(id)); io.observe(byId(id)); });
    lab.drawPlot = (id) => {
      const make = st.pending[id];
      if (!make) return;
      delete st.pending[id];
      const [data, layout] = make();
      Plotly.react(id, data, layout, { responsive: true, displaylogo: false });
    };
    lab.drawAllPlots = () => Object.keys(st.pending).forEach((id) => lab.drawPlot(id));
  }
  const st = lab.plotState;
  for (const [id, make] of Object.entries(traces)) {
    st.pending[id] = make;
    if (st.visible[id] || isOnScreen(byId(id))) lab.drawPlot(id);
  }
}

function isOnScreen(el) {
  const b = el.getBoundingClientRect();
  return b.bottom > 0 && b.top < window.innerHeight && b.right > 0 && b.left < window.innerWidth;
}

// The re-run's 3-D replay: the measured arm solid, the reference a ghost, both tool paths, a time slider and play.
class Replay {
  constructor(lab) {
    this.lab = lab;
    this.view = new Arm3D(byId("replay3d"), lab.data.shapes);
    this.res = null;
    this.slider = byId("replay-t");
    this.slider.addEventListener("input", () => this.show(Number(this.slider.value)));
    this.playing = false;
    byId("replay-play").addEventListener("click", () => this.toggle());
  }

  load(res) {
    this.res = res;
    const n = this.lab.n, N = res.rows, L = res.log, step = Math.max(1, Math.floor(N / 600));
    const rows = (a) => { const out = []; for (let k = 0; k < N; k += step) for (let j = 0; j < n; j++) out.push(a[k * n + j]); return out; };
    const count = Math.ceil(N / step);
    this.paths = [
      { points: this.lab.toolPoints(this.lab.frames(rows(L.q_d)), count), color: "#5aa6ff", dash: true, width: 2 },
      { points: this.lab.toolPoints(this.lab.frames(rows(L.q)), count), color: "#d62728", width: 2 },
    ];
    this.slider.max = String(N - 1);
    this.slider.value = "0";
    this.show(0);
  }

  show(k) {
    const res = this.res, n = this.lab.n, L = res.log;
    const qd = L.q_d.subarray(k * n, (k + 1) * n), q = L.q.subarray(k * n, (k + 1) * n);
    byId("replay-time").textContent = `t = ${L.t[k].toFixed(3)} s`;
    this.view.draw([
      { frames: this.lab.frames(Array.from(qd)), rgb: [0.35, 0.65, 1.0], alpha: 0.35, arm_only: true },
      { frames: this.lab.frames(Array.from(q)), rgb: null, alpha: 1 },
    ], this.paths);
  }

  toggle() {
    if (!this.res) return;
    this.playing = !this.playing;
    byId("replay-play").textContent = this.playing ? "pause" : "play";
    if (!this.playing) return;
    const L = this.res.log, N = this.res.rows;
    let k = Number(this.slider.value);
    if (k >= N - 1) k = 0;
    const t0 = performance.now() - 1000 * L.t[k];
    const tick = () => {
      if (!this.playing) return;
      const t = (performance.now() - t0) / 1000;
      while (k < N - 1 && L.t[k + 1] <= t) k++;
      this.slider.value = String(k);
      this.show(k);
      if (k >= N - 1) { this.toggle(); return; }
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  }
}

window.lwrsimReady = (async () => {
  const data = JSON.parse(byId("lab-data").textContent);
  const { instance } = await WebAssembly.instantiate(b64bytes(data.wasm), {});
  const lab = new Lab(new Core(instance), data);
  window.lab = lab;
  setupTeach(lab);
  setupRerun(lab);
  lab.rerun = () => rerun(lab, lab.replay);
  lab.settingsOnScreen = () => settingsOnScreen(lab);
  lab.scenarioToml = () => scenarioToml(lab, settingsOnScreen(lab));
  lab.rerun();
  return lab;
})();
