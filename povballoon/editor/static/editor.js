// The editor page. Everything it shows is computed by the server (the compiler's
// own stage functions): the section curves, the loader's messages, the 3-D mesh,
// the rendered frame. The page only sends edits: {op: set|insert|delete, path, value}.
"use strict";

const TOKEN = new URLSearchParams(location.search).get("token") || "";
const $ = (id) => document.getElementById(id);
const SVGNS = "http://www.w3.org/2000/svg";
const ui = {
  state: null,            // the server's answer: values, sections, problems, timeline, version
  balloon: 0, keyframe: 0, point: null,
  track: null,            // the timeline's selected track (its index in `timeline`)
  selected: null,         // "point" or "track": what Delete removes
  frame: 1,
  chambers: null,         // the shown frame's modelling balloons' chambers (showGas)
  stats: { edits: [], meshes: [] },   // latencies (ms), read by the tests and the README numbers
};
window.editorUI = ui;

async function call(method, url, body) {
  const opts = { method, headers: { "X-Povballoon-Token": TOKEN } };
  if (body !== undefined) {
    opts.headers["Content-Type"] = "application/json";
    opts.body = JSON.stringify(body);
  }
  const r = await fetch(url, opts);
  let data = null;
  try { data = await r.json(); } catch (e) { data = { error: await r.text().catch(() => "") }; }
  return { ok: r.ok, status: r.status, data };
}

const round4 = (x) => Math.round(x * 1e4) / 1e4;

// --- edits: one request in flight; a newer drag of the same point replaces the queued one.
// Every request is one undoable step on the server (whole texts, so undo is exact);
// the moves of one gesture share a group and are one step.
let inFlight = false, queued = [], gesture = 0;
const newGroup = () => `g${++gesture}`;
function edit(ops, label, opts = {}) {
  const key = opts.key;
  if (key) queued = queued.filter((q) => q.key !== key);
  queued.push({ ops, key, label: label || "edit", group: opts.group || null, t0: performance.now() });
  pump();
}
// undo / redo go through the same queue, so they apply after the edits sent before them
function step(kind) { queued.push({ kind, t0: performance.now() }); pump(); }
async function pump() {
  if (inFlight || !queued.length) return;
  inFlight = true;
  const head = queued.shift();
  let r;
  if (head.kind) {
    r = await call("POST", `/api/${head.kind}`, { version: ui.state.version });
  } else {
    r = await call("POST", "/api/edit", { ops: head.ops, version: ui.state.version,
                                          label: head.label, group: head.group });
  }
  inFlight = false;
  if (r.ok) {
    setState(r.data, true);
    if (!head.kind) ui.stats.edits.push(performance.now() - head.t0);
    if (!queued.length) requestMesh();          // no mesh for a draft about to be replaced
  } else {
    if (r.data && r.data.state) setState(r.data.state, !!head.kind);
    if (!(head.kind && r.status === 409 && /^nothing to/.test(r.data.error || "")))
      banner(`${head.kind || "edit"} refused: ${r.data.error || r.status}`);
  }
  pump();
}

function setState(s, partial) {
  if (partial && ui.state && !s.timeline) s.timeline = ui.state.timeline;
  ui.state = s;
  const balloons = (s.values && s.values.balloons) || [];
  ui.balloon = Math.min(ui.balloon, Math.max(0, balloons.length - 1));
  const kfs = keyframes();
  ui.keyframe = Math.min(ui.keyframe, Math.max(0, kfs.length - 1));
  const pts = points();
  if (ui.point !== null && (!pts || ui.point >= pts.length)) ui.point = null;
  render();
}

const balloonValues = () => ((ui.state.values || {}).balloons || [])[ui.balloon] || {};
const keyframes = () => balloonValues().keyframes || [];
const kf = () => keyframes()[ui.keyframe] || {};
const points = () => (Array.isArray(kf().points) ? kf().points : null);
const kfPath = (k = ui.keyframe) => ["balloons", ui.balloon, "keyframes", k];

function modulusOf(k, i) {
  const m = k.moduli;
  return Array.isArray(m) ? m[i] : m;
}
// per-point lists that follow the points: moduli, and a membrane's rest thickness (physics)
const PER_POINT = ["moduli", "thickness"];

// --- drawing -------------------------------------------------------------------------
function render() {
  const s = ui.state;
  $("file").textContent = s.file;
  const st = $("status");
  st.className = "status" + (s.problems.length ? " bad" : s.dirty ? " dirty" : "");
  st.textContent = s.problems.length ? `${s.problems.length} problem(s): not saveable`
    : s.dirty ? "unsaved edits" : "saved";
  $("save").disabled = false;
  for (const kind of ["undo", "redo"]) {
    const b = $(kind), what = s[kind];
    b.disabled = !what;
    b.title = what ? `${kind === "undo" ? "Undo" : "Redo"}: ${what} (${kind === "undo" ? "Ctrl-Z" : "Ctrl-Shift-Z"})`
      : `nothing to ${kind}`;
  }
  const sel = $("balloon");
  const ids = ((s.values || {}).balloons || []).map((b) => b.id);
  if (sel.options.length !== ids.length || [...sel.options].some((o, i) => o.textContent !== ids[i])) {
    sel.innerHTML = "";
    ids.forEach((id, i) => { const o = document.createElement("option"); o.value = i; o.textContent = id; sel.appendChild(o); });
  }
  sel.value = ui.balloon;
  renderKeyframes();
  renderProblems();
  renderSection();
  renderTracks();
  $("target-row").hidden = !s.design;
  if (!s.design && $("target").checked) { $("target").checked = false; showTarget(null); }
}

function problemsOfKeyframe(k) {
  const prefix = `balloons[${ui.balloon}].keyframes[${k}]`;
  return ui.state.problems.filter((p) => p.path === prefix || p.path.startsWith(prefix + ".") || p.path.startsWith(prefix + "["));
}

// a field's value as the storyboard says it (typing() compares against it)
function show(id, value) {
  const el = typeof id === "string" ? $(id) : id;
  if (document.activeElement === el && el.value !== el.dataset.shown) return;   // being typed in
  el.value = value;
  el.dataset.shown = el.value;
}

function renderKeyframes() {
  const ol = $("keyframes");
  ol.innerHTML = "";
  keyframes().forEach((k, i) => {
    const li = document.createElement("li");
    const n = Array.isArray(k.points) ? `${k.points.length} points` : k.pole ? "pole" : k.svg ? "svg" : "?";
    li.textContent = `at ${k.at}  ·  ${n}`;
    if (i === ui.keyframe) li.className = "sel";
    if (problemsOfKeyframe(i).length) li.classList.add("bad");
    li.onclick = () => { ui.keyframe = i; ui.point = null; render(); };
    ol.appendChild(li);
  });
  for (const id of ["kf-add", "kf-del", "kf-at", "kf-pole"]) $(id).disabled = !!balloonValues().modelling;
  const k = kf();
  show("kf-at", k.at ?? "");
  $("kf-pole").checked = !!k.pole;
  const last = keyframes().length - 1;
  $("kf-pole").disabled = !!balloonValues().modelling || !(ui.keyframe === 0 || ui.keyframe === last);
  show("kf-mod", Array.isArray(k.moduli) ? "" : (k.moduli ?? ""));
  $("kf-mod").placeholder = Array.isArray(k.moduli) ? "per point" : "";
  // only a membrane reads a rest thickness (the loader warns about one elsewhere)
  const physics = !!balloonValues().physics;
  document.querySelectorAll(".physics-only").forEach((el) => { el.hidden = !physics; });
  show("kf-thick", Array.isArray(k.thickness) ? "" : (k.thickness ?? ""));
  $("kf-thick").placeholder = Array.isArray(k.thickness) ? "per point" : "";
  const color = (balloonValues().material || {}).color;
  if (Array.isArray(color) && color.length === 3 && document.activeElement !== $("b-color")) show("b-color", hex(color));
  const pts = points();
  if (ui.point !== null && pts) {
    const p = pts[ui.point];
    $("point-info").textContent = `point ${ui.point}: (${p[0]}, ${p[1]})`;
    show("pt-mod", modulusOf(k, ui.point) ?? "");
    show("pt-thick", perPointValue("thickness", k, ui.point) ?? "");
  } else {
    $("point-info").textContent = "click a point to select it; click the curve to add one";
    show("pt-mod", "");
    show("pt-thick", "");
  }
}

function renderProblems() {
  const ul = $("problems");
  ul.innerHTML = "";
  for (const p of ui.state.problems) {
    const li = document.createElement("li");
    li.textContent = p.text;
    ul.appendChild(li);
  }
}

function pathD(curve) {
  if (!curve || !curve.length) return "";
  return "M" + curve.map((p) => `${p[0]} ${p[1]}`).join(" L") + " Z";
}

function sectionOf(k) {
  const row = (ui.state.sections || [])[ui.balloon] || [];
  return row[k] || null;
}

// modulus -> colour: stiff (high) blue, soft (low) red, on a log scale over the balloon
function modulusColour(m) {
  const all = keyframes().flatMap((k) => (Array.isArray(k.moduli) ? k.moduli : [k.moduli])).filter((x) => typeof x === "number" && x > 0);
  if (typeof m !== "number" || m <= 0 || !all.length) return "#999";
  const lo = Math.log(Math.min(...all)), hi = Math.log(Math.max(...all));
  const t = hi > lo ? (Math.log(m) - lo) / (hi - lo) : 0.5;
  const r = Math.round(230 - 190 * t), g = Math.round(70 + 60 * t), b = Math.round(60 + 180 * t);
  return `rgb(${r},${g},${b})`;
}

// --- the section view: fitted to the selected section ---------------------------------
// view: the square of section coordinates shown (centre, half width). It fits the selected
// keyframe's curve when the keyframe changes, when the section grows out of it or shrinks
// to a small part of it (never during a drag, so the point stays under the pointer), or
// on "Fit"; a wheel zoom holds until the next of those.
let view = { cx: 0, cy: 0, half: 1, key: null, manual: false };
function sectionBox() {
  const sec = sectionOf(ui.keyframe), pts = points() || [];
  const xy = (sec ? sec.curve : []).concat(pts);
  if (!xy.length) return null;
  let lo = [Infinity, Infinity], hi = [-Infinity, -Infinity];
  for (const p of xy) for (let k = 0; k < 2; k++) { lo[k] = Math.min(lo[k], p[k]); hi[k] = Math.max(hi[k], p[k]); }
  return { lo, hi };
}
function fitView(force) {
  const key = `${ui.balloon}/${ui.keyframe}`;
  const box = sectionBox();
  if (!box) return;
  const half = Math.max(1e-4, 0.5 * Math.max(box.hi[0] - box.lo[0], box.hi[1] - box.lo[1])) * 1.35;
  const cx = (box.lo[0] + box.hi[0]) / 2, cy = (box.lo[1] + box.hi[1]) / 2;
  const outside = box.lo[0] < view.cx - view.half || box.hi[0] > view.cx + view.half
               || box.lo[1] < view.cy - view.half || box.hi[1] > view.cy + view.half;
  const small = half < 0.7 * view.half;
  if (force || key !== view.key || (!ui.drag && !view.manual && (outside || small))) {
    view = { cx, cy, half, key, manual: false };
    applyView();
  }
}
function applyView() {
  const { cx, cy, half } = view;
  // the flip group turns y up, so the view box's y runs from -(cy + half)
  $("section").setAttribute("viewBox", `${cx - half} ${-cy - half} ${2 * half} ${2 * half}`);
  const g = $("grid");
  g.innerHTML = "";
  const step = niceStep(half / 4);
  view.step = step;
  for (const [lo, hi, vertical] of [[cx - half, cx + half, true], [cy - half, cy + half, false]]) {
    for (let v = Math.ceil(lo / step) * step; v <= hi; v += step) {
      const l = document.createElementNS(SVGNS, "line");
      const [a0, a1] = vertical ? [cy - half, cy + half] : [cx - half, cx + half];
      const c = vertical ? [v, a0, v, a1] : [a0, v, a1, v];
      ["x1", "y1", "x2", "y2"].forEach((n, i) => l.setAttribute(n, c[i]));
      if (Math.abs(v) < step / 2) l.setAttribute("class", "axis");
      g.appendChild(l);
    }
  }
  $("grid-step").textContent = `grid ${+step.toPrecision(3)}`;
}
// 1, 2 or 5 times a power of ten, at least x
function niceStep(x) {
  const p = Math.pow(10, Math.floor(Math.log10(x)));
  return [1, 2, 5, 10].map((m) => m * p).find((v) => v >= x * 0.999);
}
// section units per screen pixel (the view box is a square, shown whole)
function unitsPerPixel() {
  const r = $("section").getBoundingClientRect();
  return (2 * view.half) / Math.max(1, Math.min(r.width, r.height));
}
$("section").addEventListener("wheel", (e) => {
  e.preventDefault();
  const [x, y] = svgPoint(e), f = Math.exp(e.deltaY * 0.0015);
  view = { ...view, cx: x + (view.cx - x) * f, cy: y + (view.cy - y) * f, half: view.half * f, manual: true };
  applyView();
  drawPoints();
}, { passive: false });
$("fit").onclick = () => { fitView(true); drawPoints(); };

function renderSection() {
  fitView(false);
  const onion = $("onion");
  onion.innerHTML = "";
  for (const k of [ui.keyframe - 1, ui.keyframe + 1]) {
    const sec = sectionOf(k);
    if (!sec) continue;
    const p = document.createElementNS(SVGNS, "path");
    p.setAttribute("d", pathD(sec.curve));
    onion.appendChild(p);
  }
  const sec = sectionOf(ui.keyframe);
  const d = sec ? pathD(sec.curve) : "";
  $("curve").setAttribute("d", d);
  $("curve-hit").setAttribute("d", d);
  $("curve").classList.toggle("bad", problemsOfKeyframe(ui.keyframe).length > 0);
  const k = kf(), shared = [];
  if (typeof k.moduli === "number") shared.push(`moduli ${k.moduli}`);
  if (typeof k.thickness === "number") shared.push(`thickness ${k.thickness}`);
  $("section-info").textContent = `at ${k.at ?? "?"}` + (shared.length ? ` · ${shared.join(" · ")} (all points)` : "");
  const tube = balloonValues().modelling;           // a modelling balloon has no sections to draw
  if (tube) $("section-info").textContent = `${balloonValues().id}: a modelling balloon, a round tube `
    + `${tube.diameter} across and ${tube.length} long (modelling:), no keyframes; its twists: the tube above the timeline`;
  drawPoints();
}

// A point's label: its index, and its own modulus / thickness when the section has one per
// point (one value for the whole section is said once, above the view).
function pointLabel(k, i) {
  const parts = [`${i}`];
  if (Array.isArray(k.moduli)) parts.push(`M ${k.moduli[i]}`);
  if (Array.isArray(k.thickness)) parts.push(`H ${k.thickness[i]}`);
  return parts.join(" ");
}

function drawPoints() {
  const g = $("points"), labels = $("labels");
  g.innerHTML = ""; labels.innerHTML = "";
  const pts = points();
  if (!pts) return;
  const k = kf();
  const upp = unitsPerPixel();
  const r = 5 * upp;                                    // 5 px whatever the zoom
  const shown = pts.map((p, i) => (ui.drag && ui.drag.keyframe === ui.keyframe && ui.drag.index === i ? ui.drag.value : p));
  shown.forEach((p, i) => {
    const c = document.createElementNS(SVGNS, "circle");
    c.setAttribute("cx", p[0]); c.setAttribute("cy", p[1]); c.setAttribute("r", r);
    c.setAttribute("fill", modulusColour(modulusOf(k, i)));
    c.setAttribute("data-index", i);
    c.setAttribute("class", (i === ui.point ? "sel " : "") + (i === 0 ? "first" : ""));
    const tip = document.createElementNS(SVGNS, "title");
    tip.textContent = `point ${pointLabel(k, i)}  (${p[0]}, ${p[1]})`;
    c.appendChild(tip);
    c.addEventListener("pointerdown", (e) => startDrag(e, i));
    c.addEventListener("pointerenter", () => { ui.hover = i; placeLabels(shown, k, upp, r); });
    c.addEventListener("pointerleave", () => { ui.hover = null; placeLabels(shown, k, upp, r); });
    g.appendChild(c);
  });
  placeLabels(shown, k, upp, r);
}

// Labels never overlap: each is put at the first of eight places around its point (outward
// from the section's centre first) where its box meets no label already placed, no point
// and stays in the view; a label with no such place is not drawn (its point's tooltip and
// hovering it say it). The selected and the hovered point are placed first.
function placeLabels(shown, k, upp, r) {
  const labels = $("labels");
  labels.innerHTML = "";
  const fontPx = 11, pad = 2 * upp;
  const n = shown.length;
  const cx = shown.reduce((a, p) => a + p[0], 0) / n, cy = shown.reduce((a, p) => a + p[1], 0) / n;
  const order = [...Array(n).keys()];
  const first = [ui.point, ui.hover].filter((i) => i !== null && i !== undefined && i < n);
  order.sort((a, b) => (first.includes(b) ? 1 : 0) - (first.includes(a) ? 1 : 0));
  // boxes in the labels group's coordinates: x right, y down (y = -section y)
  const taken = shown.map((p) => ({ x0: p[0] - r - pad, x1: p[0] + r + pad, y0: -p[1] - r - pad, y1: -p[1] + r + pad }));
  const limits = { x0: view.cx - view.half, x1: view.cx + view.half, y0: -view.cy - view.half, y1: -view.cy + view.half };
  const meets = (a, b) => a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1;
  for (const i of order) {
    const p = shown[i];
    const t = document.createElementNS(SVGNS, "text");
    t.style.fontSize = `${fontPx * upp}px`;
    t.textContent = pointLabel(k, i);
    t.setAttribute("data-index", i);
    labels.appendChild(t);
    const bb = t.getBBox();
    const w = bb.width, h = bb.height;
    const out = Math.atan2(-(p[1] - cy), p[0] - cx);       // outward, in the labels' y-down frame
    // the selected or hovered point's label may cover other points (never other labels)
    const blockers = first.includes(i) ? taken.slice(n) : taken;
    let placed = null;
    const gap = r + 3 * upp;
    for (let j = 0; j < 8 && !placed; j++) {
      const a = out + (j % 2 ? 1 : -1) * Math.ceil(j / 2) * (Math.PI / 4);
      const ax = p[0] + Math.cos(a) * gap, ay = -p[1] + Math.sin(a) * gap;
      // the box hangs off the anchor on the side the direction points to
      const x0 = Math.cos(a) > 0.3 ? ax : Math.cos(a) < -0.3 ? ax - w : ax - w / 2;
      const y0 = Math.sin(a) > 0.3 ? ay : Math.sin(a) < -0.3 ? ay - h : ay - h / 2;
      const box = { x0, x1: x0 + w, y0, y1: y0 + h };
      if (box.x0 < limits.x0 || box.x1 > limits.x1 || box.y0 < limits.y0 || box.y1 > limits.y1) continue;
      if (blockers.some((b) => meets(b, box))) continue;
      placed = box;
    }
    if (!placed) { labels.removeChild(t); continue; }
    taken.push({ x0: placed.x0 - pad, x1: placed.x1 + pad, y0: placed.y0 - pad, y1: placed.y1 + pad });
    t.setAttribute("x", placed.x0 - bb.x);
    t.setAttribute("y", placed.y0 - bb.y);                // bb.y: the baseline's offset from the top
    if (i === ui.point) t.setAttribute("class", "sel");
  }
}

function svgPoint(e) {
  const svg = $("section");
  const pt = svg.createSVGPoint();
  pt.x = e.clientX; pt.y = e.clientY;
  const q = pt.matrixTransform($("flip").getScreenCTM().inverse());
  return [q.x, q.y];
}

// drag point i (from `from`, default where it is; `group`: the undo step it belongs to, a new
// one by default; `label`: that step's name)
function startDrag(e, i, from, group, label) {
  e.preventDefault(); e.stopPropagation();
  ui.point = i;
  ui.selected = "point";
  // the circles are redrawn whenever the server answers, so the drag is followed on
  // the window, and the dragged point drawn where the pointer is, not where the last answer was
  const path = [...kfPath(), "points", i];
  const count = from ? points().length + 1 : points().length;     // a point being added: one more
  ui.drag = { keyframe: ui.keyframe, index: i, value: (from || points()[i]).slice(), group: group || newGroup(), count };
  const move = (ev) => {
    const [x, y] = svgPoint(ev);
    ui.drag.value = [round4(x), round4(y)];
    ui.drag.t0 = performance.now();
    drawPoints();
    dragCurve();
    edit([{ op: "set", path, value: ui.drag.value }], label || `move point ${i}`, { key: JSON.stringify(path), group: ui.drag.group });
  };
  const up = () => {
    window.removeEventListener("pointermove", move);
    window.removeEventListener("pointerup", up);
    ui.drag = null;
    renderKeyframes();
    drawPoints();
  };
  window.addEventListener("pointermove", move);
  window.addEventListener("pointerup", up);
  renderKeyframes();
  drawPoints();
}

// while dragging, the spline through the points as they are now (the server's, without
// the validation the edit then does); one request at a time, the latest points win
let curveBusy = false;
async function dragCurve() {
  if (curveBusy || !ui.drag) return;
  curveBusy = true;
  const drag = ui.drag, sent = drag.value, t0 = drag.t0;
  if (!points() || points().length !== drag.count) { curveBusy = false; return; }   // its insert is on its way
  const pts = points().map((p, i) => (i === drag.index ? sent : p));
  const r = await call("POST", "/api/curve", { points: pts });
  curveBusy = false;
  if (r.ok && ui.drag === drag && ui.keyframe === drag.keyframe) {
    const d = r.data.section ? pathD(r.data.section.curve) : "";
    $("curve").setAttribute("d", d);
    $("curve-hit").setAttribute("d", d);
    ui.stats.curves = ui.stats.curves || [];
    ui.stats.curves.push(performance.now() - t0);
    if (drag.value !== sent) dragCurve();
  }
}

// click on the curve: a new point there, in the span that was clicked
// (a press within GRAB_PX of a point grabs the point instead: the dots are small)
const GRAB_PX = 10;
$("curve-hit").addEventListener("pointerdown", (e) => {
  const sec = sectionOf(ui.keyframe), pts = points();
  if (!sec || !pts) return;
  const [x, y] = svgPoint(e);
  const upp = unitsPerPixel();
  const near = pts.map((p, i) => [Math.hypot(p[0] - x, p[1] - y) / upp, i]).sort((a, b) => a[0] - b[0])[0];
  if (near && near[0] < GRAB_PX) { startDrag(e, near[1]); return; }
  let best = 0, bd = Infinity;
  sec.curve.forEach((p, j) => { const d = (p[0] - x) ** 2 + (p[1] - y) ** 2; if (d < bd) { bd = d; best = j; } });
  const span = sec.span[Math.min(best, sec.span.length - 1)];
  const at = span + 1;
  const ops = [{ op: "insert", path: [...kfPath(), "points", at], value: [round4(x), round4(y)] }];
  const k = kf();
  for (const key of PER_POINT) {
    const list = k[key];
    if (!Array.isArray(list)) continue;
    const m = round4((list[span] + list[(span + 1) % list.length]) / 2);
    ops.push({ op: "insert", path: [...kfPath(), key, at], value: m });
  }
  const group = newGroup();
  edit(ops, `add point ${at}`, { group });
  startDrag(e, at, [round4(x), round4(y)], group, `add point ${at}`);   // pressed on: dragged on
});

function deletePoint() {
  const pts = points();
  if (ui.point === null || !pts) return;
  const ops = [{ op: "delete", path: [...kfPath(), "points", ui.point] }];
  for (const key of PER_POINT)
    if (Array.isArray(kf()[key])) ops.push({ op: "delete", path: [...kfPath(), key, ui.point] });
  edit(ops, `delete point ${ui.point}`);
  ui.point = null;
}
$("pt-del").onclick = deletePoint;
// a field being typed in (its text differs from what the page last showed in it) keeps
// Ctrl-Z for its own text; anywhere else Ctrl-Z undoes the last edit of the storyboard
function typing(target) {
  if (!target || !["INPUT", "TEXTAREA"].includes(target.tagName) || ["checkbox", "color", "range"].includes(target.type)) return false;
  return target.value !== (target.dataset.shown ?? target.value);
}
document.addEventListener("keydown", (e) => {
  const k = e.key.toLowerCase();
  if ((e.ctrlKey || e.metaKey) && !e.altKey && (k === "z" || k === "y")) {
    if (typing(e.target)) return;
    e.preventDefault();
    if (e.target.blur && e.target.tagName === "INPUT") e.target.blur();
    step(k === "y" || e.shiftKey ? "redo" : "undo");
    return;
  }
  if ((e.key === "Delete" || e.key === "Backspace") && !["INPUT", "SELECT", "TEXTAREA"].includes(e.target.tagName)) {
    if (ui.selected === "track") deleteTrack(); else deletePoint();
  }
});
// a changed field's text is committed: it is what the storyboard now says
document.addEventListener("change", (e) => { if (e.target.tagName === "INPUT") e.target.dataset.shown = e.target.value; }, true);
$("undo").onclick = () => step("undo");
$("redo").onclick = () => step("redo");

// a per-point value (moduli, thickness): one number for the section becomes a list when one
// point gets its own; "all points" makes it one number again
function perPointValue(key, k, i) {
  const v = k[key];
  return Array.isArray(v) ? v[i] : v;
}
function setPointValue(key, field, noun) {
  $(field).addEventListener("change", () => {
    const v = parseFloat($(field).value), pts = points(), k = kf();
    if (ui.point === null || !pts || !isFinite(v)) return;
    const list = Array.isArray(k[key]) ? k[key].slice() : pts.map(() => k[key] ?? v);
    list[ui.point] = v;
    edit([{ op: "set", path: [...kfPath(), key], value: list }], `${noun} of point ${ui.point}`);
  });
}
function setSectionValue(key, field, noun) {
  $(field).addEventListener("change", () => {
    const v = parseFloat($(field).value);
    if (isFinite(v)) edit([{ op: "set", path: [...kfPath(), key], value: v }], `${noun} of all points`);
  });
}
setPointValue("moduli", "pt-mod", "modulus");
setSectionValue("moduli", "kf-mod", "moduli");
setPointValue("thickness", "pt-thick", "thickness");
setSectionValue("thickness", "kf-thick", "thickness");
const hex = (c) => "#" + c.map((x) => Math.round(Math.max(0, Math.min(1, x)) * 255).toString(16).padStart(2, "0")).join("");
$("b-color").addEventListener("change", () => {
  const h = $("b-color").value, rgb = [1, 3, 5].map((i) => round4(parseInt(h.slice(i, i + 2), 16) / 255));
  edit([{ op: "set", path: ["balloons", ui.balloon, "material", "color"], value: rgb }], "balloon colour");
});
$("kf-at").addEventListener("change", () => {
  const v = parseFloat($("kf-at").value);
  if (isFinite(v)) edit([{ op: "set", path: [...kfPath(), "at"], value: v }], "keyframe at");
});
$("kf-pole").addEventListener("change", () => {
  const k = kf(), m = Array.isArray(k.moduli) ? k.moduli[0] : k.moduli;
  const h = Array.isArray(k.thickness) ? k.thickness[0] : k.thickness;   // one number: a pole has one
  if ($("kf-pole").checked) {
    edit([{ op: "set", path: kfPath(), value: { at: k.at, pole: true, moduli: m, thickness: h } }], "make a pole");
  } else {
    const nb = keyframes()[ui.keyframe === 0 ? 1 : ui.keyframe - 1];
    const r = Array.isArray(nb && nb.points) ? Math.max(...nb.points.map((p) => Math.hypot(p[0], p[1]))) * 0.5 : 0.1;
    const q = round4(r);
    edit([{ op: "set", path: kfPath(), value: { at: k.at, points: [[q, 0], [0, q], [-q, 0], [0, -q]], moduli: m, thickness: h } }], "pole to section");
  }
});
$("kf-add").onclick = () => {
  const kfs = keyframes();
  let i = ui.keyframe;
  if (i === kfs.length - 1) i -= 1;                      // never after the last (a pole, often)
  const a = kfs[i], b = kfs[i + 1];
  const src = Array.isArray(a.points) ? a : b;
  const value = { at: round4((a.at + b.at) / 2), points: src.points.map((p) => p.slice()), moduli: src.moduli,
                  thickness: src.thickness };
  ui.keyframe = i + 1;
  edit([{ op: "insert", path: ["balloons", ui.balloon, "keyframes", i + 1], value }], "add keyframe");
};
$("kf-del").onclick = () => {
  const path = kfPath();
  ui.keyframe = Math.max(0, ui.keyframe - 1);              // the one before stays selected
  ui.point = null;
  edit([{ op: "delete", path }], "delete keyframe");
};
$("balloon").onchange = () => { ui.balloon = +$("balloon").value; ui.keyframe = 0; ui.point = null; render(); fillActionChoice(); requestMesh(); };

// --- save, reload, the file on disk --------------------------------------------------
$("save").onclick = async () => {
  if (ui.state.problems.length) { banner("not saved: the storyboard has errors (see Problems)"); return; }
  const r = await call("POST", "/api/save", { version: ui.state.version });
  if (r.ok) { setState(r.data, true); banner(""); }
  else if (r.status === 422) banner("not saved: " + r.data.problems.join("; "));
  else banner("not saved: " + r.data.error);
};
async function reload(message) {
  const r = await call("POST", "/api/reload", {});
  if (r.ok) { view.key = null; setState(r.data, false); requestMesh(); loadCatalogue(); banner(message || ""); }
  else banner(r.data.error);
}
$("reload").onclick = () => reload("");
function banner(text) {
  $("banner").hidden = !text;
  $("banner").textContent = text;
}
async function watchDisk() {
  const r = await call("GET", "/api/disk");
  if (r.ok && r.data.changed && ui.state) {
    if (!ui.state.dirty) await reload(`${ui.state.file} changed on disk: reloaded`);
    else banner(`${ui.state.file} changed on disk; your unsaved edits are kept here and Save will not overwrite it — Reload to take the file's version`);
  }
  setTimeout(watchDisk, 1000);
}

// --- timeline and 3-D ------------------------------------------------------------------
const view3d = new View3D($("view3d"));
$("wire").onchange = () => { view3d.wireframe = $("wire").checked; view3d.draw(); };
let meshBusy = false, meshAgain = false;
// true while an edit or a mesh is on its way (the tests wait for quiet)
window.editorBusy = () => inFlight || queued.length > 0 || meshBusy || meshAgain || curveBusy || targetBusy;
async function requestMesh() {
  if (meshBusy) { meshAgain = true; return; }
  if (ui.state.problems.length) return;
  meshBusy = true;
  const t0 = performance.now();
  // a membrane balloon solves frames 1..f in order: say how far it is while it works
  const asked = ui.frame;
  const poll = setInterval(async () => {
    const p = await call("GET", "/api/progress");
    if (!p.ok || !meshBusy) return;
    const behind = Object.entries(p.data.solved).filter(([, n]) => n < asked);
    const pressing = Object.entries(p.data.pressing || {});
    if (behind.length)
      $("mesh-info").textContent = "solving " + behind.map(([id, n]) => `${id}: frame ${n}/${asked}`).join(", ") + "…";
    else if (pressing.length)
      $("mesh-info").textContent = "pressing " + pressing.map(([id, f]) => `${id}: frame ${f}/${asked}`).join(", ") + "…";
  }, 700);
  const r = await call("GET", `/api/mesh?frame=${ui.frame}`);
  clearInterval(poll);
  if (r.ok) {
    view3d.setMesh(r.data, true);
    showGas(r.data);
    if (r.data.timeline && ui.state && r.data.version === ui.state.version) {   // a burst its solve found
      ui.state.timeline = r.data.timeline;
      renderTracks();
    }
    ui.meshVersion = r.data.version + ":" + r.data.frame;
    if ($("target").checked && ui.target.version !== r.data.version) requestTarget();   // the draft moved on
    ui.stats.meshes.push(performance.now() - t0);
    $("mesh-info").textContent = `mesh ${Math.round(performance.now() - t0)} ms`;
  }
  meshBusy = false;
  if (meshAgain) { meshAgain = false; requestMesh(); }
}
// a membrane balloon's gas at the frame, as `povballoon report` gives it
const sig = (x, n = 4) => (Math.abs(x) >= 1e5 || (Math.abs(x) < 1e-3 && x !== 0) ? x.toExponential(n - 1) : +x.toPrecision(n));
function showGas(answer) {
  const lines = [];
  ui.chambers = { frame: answer.frame, by: {} };       // a modelling balloon's, for its tube strip
  for (const b of answer.balloons) if (b.gas && b.gas.chambers) ui.chambers.by[b.id] = b.gas.chambers;
  renderTube();
  for (const b of answer.balloons) {
    if (b.burst) { if (b.gas === null && (ui.state.values.balloons.find((v) => v.id === b.id) || {}).physics) lines.push(`${b.id}: burst`); continue; }
    if (!b.gas) continue;
    lines.push(`${b.id}: volume ${sig(b.gas.volume)} (${b.gas.volume_ratio.toFixed(3)} × rest) · pressure ${sig(b.gas.pressure)}`);
  }
  const el = $("gas");
  el.textContent = lines.join("\n");
  el.title = lines.length ? `at frame ${answer.frame}; pressure in the units of shear_modulus (gauge)` : "";
}
// --- the design target beside (or over) the designed balloon's last frame ------------------
ui.target = { answer: null, version: null };
let targetBusy = false;
const percent = (x) => `${(100 * x).toFixed(2)}%`;
function showTarget(answer) {
  view3d.setTarget(answer, answer ? $("target-mode").value : null);
  const info = $("target-info");
  if (!answer) { info.textContent = ""; info.className = ""; return; }
  const m = answer.match, [rms, max] = m.limits;
  info.textContent = `${answer.target}: frame ${answer.frame} within RMS ${percent(m.rms)}, max ${percent(m.max)} of its size`
    + (m.within ? "" : ` (beyond the design's ${percent(rms)} / ${percent(max)})`);
  info.className = m.within ? "" : "bad";
  info.title = `two ways, shares of the target's bounding-box diagonal; missed most near (${m.worst.join(", ")})`;
}
async function requestTarget() {
  if (targetBusy || !$("target").checked) return;
  targetBusy = true;
  $("target-info").textContent = "solving the designed balloon to its last frame…";
  const r = await call("GET", "/api/target");
  targetBusy = false;
  if (!$("target").checked) return;
  if (!r.ok) {
    showTarget(null);
    $("target-info").textContent = r.data.error || `no target (${r.status})`;
    $("target-info").className = "bad";
    return;
  }
  const first = !ui.target.answer;
  ui.target = { answer: r.data, version: r.data.version };
  showTarget(r.data);
  if (first) {                                         // seen as the storyboard's camera sees it
    const c = r.data.camera;
    view3d.lookAlong([0, 1, 2].map((k) => c.look_at[k] - c.location[k]));
  }
}
$("target").onchange = () => {
  if (!$("target").checked) { ui.target = { answer: null, version: null }; showTarget(null); return; }
  const frames = (ui.state.timeline || {}).frames || ((ui.state.values || {}).output || {}).frames || 1;
  if (ui.frame !== frames) setFrame(frames);          // the designed balloon's last frame beside it
  requestTarget();
};
$("target-mode").onchange = () => { if (ui.target.answer) showTarget(ui.target.answer); };
let pauseTimer = null;
// the frame shown: the 3-D view's mesh, the timeline's cursor, a render on the pause
function setFrame(f) {
  ui.frame = f;
  $("frame").value = f;
  $("frame-no").textContent = f;
  moveCursor();
  requestMesh();
  clearTimeout(pauseTimer);
  if ($("render-pause").checked) pauseTimer = setTimeout(renderFrame, 600);
}
$("frame").addEventListener("input", () => setFrame(+$("frame").value));
async function renderFrame() {
  $("render-info").textContent = "rendering…";
  const t0 = performance.now();
  const r = await call("POST", "/api/render", { frame: ui.frame });
  if (!r.ok) { $("render-info").textContent = "render failed"; banner(r.data.error); return; }
  const img = $("png");
  await new Promise((res) => { img.onload = res; img.onerror = res; img.src = r.data.url; });
  img.hidden = false;
  const ms = Math.round(performance.now() - t0);
  ui.stats.render = ms;
  $("render-info").textContent = `frame ${r.data.frame}: ${ms} ms${r.data.cached ? " (unchanged, cached)" : ""}`;
}
$("render").onclick = renderFrame;
$("png").onclick = () => $("png").classList.toggle("big");

(async function start() {
  const r = await call("GET", "/api/state");
  if (!r.ok) { banner(`cannot load: ${r.status}`); return; }
  setState(r.data, false);
  await Promise.all([requestMesh(), loadCatalogue()]);
  ui.ready = true;
  watchDisk();
})();
