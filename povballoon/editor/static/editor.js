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
  frame: 1,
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
function pointLabel(k, i) {
  const m = modulusOf(k, i), h = Array.isArray(k.thickness) ? k.thickness[i] : k.thickness;
  const parts = (m !== undefined ? [`M ${m}`] : []).concat(h !== undefined ? [`H ${h}`] : []);
  return parts.length ? `${i}: ${parts.join(" ")}` : `${i}`;
}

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
  const k = kf();
  show("kf-at", k.at ?? "");
  $("kf-pole").checked = !!k.pole;
  const last = keyframes().length - 1;
  $("kf-pole").disabled = !(ui.keyframe === 0 || ui.keyframe === last);
  show("kf-mod", Array.isArray(k.moduli) ? "" : (k.moduli ?? ""));
  $("kf-mod").placeholder = Array.isArray(k.moduli) ? "per point" : "";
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

let view = { cx: 0, cy: 0, half: 1 };
function fitView() {
  // a view box that holds every keyframe of the balloon (stable while dragging)
  let m = 0.1;
  for (const k of keyframes()) for (const p of (Array.isArray(k.points) ? k.points : [])) m = Math.max(m, Math.abs(p[0]), Math.abs(p[1]));
  const half = m * 1.5;
  if (Math.abs(half - view.half) / view.half > 0.25 || !view.set) {
    view = { cx: 0, cy: 0, half, set: true };
    $("section").setAttribute("viewBox", `${-half} ${-half} ${2 * half} ${2 * half}`);
    const g = $("grid");
    g.innerHTML = "";
    const step = Math.pow(10, Math.floor(Math.log10(half)));
    for (let v = -Math.floor(half / step) * step; v <= half; v += step) {
      for (const [x1, y1, x2, y2] of [[v, -half, v, half], [-half, v, half, v]]) {
        const l = document.createElementNS(SVGNS, "line");
        l.setAttribute("x1", x1); l.setAttribute("y1", y1); l.setAttribute("x2", x2); l.setAttribute("y2", y2);
        if (Math.abs(v) < step / 2) l.setAttribute("class", "axis");
        g.appendChild(l);
      }
    }
  }
}

function renderSection() {
  fitView();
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
  drawPoints();
}

function drawPoints() {
  const g = $("points"), labels = $("labels");
  g.innerHTML = ""; labels.innerHTML = "";
  const pts = points();
  if (!pts) return;
  const k = kf();
  const r = view.half * 0.028;
  pts.forEach((p, i) => {
    if (ui.drag && ui.drag.keyframe === ui.keyframe && ui.drag.index === i) p = ui.drag.value;
    const c = document.createElementNS(SVGNS, "circle");
    c.setAttribute("cx", p[0]); c.setAttribute("cy", p[1]); c.setAttribute("r", r);
    c.setAttribute("fill", modulusColour(modulusOf(k, i)));
    c.setAttribute("data-index", i);
    c.setAttribute("class", (i === ui.point ? "sel " : "") + (i === 0 ? "first" : ""));
    c.addEventListener("pointerdown", (e) => startDrag(e, i));
    g.appendChild(c);
    const t = document.createElementNS(SVGNS, "text");
    // labels sit on the inner side of their point, so none runs off the view
    const right = p[0] > 0.3 * view.half;
    t.setAttribute("x", p[0] + (right ? -r * 1.4 : r * 1.4)); t.setAttribute("y", -p[1] + (p[1] > 0 ? r * 3 : -r * 1.4));
    t.setAttribute("text-anchor", right ? "end" : "start");
    t.style.fontSize = `${view.half * 0.045}px`;
    t.textContent = pointLabel(k, i);
    labels.appendChild(t);
  });
}

function svgPoint(e) {
  const svg = $("section");
  const pt = svg.createSVGPoint();
  pt.x = e.clientX; pt.y = e.clientY;
  const q = pt.matrixTransform($("flip").getScreenCTM().inverse());
  return [q.x, q.y];
}

function startDrag(e, i) {
  e.preventDefault(); e.stopPropagation();
  ui.point = i;
  // the circles are redrawn whenever the server answers, so the drag is followed on
  // the window, and the dragged point drawn where the pointer is, not where the last answer was
  const path = [...kfPath(), "points", i];
  ui.drag = { keyframe: ui.keyframe, index: i, value: points()[i].slice(), group: newGroup() };
  const move = (ev) => {
    const [x, y] = svgPoint(ev);
    ui.drag.value = [round4(x), round4(y)];
    ui.drag.t0 = performance.now();
    drawPoints();
    dragCurve();
    edit([{ op: "set", path, value: ui.drag.value }], `move point ${i}`, { key: JSON.stringify(path), group: ui.drag.group });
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
$("curve-hit").addEventListener("pointerdown", (e) => {
  const sec = sectionOf(ui.keyframe), pts = points();
  if (!sec || !pts) return;
  const [x, y] = svgPoint(e);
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
  ui.point = at;
  edit(ops, `add point ${at}`);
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
  if ((e.key === "Delete" || e.key === "Backspace") && !["INPUT", "SELECT", "TEXTAREA"].includes(e.target.tagName)) deletePoint();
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
$("balloon").onchange = () => { ui.balloon = +$("balloon").value; ui.keyframe = 0; ui.point = null; view.set = false; render(); requestMesh(); };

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
  if (r.ok) { setState(r.data, false); requestMesh(); banner(message || ""); }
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
window.editorBusy = () => inFlight || queued.length > 0 || meshBusy || meshAgain || curveBusy;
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
    view3d.setMesh(r.data.balloons, true);
    if (r.data.timeline && ui.state && r.data.version === ui.state.version) {   // a burst its solve found
      ui.state.timeline = r.data.timeline;
      renderTracks();
    }
    ui.meshVersion = r.data.version + ":" + r.data.frame;
    ui.stats.meshes.push(performance.now() - t0);
    $("mesh-info").textContent = `mesh ${Math.round(performance.now() - t0)} ms`;
  }
  meshBusy = false;
  if (meshAgain) { meshAgain = false; requestMesh(); }
}
let pauseTimer = null;
$("frame").addEventListener("input", () => {
  ui.frame = +$("frame").value;
  $("frame-no").textContent = ui.frame;
  moveCursor();
  requestMesh();
  clearTimeout(pauseTimer);
  if ($("render-pause").checked) pauseTimer = setTimeout(renderFrame, 600);
});
const ACTION_COLOURS = { fill: "#8bc34a", puff: "#ef9a9a", squash: "#90caf9", twist: "#ce93d8", stretch: "#ffcc80", burst: "#e53935" };
function renderTracks() {
  const tl = ui.state.timeline;
  const svg = $("tracks");
  svg.innerHTML = "";
  if (!tl) return;
  $("frame").max = tl.frames;
  const x = (f) => ((f - 1) / Math.max(1, tl.frames - 1)) * 1000;
  const rows = Math.max(1, tl.tracks.length);
  tl.tracks.forEach((t, i) => {
    const y = (i * 40) / rows, h = 40 / rows - 1;
    const r = document.createElementNS(SVGNS, "rect");
    r.setAttribute("x", x(t.first)); r.setAttribute("width", Math.max(2, x(t.last) - x(t.first)));
    r.setAttribute("y", y); r.setAttribute("height", h);
    r.setAttribute("fill", ACTION_COLOURS[t.action] || "#bbb");
    svg.appendChild(r);
    const tx = document.createElementNS(SVGNS, "text");
    tx.setAttribute("x", x(t.first) + 3); tx.setAttribute("y", y + h - 2);
    tx.textContent = `${t.balloon} ${t.action} ${t.first}–${t.last}`;
    svg.appendChild(tx);
  });
  const cursor = document.createElementNS(SVGNS, "rect");
  cursor.setAttribute("id", "cursor");
  cursor.setAttribute("width", 2); cursor.setAttribute("y", 0); cursor.setAttribute("height", 40);
  cursor.setAttribute("fill", "#1565c0");
  svg.appendChild(cursor);
  moveCursor();
  for (const [id, f] of Object.entries(tl.bursts || {})) {
    if (f == null) continue;
    const l = document.createElementNS(SVGNS, "rect");
    l.setAttribute("x", x(f) - 1); l.setAttribute("width", 3); l.setAttribute("y", 0); l.setAttribute("height", 40);
    l.setAttribute("fill", "#b71c1c");
    l.setAttribute("class", "burst");
    svg.appendChild(l);
    const tx = document.createElementNS(SVGNS, "text");
    tx.setAttribute("x", x(f) + 4); tx.setAttribute("y", 10);
    tx.textContent = `${id} bursts at ${f}`;
    svg.appendChild(tx);
  }
}

function moveCursor() {
  const tl = ui.state && ui.state.timeline, c = $("cursor");
  if (tl && c) c.setAttribute("x", ((ui.frame - 1) / Math.max(1, tl.frames - 1)) * 1000 - 1);
}

async function renderFrame() {
  $("render-info").textContent = "rendering…";
  const t0 = performance.now();
  const r = await call("POST", "/api/render", { frame: ui.frame });
  if (!r.ok) { $("render-info").textContent = "render failed"; banner(r.data.error); return; }
  const img = $("png");
  await new Promise((res) => { img.onload = res; img.onerror = res; img.src = r.data.url; });
  const ms = Math.round(performance.now() - t0);
  ui.stats.render = ms;
  $("render-info").textContent = `frame ${r.data.frame}: ${ms} ms${r.data.cached ? " (unchanged, cached)" : ""}`;
}
$("render").onclick = renderFrame;

(async function start() {
  const r = await call("GET", "/api/state");
  if (!r.ok) { banner(`cannot load: ${r.status}`); return; }
  setState(r.data, false);
  await requestMesh();
  ui.ready = true;
  watchDisk();
})();
