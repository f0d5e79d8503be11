// The timeline: one row per track of the storyboard's `timeline` (as written in the text,
// so a draft with errors is still drawn), a ruler to scrub, and a form for the selected
// track. Everything about an action — its keys, their kinds, bounds, defaults and
// descriptions, its colour, what a new one needs — comes from the server's catalogue
// (/api/actions), which reads the storyboard's own declarations: nothing here knows an
// action by name. Edits go through editor.js's edit(), so each is one undoable step.
"use strict";

const TL = {
  catalogue: {},          // action -> {schema, defs, colour, doc, starters}
  order: [],              // the actions in declaration order
  drag: null,             // a track's ends being dragged: {index, mode, from, value, x, group}
  rowH: 18, rulerH: 18, labelW: 132, pad: 10,
};

async function loadCatalogue() {
  const r = await call("GET", "/api/actions");
  if (!r.ok) return;
  TL.catalogue = {};
  TL.order = r.data.actions.map((a) => a.action);
  for (const a of r.data.actions) TL.catalogue[a.action] = a;
  fillActionChoice();
  renderTracks();
}

const trackValues = () => (Array.isArray((ui.state.values || {}).timeline) ? ui.state.values.timeline : []);
const trackPath = (i) => ["timeline", i];
const balloonIds = () => (((ui.state.values || {}).balloons) || []).map((b) => b.id);

// [first, last] of a track as written (a one-frame track: its frame); null when unreadable
function span(t, i) {
  if (ui.trackDrag && ui.trackDrag.index === i) return ui.trackDrag.value;
  if (Array.isArray(t.frames) && t.frames.length === 2 && t.frames.every(Number.isFinite)) return t.frames;
  if (Number.isFinite(t.frame)) return [t.frame, t.frame];
  return null;
}
const oneFrame = (t) => !Array.isArray(t.frames) && "frame" in t;
const trackName = (t) => `${Array.isArray(t.balloons) ? t.balloons.join(" + ") : t.balloon} · ${t.action}`;

function geometry() {
  const svg = $("tracks"), tl = ui.state.timeline;
  const frames = (tl && tl.frames) || ((ui.state.values || {}).output || {}).frames || 1;
  const W = Math.max(200, svg.clientWidth || 800);
  // frame f is the cell [x(f) - per/2, x(f) + per/2]
  const per = (W - TL.pad - TL.labelW) / Math.max(1, frames);
  const x0 = TL.labelW + per / 2;
  return { W, frames, per, x: (f) => x0 + (f - 1) * per, frameAt: (px) => Math.round((px - x0) / per) + 1 };
}

function el(name, attrs, parent) {
  const e = document.createElementNS(SVGNS, name);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

function renderTracks() {
  if (!ui.state) return;
  const svg = $("tracks");
  const g = geometry(), tracks = trackValues();
  const H = TL.rulerH + Math.max(1, tracks.length) * TL.rowH + 2;
  svg.setAttribute("viewBox", `0 0 ${g.W} ${H}`);
  svg.setAttribute("height", H);
  svg.innerHTML = "";
  $("frame").max = g.frames;
  // the ruler: frame numbers at a 1-2-5 step, drag on it to scrub
  const ruler = el("rect", { x: 0, y: 0, width: g.W, height: TL.rulerH, class: "ruler" }, svg);
  ruler.addEventListener("pointerdown", scrub);
  const step = niceStep(Math.max(1, 48 / g.per));
  for (let f = 1; f <= g.frames; f += (f === 1 && step > 1 ? step - 1 : step)) {
    el("line", { x1: g.x(f), x2: g.x(f), y1: TL.rulerH - 5, y2: H, class: "tick" }, svg);
    if (g.x(f) + 24 < g.W) el("text", { x: g.x(f) + 2, y: TL.rulerH - 6, class: "tick" }, svg).textContent = f;
  }
  const bad = new Set(ui.state.problems.map((p) => (/^timeline\[(\d+)\]/.exec(p.path) || [])[1]).filter(Boolean).map(Number));
  tracks.forEach((t, i) => {
    const y = TL.rulerH + i * TL.rowH;
    const row = el("rect", { x: 0, y, width: g.W, height: TL.rowH, class: "row" + (i === ui.track ? " sel" : "") }, svg);
    row.addEventListener("pointerdown", (e) => { selectTrack(i); scrub(e); });
    const name = el("text", { x: 6, y: y + TL.rowH - 5, class: "name" + (bad.has(i) ? " bad" : "") }, svg);
    name.textContent = trackName(t);
    name.addEventListener("pointerdown", () => selectTrack(i));
    const s = span(t, i);
    if (!s) return;
    const colour = (TL.catalogue[t.action] || {}).colour || "#bbb";
    const [a, b] = s, left = g.x(a) - g.per / 2, right = g.x(b) + g.per / 2;    // frames are cells
    const cls = (i === ui.track ? " sel" : "") + (bad.has(i) ? " bad" : "");
    if (oneFrame(t)) {                                  // a burst: one frame, a diamond to drag
      const d = el("path", { d: `M${g.x(a)} ${y + 2} l6 ${TL.rowH / 2 - 2} l-6 ${TL.rowH / 2 - 2} l-6 ${-(TL.rowH / 2 - 2)} Z`,
                            fill: colour, class: "bar" + cls, "data-track": i, "data-part": "frame" }, svg);
      d.addEventListener("pointerdown", (e) => startTrackDrag(e, i, "frame"));
      return;
    }
    const w = Math.max(6, right - left);
    const bar = el("rect", { x: left, y: y + 2, width: w, height: TL.rowH - 4, rx: 3, fill: colour,
                             class: "bar" + cls, "data-track": i, "data-part": "move" }, svg);
    bar.addEventListener("pointerdown", (e) => startTrackDrag(e, i, "move"));
    el("text", { x: left + 4, y: y + TL.rowH - 6, class: "span" }, svg).textContent = `${a}–${b}`;
    for (const [part, x] of [["first", left], ["last", left + w]]) {
      const h = el("rect", { x: x - 4, y: y + 2, width: 8, height: TL.rowH - 4, class: "handle",
                             "data-track": i, "data-part": part }, svg);
      h.addEventListener("pointerdown", (e) => startTrackDrag(e, i, part));
    }
  });
  for (const [id, f] of Object.entries((ui.state.timeline || {}).bursts || {})) {
    if (f == null) continue;
    el("rect", { x: g.x(f) - 1, y: 0, width: 3, height: H, fill: "#b71c1c", class: "burst" }, svg);
    el("text", { x: g.x(f) + 4, y: 11, class: "burst" }, svg).textContent = `${id} bursts at ${f}`;
  }
  el("rect", { id: "cursor", x: g.x(ui.frame) - 1, y: 0, width: 2, height: H, fill: "#1565c0" }, svg);
  renderTrackForm();
  renderTube();
}

function moveCursor() {
  const c = $("cursor");
  if (c && ui.state) c.setAttribute("x", geometry().x(ui.frame) - 1);
  if (ui.state) renderTube();
}

// the ruler and the rows' background: press and drag to move the frame
function scrub(e) {
  const svg = $("tracks");
  const to = (ev) => {
    const r = svg.getBoundingClientRect(), g = geometry();
    const f = Math.max(1, Math.min(g.frames, g.frameAt((ev.clientX - r.left) * (g.W / r.width))));
    if (f !== ui.frame) setFrame(f);
  };
  to(e);
  follow(to);
}

// follow a press until it is let go: move(ev) at every move, then done()
function follow(move, done) {
  const up = () => {
    window.removeEventListener("pointermove", move);
    window.removeEventListener("pointerup", up);
    if (done) done();
  };
  window.addEventListener("pointermove", move);
  window.addEventListener("pointerup", up);
}

function selectTrack(i) {
  ui.track = i;
  ui.selected = "track";
  renderTracks();
}

// drag a track's first or last frame, or the whole track, or a one-frame track's frame;
// every move is an edit of the draft (the loader says at once if tracks now overlap)
function startTrackDrag(e, i, mode) {
  e.preventDefault(); e.stopPropagation();
  selectTrack(i);
  const t = trackValues()[i], from = span(t, i);
  if (!from) return;
  const svg = $("tracks"), group = newGroup();
  const drag = { index: i, mode, from: from.slice(), value: from.slice(), x: e.clientX };
  ui.trackDrag = drag;
  const move = (ev) => {
    const r = svg.getBoundingClientRect(), g = geometry();
    const df = Math.round(((ev.clientX - drag.x) * (g.W / r.width)) / g.per);
    let [a, b] = drag.from;
    if (mode === "first") a = Math.max(1, Math.min(b, a + df));
    else if (mode === "last") b = Math.min(g.frames, Math.max(a, b + df));
    else {
      const d = Math.max(1 - a, Math.min(g.frames - b, df));
      a += d; b += d;
    }
    if (a === drag.value[0] && b === drag.value[1]) return;
    drag.value = [a, b];
    renderTracks();
    const path = [...trackPath(i), mode === "frame" ? "frame" : "frames"];
    const value = mode === "frame" ? a : [a, b];
    const what = mode === "move" || mode === "frame" ? "move" : `drag the ${mode} frame of`;
    edit([{ op: "set", path, value }], `${what} track ${i} (${t.action})`, { key: JSON.stringify(path), group });
  };
  follow(move, () => { ui.trackDrag = null; renderTracks(); });
}

// --- the selected track's form, made from its action's schema ---------------------------

function resolve(schema, defs) {
  if (schema && schema.$ref) return defs[schema.$ref.split("/").pop()] || {};
  return schema || {};
}
function nullable(schema) {
  const alt = (schema.anyOf || []).filter((s) => s.type !== "null");
  return alt.length === 1 && schema.anyOf.length === 2 ? { inner: alt[0] } : null;
}

function renderTrackForm() {
  const form = $("track-form"), tracks = trackValues();
  $("track-del").disabled = !tracks[ui.track];      // (a track being added is selected before it exists)
  if (document.activeElement && form.contains(document.activeElement) && form.dataset.track === String(ui.track)) {
    return;                                          // not while a field of it is being typed in
  }
  form.innerHTML = "";
  form.dataset.track = String(ui.track);
  const t = tracks[ui.track];
  if (!t) { $("track-title").textContent = "click a track to edit it; drag its ends or its bar"; return; }
  const entry = TL.catalogue[t.action];
  $("track-title").textContent = `track ${ui.track}: ${trackName(t)}`;
  $("track-title").title = entry ? entry.doc : "";
  if (!entry) return;
  for (const [key, schema] of Object.entries(entry.schema.properties)) {
    if (key === "action") continue;
    addField(form, [key], schema, entry.defs, t[key], key in t);
  }
}

// one key's field(s); path: the key path inside the track
function addField(form, path, schema, defs, value, written) {
  const key = path[path.length - 1];
  const s = resolve(schema, defs);
  const label = document.createElement("label");
  label.className = "field" + (written ? "" : " default");
  label.title = (schema.description || s.description || "") + (written ? "" : "  (not written: the default)");
  label.append(key);                                  // (inside a section's box, its own name)
  const shown = written ? value : s.default ?? schema.default;
  const change = (v) => {
    edit([{ op: "set", path: [...trackPath(ui.track), ...path], value: v }], `${path.join(".")} of track ${ui.track}`);
  };
  if (s.type === "object" && s.properties) {          // a section (the squash's finger): its keys
    const box = document.createElement("fieldset");
    const legend = document.createElement("legend");
    legend.textContent = key;
    legend.title = label.title;
    box.appendChild(legend);
    const v = value && typeof value === "object" ? value : {};
    for (const [k, sub] of Object.entries(s.properties)) addField(box, [...path, k], sub, defs, v[k], written && k in v);
    form.appendChild(box);
    return;
  }
  const opt = nullable(s);
  const base = opt ? resolve(opt.inner, defs) : s;
  if (key === "balloon" || (base.type === "array" && base.items && base.items.type === "string")) {
    const many = base.type === "array";
    const current = many ? (Array.isArray(shown) ? shown : []) : [shown];
    const n = many ? base.minItems || current.length : 1;
    for (let j = 0; j < n; j++) {
      const sel = document.createElement("select");
      for (const id of balloonIds()) sel.add(new Option(id, id));
      sel.value = current[j] ?? "";
      sel.onchange = () => {
        if (!many) return change(sel.value);
        const list = current.slice(); list[j] = sel.value; change(list);
      };
      label.appendChild(sel);
    }
  } else if (base.enum) {
    const sel = document.createElement("select");
    for (const c of base.enum) sel.add(new Option(c, c));
    sel.value = shown ?? "";
    sel.onchange = () => change(sel.value);
    label.appendChild(sel);
  } else if (base.type === "boolean") {
    const box = document.createElement("input");
    box.type = "checkbox";
    box.checked = !!shown;
    box.onchange = () => change(box.checked);
    label.appendChild(box);
  } else if (base.type === "array" && base.items && ["number", "integer"].includes(base.items.type)) {
    const n = base.minItems || (Array.isArray(shown) ? shown.length : 2);
    const list = Array.isArray(shown) ? shown.slice() : Array(n).fill(0);
    for (let j = 0; j < n; j++) {
      if (j) label.append(n === 2 ? " → " : " ");
      const inp = numberInput(base.items, list[j]);
      inp.dataset.index = j;
      inp.onchange = () => {
        const v = readNumber(inp, base.items);
        if (v === null) return;
        const next = list.slice(); next[j] = v; change(next);
      };
      label.appendChild(inp);
    }
  } else if (["number", "integer"].includes(base.type)) {
    const inp = numberInput(base, shown);
    if (opt) inp.placeholder = "none";
    inp.onchange = () => {
      if (opt && inp.value.trim() === "") return change(null);
      const v = readNumber(inp, base);
      if (v !== null) change(v);
    };
    label.appendChild(inp);
  } else {
    const inp = document.createElement("input");
    inp.value = shown ?? "";
    inp.onchange = () => change(inp.value);
    label.appendChild(inp);
  }
  form.appendChild(label);
}

function numberInput(s, value) {
  const inp = document.createElement("input");
  inp.type = "number";
  inp.step = s.type === "integer" ? "1" : "any";
  if (Number.isFinite(s.minimum)) inp.min = s.minimum;
  if (Number.isFinite(s.maximum) && s.maximum < 1e6) inp.max = s.maximum;
  show(inp, value ?? "");
  return inp;
}
function readNumber(inp, s) {
  const v = parseFloat(inp.value);
  if (!Number.isFinite(v)) return null;
  return s.type === "integer" ? Math.round(v) : v;
}

// --- adding and removing tracks ------------------------------------------------------------

function fillActionChoice() {
  const sel = $("track-action"), id = balloonIds()[ui.balloon];
  const keep = sel.value;
  sel.innerHTML = "";
  for (const action of TL.order) {
    const entry = TL.catalogue[action];
    const o = new Option(action, action);
    o.title = entry.doc;
    o.disabled = !(id in entry.starters);
    if (o.disabled) o.title += "  (not for this balloon)";
    sel.add(o);
  }
  if (keep && !sel.querySelector(`option[value="${keep}"]:disabled`)) sel.value = keep;
  if (!sel.value || sel.selectedOptions[0].disabled) {
    const first = [...sel.options].find((o) => !o.disabled);
    if (first) sel.value = first.value;
  }
}

$("track-add").onclick = async () => {
  await loadCatalogue();                               // the starters of the draft as it is now
  const action = $("track-action").value, entry = TL.catalogue[action];
  const id = balloonIds()[ui.balloon];
  if (!entry || !(id in entry.starters)) return;
  const g = geometry();
  const props = entry.schema.properties;
  const track = {};
  if ("balloon" in props) track.balloon = id;
  track.action = action;
  const starter = entry.starters[id];
  if ("balloons" in starter) track.balloons = starter.balloons;
  if ("frames" in props) track.frames = [ui.frame, Math.min(g.frames, ui.frame + Math.max(1, Math.round(g.frames / 4)))];
  if ("frame" in props) track.frame = ui.frame;
  for (const [k, v] of Object.entries(starter)) if (!(k in track)) track[k] = v;
  const n = trackValues().length;
  const op = Array.isArray((ui.state.values || {}).timeline)
    ? { op: "insert", path: ["timeline", n], value: track }
    : { op: "set", path: ["timeline"], value: [track] };
  ui.track = n;
  ui.selected = "track";
  edit([op], `add a ${action} track`);
};

function deleteTrack() {
  if (ui.track === null) return;
  const t = trackValues()[ui.track];
  edit([{ op: "delete", path: trackPath(ui.track) }], `delete track ${ui.track} (${t ? t.action : "?"})`);
  ui.track = null;
}
$("track-del").onclick = deleteTrack;
window.addEventListener("resize", () => renderTracks());

// --- a modelling balloon's tube: its joints, bubbles and locks at the frame ------------------
// One band per modelling balloon, the tube laid out from the neck (left) to its end, as the
// server schedules its twists (api.twists: the solve's own rule for which joints a lock's
// numbers mean): a joint is a tick (dashed before its twist, orange while pinched, numbered
// from the neck once shut), a lock an arc between the two joints it brings together, each
// bubble's pressure under it when the frame's chambers are at hand. Click a joint or a lock
// to select its track; drag a joint to move its twist along the tube (its `at`).
const TUBE = { bandH: 58, drag: null };

function tubeGeometry(m) {
  const svg = $("tube"), W = Math.max(200, svg.clientWidth || 800);
  const far = Math.max(m.length, ...m.joints.map((j) => j.at * 1.05));
  const span = W - TL.pad - TL.labelW;
  return { W, far, x: (a) => TL.labelW + (a / far) * span, at: (px) => ((px - TL.labelW) / span) * far };
}

// the joint's state at frame f, and whether it parts the gas (sealed) then
function jointState(j, f) {
  if (f < j.first) return { cls: "ahead", sealed: false };
  if (j.open !== null && f >= j.open) return { cls: "open", sealed: false };
  if (j.shut === null || f < j.shut) return { cls: "pinching", sealed: true };
  return { cls: "shut", sealed: true };
}

function renderTube() {
  const svg = $("tube"), tl = ui.state && ui.state.timeline;
  const models = (tl && tl.modelling) || [];
  $("tube-box").hidden = models.length === 0;
  if (!models.length) { svg.innerHTML = ""; return; }
  const H = models.length * TUBE.bandH;
  const W = Math.max(200, svg.clientWidth || 800);
  svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
  svg.setAttribute("height", H);
  svg.innerHTML = "";
  const f = ui.frame;
  models.forEach((m, b) => {
    const y0 = b * TUBE.bandH, g = tubeGeometry(m), mid = y0 + 35, half = 5;
    const joints = m.joints.map((j) => ({ ...j, at: TUBE.drag && TUBE.drag.track === j.track ? TUBE.drag.at : j.at }));
    const states = joints.map((j) => jointState(j, f));
    const values = ((ui.state.values || {}).balloons || []).find((v) => v.id === m.balloon) || {};
    const rgb = (((values.material || {}).color) || [0.8, 0.2, 0.2]).map((c) => Math.round(255 * Math.min(1, Math.max(0, c))));
    el("text", { x: 6, y: y0 + 16, class: "name" }, svg).textContent = `${m.balloon} · tube`;
    const shut = joints.filter((j, k) => states[k].cls === "shut").sort((p, q) => p.at - q.at);
    el("text", { x: 6, y: y0 + 30 }, svg).textContent = `frame ${f}: ${shut.length} twist${shut.length === 1 ? "" : "s"} shut`;
    // the bubbles: the gas parted at the sealed joints, each chamber's pressure under it
    const cuts = joints.filter((j, k) => states[k].sealed).map((j) => j.at).sort((p, q) => p - q);
    const ends = [0, ...cuts, g.far];
    const chambers = ui.chambers && ui.chambers.frame === f ? ui.chambers.by[m.balloon] : null;
    const known = Array.isArray(chambers) && chambers.length === ends.length - 1;
    for (let k = 0; k + 1 < ends.length; k++) {
      const a = g.x(ends[k]), z = g.x(ends[k + 1]);
      const alpha = cuts.length ? 0.35 + 0.4 * ((k + 1) % 2) : 0.35;
      el("rect", { x: a, y: mid - half, width: Math.max(1, z - a), height: 2 * half, rx: half,
                   fill: `rgba(${rgb.join(",")},${alpha})`, class: "skin" }, svg);
      if (known && z - a > 30) {
        el("text", { x: (a + z) / 2, y: mid + half + 12, "text-anchor": "middle", class: "pressure" }, svg).textContent =
          `${sig(chambers[k].pressure, 3)}`;
      }
    }
    if (known) el("text", { x: 6, y: y0 + 52 }, svg).textContent = "pressure per bubble";
    el("text", { x: g.x(0), y: mid - half - 3 }, svg).textContent = "neck";
    el("text", { x: g.x(g.far), y: mid - half - 3, "text-anchor": "end" }, svg).textContent = `${sig(m.length, 3)} (tip)`;
    // the locks: an arc over the tube between the joints each brings together
    for (const lock of m.locks) {
      const sel = lock.track === ui.track ? " sel" : "";
      if (!lock.pair) {
        el("text", { x: 6, y: y0 + 52, class: "bad" }, svg).textContent =
          `lock [${lock.joints.join(", ")}]: ${lock.shut} shut`;
        continue;
      }
      const [a, z] = lock.pair.map((k) => g.x(joints[k].at));
      const cls = f < lock.first ? " ahead" : f < lock.last ? " locking" : "";
      const colour = (TL.catalogue.lock || {}).colour || "#9fa8da";
      const arc = el("path", { d: `M${a} ${mid - half} C${a} ${y0 + 6} ${z} ${y0 + 6} ${z} ${mid - half}`,
                               stroke: colour, class: "lock" + cls + sel, "data-track": lock.track }, svg);
      arc.addEventListener("pointerdown", (e) => { e.preventDefault(); selectTrack(lock.track); });
      el("title", {}, arc).textContent = `lock [${lock.joints.join(", ")}], frames ${lock.first}–${lock.last}`
        + (lock.turned ? `; its loop turned across the chain, frames ${lock.turned[0]}–${lock.turned[1]}` : "");
    }
    // the joints: numbered from the neck among those shut
    joints.forEach((j, k) => {
      const x = g.x(j.at), st = states[k], sel = j.track === ui.track ? " sel" : "";
      el("line", { x1: x, x2: x, y1: mid - half - 4, y2: mid + half + 2, class: `joint ${st.cls}${sel}`,
                   "data-track": j.track }, svg);
      const n = shut.indexOf(j);
      if (n >= 0) el("text", { x: x + 3, y: mid - half - 3, class: "number" }, svg).textContent = String(n + 1);
      const grip = el("rect", { x: x - 5, y: mid - half - 8, width: 10, height: 2 * half + 12, class: "grip",
                                "data-track": j.track }, svg);
      el("title", {}, grip).textContent = `bubble at ${j.at} (track ${j.track}, frames ${j.first}–${j.last}, `
        + `${j.turns} turns${j.shut === null ? ": too few to hold" : ""}); drag to move it along the tube`;
      grip.addEventListener("pointerdown", (e) => startJointDrag(e, m, j.track, j.at));
    });
  });
}

// drag a joint along the tube: every move is an edit of its bubble's `at` (one undoable step)
function startJointDrag(e, m, track, at) {
  e.preventDefault(); e.stopPropagation();
  selectTrack(track);
  const svg = $("tube"), group = newGroup(), x0 = e.clientX;
  TUBE.drag = { track, at };
  const move = (ev) => {
    const r = svg.getBoundingClientRect(), g = tubeGeometry(m);
    const px = g.x(at) + (ev.clientX - x0) * (g.W / r.width);
    const next = Math.round(Math.min(g.far, Math.max(1e-3, g.at(px))) * 1000) / 1000;
    if (next === TUBE.drag.at) return;
    TUBE.drag.at = next;
    renderTube();
    const path = [...trackPath(track), "at"];
    edit([{ op: "set", path, value: next }], `move the twist of track ${track}`, { key: JSON.stringify(path), group });
  };
  follow(move, () => { TUBE.drag = null; renderTube(); });
}
