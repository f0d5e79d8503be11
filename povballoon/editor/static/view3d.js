// The 3-D view: the server's deformed mesh drawn on a 2-D canvas (no library, no
// WebGL: it works in any browser, headless ones included), with what the frame has
// around it: the squash's fingers, the floor (and each balloon's shadow straight down
// on it) and the props. Painter's algorithm over the triangles of everything at once
// (so a finger pressing into the skin is drawn in front of or behind it as it is), back
// faces culled, Lambert shading, or a wireframe (the thesis' display). Coordinates are
// POV-Ray's (left-handed, y up); the view orbits the balloons' centre.
"use strict";

const FINGER_SEGMENTS = [16, 10];     // around, pole to pole: a sphere of 320 triangles

// a closed triangle mesh {v: Float64Array xyz, f: Uint32Array abc}, outward by the
// (b - a) x (c - a) winding the balloon meshes have (left-handed: clockwise seen from outside)
function sphereMesh(c, r, [na, nb] = FINGER_SEGMENTS) {
  const v = [], f = [];
  for (let j = 0; j <= nb; j++) {
    const th = (Math.PI * j) / nb;
    for (let i = 0; i < na; i++) {
      const ph = (2 * Math.PI * i) / na;
      v.push(c[0] + r * Math.sin(th) * Math.cos(ph), c[1] + r * Math.cos(th), c[2] + r * Math.sin(th) * Math.sin(ph));
    }
  }
  for (let j = 0; j < nb; j++) {
    for (let i = 0; i < na; i++) {
      const a = j * na + i, b = j * na + ((i + 1) % na), d = a + na, e = b + na;
      if (j > 0) f.push(a, b, e);
      if (j < nb - 1) f.push(a, e, d);
    }
  }
  return { v: Float64Array.from(v), f: Uint32Array.from(f) };
}
function boxMesh(p, q) {
  const lo = [0, 1, 2].map((k) => Math.min(p[k], q[k])), hi = [0, 1, 2].map((k) => Math.max(p[k], q[k]));
  const v = [];
  for (let i = 0; i < 8; i++) v.push(i & 1 ? hi[0] : lo[0], i & 2 ? hi[1] : lo[1], i & 4 ? hi[2] : lo[2]);
  // each face as two triangles wound outward (checked against the sphere's rule in draw)
  const quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
  const f = [];
  for (const [a, b, c, d] of quads) f.push(a, b, c, a, c, d);
  return { v: Float64Array.from(v), f: Uint32Array.from(f), anyWinding: true };
}
function cylinderMesh(base, cap, r, n = 20) {
  const axis = [0, 1, 2].map((k) => cap[k] - base[k]);
  const len = Math.hypot(...axis) || 1;
  const t = axis.map((x) => x / len);
  const ref = Math.abs(t[0]) < 0.9 ? [1, 0, 0] : [0, 0, 1];
  let u = [t[1] * ref[2] - t[2] * ref[1], t[2] * ref[0] - t[0] * ref[2], t[0] * ref[1] - t[1] * ref[0]];
  const ul = Math.hypot(...u); u = u.map((x) => x / ul);
  const w = [t[1] * u[2] - t[2] * u[1], t[2] * u[0] - t[0] * u[2], t[0] * u[1] - t[1] * u[0]];
  const v = [...base, ...cap];
  for (const end of [base, cap])
    for (let i = 0; i < n; i++) {
      const a = (2 * Math.PI * i) / n;
      for (let k = 0; k < 3; k++) v.push(end[k] + r * (Math.cos(a) * u[k] + Math.sin(a) * w[k]));
    }
  const f = [];
  for (let i = 0; i < n; i++) {
    const j = (i + 1) % n, a = 2 + i, b = 2 + j, c = 2 + n + i, d = 2 + n + j;
    f.push(0, b, a, 1, c, d, a, b, d, a, d, c);
  }
  return { v: Float64Array.from(v), f: Uint32Array.from(f), anyWinding: true };
}

class View3D {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.azimuth = -0.5;       // radians about y
    this.elevation = -0.3;     // radians about the view's x; < 0: the eye above the balloons' centre
    this.zoom = 1.0;
    this.wireframe = false;
    this.meshes = [];
    this.floor = null;
    this.center = [0, 0, 0];
    this.radius = 1;
    let drag = null;
    canvas.addEventListener("pointerdown", (e) => {
      drag = { x: e.clientX, y: e.clientY, az: this.azimuth, el: this.elevation };
      canvas.setPointerCapture(e.pointerId);
    });
    canvas.addEventListener("pointermove", (e) => {
      if (!drag) return;
      this.azimuth = drag.az + (e.clientX - drag.x) * 0.01;
      this.elevation = Math.max(-1.5, Math.min(1.5, drag.el + (e.clientY - drag.y) * 0.01));
      this.draw();
    });
    canvas.addEventListener("pointerup", () => { drag = null; });
    canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      this.zoom = Math.max(0.2, Math.min(8, this.zoom * Math.exp(-e.deltaY * 0.001)));
      this.draw();
    }, { passive: false });
  }

  // the server's /api/mesh answer: balloons [{id, color, burst, vertices, faces}], fingers
  // [{centre, radius, color}], scene {floor: {height, color} | null, props: [...]}
  setMesh(answer, keepView) {
    const balloons = answer.balloons || [];
    // a burst balloon's arrays are its shreds: open pieces, seen from both sides
    this.meshes = balloons.filter((b) => b.faces.length).map((b) => ({
      color: b.color, v: Float64Array.from(b.vertices), f: Uint32Array.from(b.faces), twoSided: b.burst, balloon: true,
    }));
    this.burst = balloons.filter((b) => b.burst).map((b) => b.id);
    this.fingers = (answer.fingers || []).length;
    for (const g of answer.fingers || []) this.meshes.push({ ...sphereMesh(g.centre, g.radius), color: g.color, finger: true });
    const scene = answer.scene || {};
    for (const p of scene.props || []) {
      let m = null;
      if (p.sphere) m = sphereMesh(p.sphere.center, p.sphere.radius, [24, 14]);
      else if (p.box) m = boxMesh(p.box.corner1, p.box.corner2);
      else if (p.cylinder) m = cylinderMesh(p.cylinder.base, p.cylinder.cap, p.cylinder.radius);
      if (m) this.meshes.push({ ...m, color: p.color, prop: true, twoSided: !!m.anyWinding });
    }
    this.floor = scene.floor || null;
    if (this.target && this.target.mode === "beside") this.meshes.push(this.target.mesh);
    if (!keepView) this.framed = false;
    this.frameAll();
    this.draw();
  }

  // the design target (the server's /api/target answer) drawn with the balloons: "beside"
  // (moved by its `beside` offset, solid, in the painter's sort), "over" (in place, a wire
  // over everything), or null (none)
  setTarget(answer, mode) {
    this.meshes = this.meshes.filter((m) => !m.target);
    this.target = null;
    if (answer && mode) {
      const v = Float64Array.from(answer.vertices);
      if (mode === "beside") for (let i = 0; i < v.length; i++) v[i] += answer.beside[i % 3];
      this.target = { mode, mesh: { v, f: Uint32Array.from(answer.faces), color: answer.color, target: true, twoSided: true } };
      if (mode === "beside") this.meshes.push(this.target.mesh);
    }
    this.frameAll();
    this.draw();
  }

  // turn the view to look along direction f (the storyboard camera's, so that what stands
  // beside the balloon in its picture stands beside it here)
  lookAlong(f) {
    this.azimuth = Math.atan2(-f[0], f[2]);
    this.elevation = Math.max(-1.5, Math.min(1.5, Math.atan2(f[1], Math.hypot(f[0], f[2]))));
    this.draw();
  }

  frameAll() {
    let lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (const m of this.meshes) {
      if (!m.balloon && !m.finger && !m.target) continue;   // the view is framed on the balloons
      for (let i = 0; i < m.v.length; i += 3) {
        for (let k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], m.v[i + k]); hi[k] = Math.max(hi[k], m.v[i + k]); }
      }
    }
    if (!Number.isFinite(lo[0])) return;
    this.box = { lo, hi };
    const center = lo.map((l, k) => (l + hi[k]) / 2);
    const radius = Math.max(1e-6, Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2);
    // the view only widens (a balloon blown up is seen growing, not rescaled to fit)
    if (!this.framed || radius > this.radius) { this.center = center; this.radius = radius; }
    this.framed = true;
  }

  // world -> view: returns [x, y, z] with the eye at (0, 0, -dist) looking down +z
  _viewOf(x, y, z) {
    const c = this.center;
    x -= c[0]; y -= c[1]; z -= c[2];
    const x1 = this._ca * x + this._sa * z, z1 = -this._sa * x + this._ca * z;   // about y
    return [x1, this._ce * y - this._se * z1, this._se * y + this._ce * z1];      // about x
  }

  draw() {
    const ctx = this.ctx, W = this.canvas.width, H = this.canvas.height;
    ctx.fillStyle = "#eeebe3";
    ctx.fillRect(0, 0, W, H);
    this._ca = Math.cos(this.azimuth); this._sa = Math.sin(this.azimuth);
    this._ce = Math.cos(this.elevation); this._se = Math.sin(this.elevation);
    const dist = this.radius * 3.2;
    const focal = Math.min(W, H) * 1.5 * this.zoom;
    const screen = (p) => { const w = focal / (dist + p[2]); return [W / 2 + p[0] * w, H / 2 - p[1] * w]; };
    const light = [-0.45, 0.6, -0.66];       // towards the light: upper left, in front (-z)
    this.floorDrawn = this.floor ? this._drawFloor(ctx, screen, dist) : false;
    // every triangle of every mesh, sorted far to near together
    const tris = [];                          // [depth, mesh index, face index, shade]
    const projected = this.meshes.map((m, mi) => {
      const n = m.v.length / 3;
      const px = new Float64Array(n), py = new Float64Array(n), pz = new Float64Array(n);
      const vx = new Float64Array(n), vy = new Float64Array(n);
      for (let i = 0; i < n; i++) {
        const p = this._viewOf(m.v[3 * i], m.v[3 * i + 1], m.v[3 * i + 2]);
        px[i] = p[0]; py[i] = p[1]; pz[i] = p[2];
        [vx[i], vy[i]] = screen(p);
      }
      const nf = m.f.length / 3;
      for (let t = 0; t < nf; t++) {
        const a = m.f[3 * t], b = m.f[3 * t + 1], d = m.f[3 * t + 2];
        const ux = px[b] - px[a], uy = py[b] - py[a], uz = pz[b] - pz[a];
        const wx = px[d] - px[a], wy = py[d] - py[a], wz = pz[d] - pz[a];
        // outward normal: (b - a) x (c - a), the component formula as written (the mesh's
        // faces are wound so that it points out; rotations keep it so)
        let nx = uy * wz - uz * wy, ny = uz * wx - ux * wz, nz = ux * wy - uy * wx;
        const len = Math.hypot(nx, ny, nz) || 1;
        nx /= len; ny /= len; nz /= len;
        const cx = (px[a] + px[b] + px[d]) / 3, cy = (py[a] + py[b] + py[d]) / 3, cz = (pz[a] + pz[b] + pz[d]) / 3 + dist;
        let facing = nx * cx + ny * cy + nz * cz;                    // < 0: faces the eye
        if (m.twoSided && facing > 0) { nx = -nx; ny = -ny; nz = -nz; facing = -facing; }
        if (facing >= 0 && !this.wireframe) continue;
        tris.push([cz, mi, t, Math.max(0, nx * light[0] + ny * light[1] + nz * light[2])]);
      }
      return { vx, vy };
    });
    tris.sort((s, t) => t[0] - s[0]);                                 // far to near
    if (this.wireframe) {
      ctx.lineWidth = 0.6;
      for (const [, mi, t] of tris) {
        const m = this.meshes[mi];
        ctx.strokeStyle = m.balloon ? "rgba(60, 40, 40, 0.25)" : "rgba(60, 60, 90, 0.35)";
        ctx.beginPath();
        this._tri(ctx, m.f, t, projected[mi].vx, projected[mi].vy);
        ctx.stroke();
      }
    } else {
      for (const [, mi, t, shade] of tris) {
        const m = this.meshes[mi], [r, g, bl] = m.color;
        const k = 0.28 + 0.72 * shade;
        ctx.fillStyle = `rgb(${Math.round(255 * Math.min(1, r * k + 0.04))},${Math.round(255 * Math.min(1, g * k + 0.04))},${Math.round(255 * Math.min(1, bl * k + 0.04))})`;
        ctx.beginPath();
        this._tri(ctx, m.f, t, projected[mi].vx, projected[mi].vy);
        ctx.fill();
        ctx.strokeStyle = ctx.fillStyle;         // closes the hairline gaps between triangles
        ctx.lineWidth = 0.5;
        ctx.stroke();
      }
    }
    if (this.target && this.target.mode === "over") this._drawWire(ctx, this.target.mesh, screen, dist);
    ctx.fillStyle = "#776";
    ctx.font = "12px system-ui, sans-serif";
    const ti = this.meshes.findIndex((m) => m.target);
    if (ti >= 0) {                                 // "target" under the target drawn beside
      const { vx, vy } = projected[ti];
      let x0 = Infinity, x1 = -Infinity, y1 = -Infinity;
      for (let i = 0; i < vx.length; i++) { x0 = Math.min(x0, vx[i]); x1 = Math.max(x1, vx[i]); y1 = Math.max(y1, vy[i]); }
      ctx.textAlign = "center";
      ctx.fillText("target", (x0 + x1) / 2, Math.min(H - 24, y1 + 16));
      ctx.textAlign = "start";
    }
    if (this.burst && this.burst.length) ctx.fillText(`burst: ${this.burst.join(", ")} (shreds)`, 10, H - 10);
    this.drawnFaces = tris.length;
  }

  // the floor: a square around the balloons at its height, seen from above only (from
  // below it would hide them), its grid, and each balloon's shadow straight down on it
  _drawFloor(ctx, screen, dist) {
    const h = this.floor.height, c = this.center, s = Math.max(this.radius * 2.5, 1e-3);
    const corners = [[-1, -1], [1, -1], [1, 1], [-1, 1]].map(([a, b]) => this._viewOf(c[0] + a * s, h, c[2] + b * s));
    const eyeAbove = this._viewOf(c[0], h + 1, c[2]).map((x, k) => x - this._viewOf(c[0], h, c[2])[k]);   // the up normal
    const toEye = [-corners[0][0], -corners[0][1], -dist - corners[0][2]];
    if (eyeAbove[0] * toEye[0] + eyeAbove[1] * toEye[1] + eyeAbove[2] * toEye[2] <= 0) return false;
    if (corners.some((p) => dist + p[2] <= 1e-6)) return false;        // behind the eye
    const [r, g, b] = this.floor.color;
    ctx.fillStyle = `rgb(${Math.round(255 * r * 0.85)},${Math.round(255 * g * 0.85)},${Math.round(255 * b * 0.85)})`;
    ctx.beginPath();
    corners.map(screen).forEach(([x, y], i) => (i ? ctx.lineTo(x, y) : ctx.moveTo(x, y)));
    ctx.closePath();
    ctx.fill();
    ctx.strokeStyle = "rgba(255, 255, 255, 0.35)";
    ctx.lineWidth = 1;
    const n = 8;
    ctx.beginPath();
    for (let i = 0; i <= n; i++) {
      const t = -1 + (2 * i) / n;
      for (const [p, q] of [[[t, -1], [t, 1]], [[-1, t], [1, t]]]) {
        const [x0, y0] = screen(this._viewOf(c[0] + p[0] * s, h, c[2] + p[1] * s));
        const [x1, y1] = screen(this._viewOf(c[0] + q[0] * s, h, c[2] + q[1] * s));
        ctx.moveTo(x0, y0); ctx.lineTo(x1, y1);
      }
    }
    ctx.stroke();
    ctx.fillStyle = "rgba(0, 0, 0, 0.16)";
    for (const m of this.meshes) {
      if (!m.balloon && !m.finger && !m.prop) continue;
      let lo = [Infinity, Infinity], hi = [-Infinity, -Infinity], low = Infinity;
      for (let i = 0; i < m.v.length; i += 3) {
        lo = [Math.min(lo[0], m.v[i]), Math.min(lo[1], m.v[i + 2])];
        hi = [Math.max(hi[0], m.v[i]), Math.max(hi[1], m.v[i + 2])];
        low = Math.min(low, m.v[i + 1]);
      }
      if (low < h - 1e-9) continue;                    // reaches through the floor: no shadow
      const ex = (hi[0] - lo[0]) / 2, ez = (hi[1] - lo[1]) / 2, mx = (hi[0] + lo[0]) / 2, mz = (hi[1] + lo[1]) / 2;
      ctx.beginPath();
      for (let i = 0; i < 32; i++) {
        const a = (2 * Math.PI * i) / 32;
        const [x, y] = screen(this._viewOf(mx + ex * Math.cos(a), h, mz + ez * Math.sin(a)));
        i ? ctx.lineTo(x, y) : ctx.moveTo(x, y);
      }
      ctx.closePath();
      ctx.fill();
    }
    return true;
  }

  // the edges of a mesh's triangles that face the eye, over everything drawn so far (the
  // target laid over the balloon: where the balloon bulges out of it, the wire is behind)
  _drawWire(ctx, m, screen, dist) {
    const n = m.v.length / 3, p = [], vx = new Float64Array(n), vy = new Float64Array(n);
    for (let i = 0; i < n; i++) {
      p.push(this._viewOf(m.v[3 * i], m.v[3 * i + 1], m.v[3 * i + 2]));
      [vx[i], vy[i]] = screen(p[i]);
    }
    ctx.lineWidth = 0.8;
    ctx.strokeStyle = "rgba(20, 60, 160, 0.6)";
    ctx.beginPath();
    let drawn = 0;
    for (let t = 0; t < m.f.length / 3; t++) {
      const a = p[m.f[3 * t]], b = p[m.f[3 * t + 1]], c = p[m.f[3 * t + 2]];
      const u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]], w = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
      const nrm = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]];
      if (nrm[0] * a[0] + nrm[1] * a[1] + nrm[2] * (a[2] + dist) >= 0) continue;   // faces away (as draw)
      this._tri(ctx, m.f, t, vx, vy);
      drawn++;
    }
    ctx.stroke();
    this.wireDrawn = drawn;
  }

  _tri(ctx, f, t, vx, vy) {
    const a = f[3 * t], b = f[3 * t + 1], d = f[3 * t + 2];
    ctx.moveTo(vx[a], vy[a]);
    ctx.lineTo(vx[b], vy[b]);
    ctx.lineTo(vx[d], vy[d]);
    ctx.closePath();
  }
}
window.View3D = View3D;
