// The 3-D view: the server's deformed mesh drawn on a 2-D canvas (no library, no
// WebGL: it works in any browser, headless ones included). Painter's algorithm
// with back faces culled, Lambert shading, or a wireframe (the thesis' display).
// Coordinates are POV-Ray's (left-handed, y up); the view orbits the mesh's centre.
"use strict";

class View3D {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.azimuth = -0.5;       // radians about y
    this.elevation = 0.25;     // radians about the view's x
    this.zoom = 1.0;
    this.wireframe = false;
    this.meshes = [];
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

  // balloons: [{id, color, burst, vertices: flat xyz, faces: flat abc}]
  setMesh(balloons, keepView) {
    // a burst balloon's arrays are its shreds: open pieces, seen from both sides
    this.meshes = balloons.filter((b) => b.faces.length).map((b) => ({
      color: b.color, v: Float64Array.from(b.vertices), f: Uint32Array.from(b.faces), twoSided: b.burst,
    }));
    this.burst = balloons.filter((b) => b.burst).map((b) => b.id);
    if (!keepView) this.framed = false;
    this.frameAll();
    this.draw();
  }

  frameAll() {
    let lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (const m of this.meshes) {
      for (let i = 0; i < m.v.length; i += 3) {
        for (let k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], m.v[i + k]); hi[k] = Math.max(hi[k], m.v[i + k]); }
      }
    }
    if (!this.meshes.length) return;
    const center = lo.map((l, k) => (l + hi[k]) / 2);
    const radius = Math.max(1e-6, Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2);
    // the view only widens (a balloon blown up is seen growing, not rescaled to fit)
    if (!this.framed || radius > this.radius) { this.center = center; this.radius = radius; }
    this.framed = true;
  }

  draw() {
    const ctx = this.ctx, W = this.canvas.width, H = this.canvas.height;
    ctx.fillStyle = "#eeebe3";
    ctx.fillRect(0, 0, W, H);
    const ca = Math.cos(this.azimuth), sa = Math.sin(this.azimuth);
    const ce = Math.cos(this.elevation), se = Math.sin(this.elevation);
    const dist = this.radius * 3.2;
    const focal = Math.min(W, H) * 1.5 * this.zoom;
    const c = this.center;
    const light = [-0.45, 0.6, -0.66];       // towards the light: upper left, in front (-z)
    let drawn = 0;
    for (const m of this.meshes) {
      const n = m.v.length / 3;
      const px = new Float64Array(n), py = new Float64Array(n), pz = new Float64Array(n);
      const vx = new Float64Array(n), vy = new Float64Array(n);
      for (let i = 0; i < n; i++) {
        const x = m.v[3 * i] - c[0], y = m.v[3 * i + 1] - c[1], z = m.v[3 * i + 2] - c[2];
        const x1 = ca * x + sa * z, z1 = -sa * x + ca * z;          // about y
        const y2 = ce * y - se * z1, z2 = se * y + ce * z1;         // about x
        px[i] = x1; py[i] = y2; pz[i] = z2;
        const w = focal / (dist + z2);
        vx[i] = W / 2 + x1 * w; vy[i] = H / 2 - y2 * w;
      }
      const nf = m.f.length / 3;
      const depth = new Float64Array(nf), shade = new Float64Array(nf), keep = [];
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
        depth[t] = cz;
        shade[t] = Math.max(0, nx * light[0] + ny * light[1] + nz * light[2]);
        keep.push(t);
      }
      keep.sort((s, t) => depth[t] - depth[s]);                       // far to near
      const [r, g, bl] = m.color;
      if (this.wireframe) {
        ctx.lineWidth = 0.6;
        ctx.strokeStyle = "rgba(60, 40, 40, 0.25)";
        ctx.beginPath();
        for (const t of keep) this._tri(ctx, m.f, t, vx, vy);
        ctx.stroke();
      } else {
        for (const t of keep) {
          const k = 0.28 + 0.72 * shade[t];
          ctx.fillStyle = `rgb(${Math.round(255 * Math.min(1, r * k + 0.04))},${Math.round(255 * Math.min(1, g * k + 0.04))},${Math.round(255 * Math.min(1, bl * k + 0.04))})`;
          ctx.beginPath();
          this._tri(ctx, m.f, t, vx, vy);
          ctx.fill();
          ctx.strokeStyle = ctx.fillStyle;         // closes the hairline gaps between triangles
          ctx.lineWidth = 0.5;
          ctx.stroke();
        }
      }
      drawn += keep.length;
    }
    ctx.fillStyle = "#776";
    ctx.font = "12px system-ui, sans-serif";
    if (this.burst && this.burst.length) ctx.fillText(`burst: ${this.burst.join(", ")} (shreds)`, 10, H - 10);
    this.drawnFaces = drawn;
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
