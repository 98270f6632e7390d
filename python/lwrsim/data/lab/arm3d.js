// The arm's visual model drawn on a 2-D canvas: the shapes of lwrsim.viz.shapes
// (cylinders, capsules, spheres in the frames of the links) tessellated once,
// placed by each frame's world transform, shaded, sorted back to front and
// filled (painter's algorithm). No WebGL, no library: it draws in any browser,
// headless ones included. Drag to turn the view, wheel to zoom; drag the target's ring
// (or arrow keys, page up and down) to move it.
"use strict";

class Arm3D {
  // canvas: a <canvas>; model: {shapes, floor_z, centre, size} (lwrsim.viz.shapes.arm_shapes).
  constructor(canvas, model) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.model = model;
    this.az = 0.9;          // view azimuth (rad), around the world z axis
    this.el = 0.35;         // elevation (rad)
    this.zoom = 1.0;
    this.polys = [];        // per shape: polygons {body, v: [[x,y,z]...], n: [x,y,z], rgb}
    for (const s of model.shapes) this.polys.push(...Arm3D.tessellate(s));
    this.last = null;
    // A draggable target (the IGM's): {p: [x, y, z], ok}; onTarget(p) is called as it is dragged.
    this.target = null;
    this.onTarget = null;
    this.view = null;       // the last drawing's camera and scale (for picking and dragging the target)
    let drag = null, moving = false;
    canvas.addEventListener("pointerdown", (e) => {
      drag = [e.clientX, e.clientY];
      const s = this.targetOnCanvas(), r = canvas.getBoundingClientRect();
      moving = !!(s && this.onTarget && Math.hypot(e.clientX - r.left - s[0], e.clientY - r.top - s[1]) <= 14);
      canvas.setPointerCapture(e.pointerId);
    });
    canvas.addEventListener("pointerup", () => { drag = null; moving = false; });
    canvas.addEventListener("pointermove", (e) => {
      if (!drag) return;
      const dx = e.clientX - drag[0], dy = e.clientY - drag[1];
      drag = [e.clientX, e.clientY];
      if (moving) {
        // The target moves in the plane facing the camera, as far as the pointer moved at its depth.
        const v = this.view, k = v.depth(this.target.p) / v.focal;
        this.onTarget(this.target.p.map((x, i) => x + k * (dx * v.cam.right[i] - dy * v.cam.up[i])));
        return;
      }
      this.az -= dx * 0.01;
      this.el = Math.max(-1.4, Math.min(1.4, this.el + dy * 0.01));
      if (this.last) this.draw(...this.last);
    });
    // Arrow keys move the target 5 mm (shift: 1 mm) in x and y, page up and down in z.
    canvas.tabIndex = 0;
    canvas.addEventListener("keydown", (e) => {
      const d = { ArrowRight: [1, 0, 0], ArrowLeft: [-1, 0, 0], ArrowUp: [0, 1, 0], ArrowDown: [0, -1, 0],
        PageUp: [0, 0, 1], PageDown: [0, 0, -1] }[e.key];
      if (!d || !this.target || !this.onTarget) return;
      e.preventDefault();
      const h = e.shiftKey ? 0.001 : 0.005;
      this.onTarget(this.target.p.map((x, i) => x + h * d[i]));
    });
    canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      this.zoom = Math.max(0.3, Math.min(5, this.zoom * Math.exp(-e.deltaY * 0.001)));
      if (this.last) this.draw(...this.last);
    }, { passive: false });
  }

  // Unit vectors u, v normal to the axis w.
  static basis(w) {
    const a = Math.abs(w[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0];
    let u = Arm3D.cross(w, a);
    const nu = Math.hypot(...u);
    u = u.map((x) => x / nu);
    return [u, Arm3D.cross(w, u)];
  }

  static cross(a, b) {
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  }

  // A shape as flat polygons in its body frame, each with an outward normal.
  static tessellate(s) {
    const S = 16, out = [], rgb = s.rgb, body = s.body, r = s.r;
    const a = s.a, b = s.b;
    const d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    const len = Math.hypot(...d);
    const w = len > 1e-12 ? d.map((x) => x / len) : [0, 0, 1];
    const [u, v] = Arm3D.basis(w);
    const at = (c, ca, sa, rr, h) => [0, 1, 2].map((i) => c[i] + rr * (ca * u[i] + sa * v[i]) + h * w[i]);
    const dir = (ca, sa, h) => [0, 1, 2].map((i) => ca * u[i] + sa * v[i] + h * w[i]);
    const ring = (k) => [Math.cos((2 * Math.PI * k) / S), Math.sin((2 * Math.PI * k) / S)];
    if (s.kind === "cylinder" || s.kind === "capsule") {
      for (let k = 0; k < S; k++) {
        const [c0, s0] = ring(k), [c1, s1] = ring(k + 1), [cm, sm] = ring(k + 0.5);
        out.push({ body, rgb, n: dir(cm, sm, 0), v: [at(a, c0, s0, r, 0), at(a, c1, s1, r, 0), at(b, c1, s1, r, 0), at(b, c0, s0, r, 0)] });
      }
    }
    if (s.kind === "cylinder") {
      const cap = (c, sign) => {
        const vs = [];
        for (let k = 0; k < S; k++) { const [ck, sk] = ring(k); vs.push(at(c, ck, sk, r, 0)); }
        out.push({ body, rgb, n: w.map((x) => sign * x), v: vs });
      };
      cap(a, -1);
      cap(b, 1);
    } else {
      // Hemispheres at both ends of a capsule, or a whole sphere (a = b).
      const L = 4;
      for (const [c, sign] of [[a, -1], [b, 1]]) {
        for (let i = 0; i < L; i++) {
          const p0 = (Math.PI / 2) * (i / L), p1 = (Math.PI / 2) * ((i + 1) / L), pm = (p0 + p1) / 2;
          for (let k = 0; k < S; k++) {
            const [c0, s0] = ring(k), [c1, s1] = ring(k + 1), [cm, sm] = ring(k + 0.5);
            const pt = (ck, sk, p) => at(c, ck, sk, r * Math.cos(p), sign * r * Math.sin(p));
            out.push({ body, rgb, n: dir(cm * Math.cos(pm), sm * Math.cos(pm), sign * Math.sin(pm)),
              v: [pt(c0, s0, p0), pt(c1, s1, p0), pt(c1, s1, p1), pt(c0, s0, p1)] });
          }
        }
      }
    }
    return out;
  }

  // The camera: eye position and its right, up and forward axes (world).
  camera() {
    const m = this.model, dist = 3.2 * m.size / this.zoom;
    const f = [-Math.cos(this.el) * Math.cos(this.az), -Math.cos(this.el) * Math.sin(this.az), -Math.sin(this.el)];
    const eye = [0, 1, 2].map((i) => m.centre[i] - dist * f[i]);
    let right = Arm3D.cross(f, [0, 0, 1]);
    const nr = Math.hypot(...right);
    right = right.map((x) => x / nr);
    const up = Arm3D.cross(right, f);
    return { eye, f, right, up, dist };
  }

  // layers: [{frames: n × 12 numbers (rotation row-major, origin) of frames 1..n,
  // rgb: null (the model's colours) or a tint, alpha, arm_only: the pedestal left out}]; paths: [{points: [[x,y,z]...], color, dash}].
  draw(layers, paths = []) {
    this.last = [layers, paths];
    const cv = this.canvas, ctx = this.ctx, W = cv.width, H = cv.height;
    const cam = this.camera(), focal = 0.9 * Math.min(W, H) * cam.dist / (1.6 * this.model.size);
    const light = [0, 1, 2].map((i) => -0.45 * cam.f[i] + 0.55 * cam.up[i] - 0.35 * cam.right[i]);
    const nl = Math.hypot(...light);
    for (let i = 0; i < 3; i++) light[i] /= nl;
    const project = (p) => {
      const d = [p[0] - cam.eye[0], p[1] - cam.eye[1], p[2] - cam.eye[2]];
      const z = d[0] * cam.f[0] + d[1] * cam.f[1] + d[2] * cam.f[2];
      const x = d[0] * cam.right[0] + d[1] * cam.right[1] + d[2] * cam.right[2];
      const y = d[0] * cam.up[0] + d[1] * cam.up[1] + d[2] * cam.up[2];
      const s = focal / Math.max(z, 1e-3);
      return [W / 2 + x * s, H / 2 - y * s, z];
    };
    this.view = { cam, focal, project, depth: (p) => [0, 1, 2].reduce((a, i) => a + (p[i] - cam.eye[i]) * cam.f[i], 0) };
    ctx.fillStyle = "#eef1f5";
    ctx.fillRect(0, 0, W, H);
    // The floor: a grid under the base.
    const m = this.model, g = 1.5 * m.size, step = g / 6;
    ctx.strokeStyle = "#c9ced6";
    ctx.lineWidth = 1;
    for (let i = -6; i <= 6; i++) {
      for (const [p, q] of [[[m.centre[0] + i * step, m.centre[1] - g, m.floor_z], [m.centre[0] + i * step, m.centre[1] + g, m.floor_z]],
        [[m.centre[0] - g, m.centre[1] + i * step, m.floor_z], [m.centre[0] + g, m.centre[1] + i * step, m.floor_z]]]) {
        const a = project(p), b = project(q);
        ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke();
      }
    }
    for (const path of paths) {
      ctx.strokeStyle = path.color;
      ctx.lineWidth = path.width || 2;
      ctx.setLineDash(path.dash ? [6, 4] : []);
      ctx.beginPath();
      path.points.forEach((p, i) => { const s = project(p); if (i) ctx.lineTo(s[0], s[1]); else ctx.moveTo(s[0], s[1]); });
      ctx.stroke();
    }
    ctx.setLineDash([]);
    // Layer by layer, each sorted back to front: a ghost given first stays behind the solid arm drawn after it.
    for (const layer of layers) {
      const faces = [], fr = layer.frames;
      for (const poly of this.polys) {
        if (poly.body < 0 && layer.arm_only) continue; // the pedestal drawn once
        let R = null, o = null;
        if (poly.body >= 0) {
          const k = 12 * poly.body;
          R = fr.subarray ? fr.subarray(k, k + 9) : fr.slice(k, k + 9);
          o = [fr[k + 9], fr[k + 10], fr[k + 11]];
        }
        const place = (p) => R ? [R[0] * p[0] + R[1] * p[1] + R[2] * p[2] + o[0], R[3] * p[0] + R[4] * p[1] + R[5] * p[2] + o[1],
          R[6] * p[0] + R[7] * p[1] + R[8] * p[2] + o[2]] : p;
        const nw = R ? [R[0] * poly.n[0] + R[1] * poly.n[1] + R[2] * poly.n[2], R[3] * poly.n[0] + R[4] * poly.n[1] + R[5] * poly.n[2],
          R[6] * poly.n[0] + R[7] * poly.n[1] + R[8] * poly.n[2]] : poly.n;
        const vw = poly.v.map(place);
        const c = vw[0];
        const toEye = [cam.eye[0] - c[0], cam.eye[1] - c[1], cam.eye[2] - c[2]];
        if (nw[0] * toEye[0] + nw[1] * toEye[1] + nw[2] * toEye[2] <= 0) continue; // faces away
        const pv = vw.map(project);
        const depth = pv.reduce((acc, p) => acc + p[2], 0) / pv.length;
        const lam = Math.max(0, nw[0] * light[0] + nw[1] * light[1] + nw[2] * light[2]);
        const base = layer.rgb || poly.rgb, shade = 0.42 + 0.58 * lam;
        const col = base.map((x) => Math.round(255 * Math.min(1, x * shade)));
        faces.push([depth, pv, `rgba(${col[0]},${col[1]},${col[2]},${layer.alpha})`]);
      }
      faces.sort((p, q) => q[0] - p[0]);
      for (const [, pv, style] of faces) {
        ctx.fillStyle = style;
        ctx.beginPath();
        ctx.moveTo(pv[0][0], pv[0][1]);
        for (let i = 1; i < pv.length; i++) ctx.lineTo(pv[i][0], pv[i][1]);
        ctx.closePath();
        ctx.fill();
      }
    }
    if (this.target) {
      // The target: a ring with its x, y, z directions (red, green, blue), drawn over the arm.
      const t = this.target.p, c = project(t), L = 0.06 * m.size;
      ctx.lineWidth = 2;
      [[1, 0, 0], [0, 1, 0], [0, 0, 1]].forEach((d, i) => {
        const e = project(t.map((x, k) => x + L * d[k]));
        ctx.strokeStyle = ["#d62728", "#2ca02c", "#1f77b4"][i];
        ctx.beginPath(); ctx.moveTo(c[0], c[1]); ctx.lineTo(e[0], e[1]); ctx.stroke();
      });
      ctx.strokeStyle = this.target.ok ? "#111" : "#d00";
      ctx.beginPath(); ctx.arc(c[0], c[1], 9, 0, 2 * Math.PI); ctx.stroke();
    }
  }

  // Where the target is drawn, in canvas pixels (null: no target or not drawn yet).
  targetOnCanvas() {
    if (!this.target || !this.view) return null;
    const p = this.view.project(this.target.p), cv = this.canvas, r = cv.getBoundingClientRect();
    return [p[0] * r.width / cv.width, p[1] * r.height / cv.height];
  }
}
