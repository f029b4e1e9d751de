// calibd's web page: one tab per camera; the live picture (MJPEG from
// /api/live), the gate's last decision and the guidance, the heat maps, the
// accepted views and the operator's commands. One tab per rig (hash
// "#rig:NAME"): its cameras' live pictures side by side, each with the kept
// instants' boards and the board's outline where to hold it next, and the rig's
// progress. Plain JS, no libraries: everything it needs comes from calibd itself.
"use strict";

const state = {
  camera: null,        // the selected camera's name
  rig: null,           // or the selected rig's
  status: null,        // its entry of the last /api/status
  decisions: null,     // its decision counters at the previous poll
  lastDecision: "",
  viewsKey: "",        // what the thumbnails were drawn from
  yamlKnown: false,
};

const $ = (id) => document.getElementById(id);
const fmt = (x, digits = 2) => (typeof x === "number" && isFinite(x) ? x.toFixed(digits) : "–");
const svgNS = "http://www.w3.org/2000/svg";

function el(tag, attrs = {}, text) {
  const e = tag.startsWith("svg:") ? document.createElementNS(svgNS, tag.slice(4)) : document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

async function api(path, options) {
  const r = await fetch(path, Object.assign({ cache: "no-store", credentials: "same-origin" }, options));
  let body = null;
  try { body = await r.json(); } catch (e) { body = null; }
  return { status: r.status, body };
}

async function command(cmd, args = {}) {
  const req = Object.assign({ cmd, camera: state.camera }, args);
  $("message").textContent = cmd + "…";
  const r = await api("/api/command", {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(req),
  });
  const ok = r.body && r.body.ok;
  const why = r.body && r.body.error ? r.body.error.message : "HTTP " + r.status;
  $("message").textContent = ok ? cmd + ": ok" + (r.body.written ? " (" + r.body.written + ")" : "") : cmd + ": " + why;
  if (ok && cmd === "save") state.yamlKnown = false;
  state.viewsKey = "";
  poll();
  return r;
}

// The image size the detections are in (the live picture is downscaled).
function imageSize(cam) {
  const c = cam.calibration;
  if (c && c.image_width) return [c.image_width, c.image_height];
  if (state.imageSize) return state.imageSize;
  const img = $("live");
  return img.naturalWidth ? [img.naturalWidth, img.naturalHeight] : [640, 480];
}

function renderTabs(cameras, rigs) {
  const nav = $("tabs");
  const names = cameras.map((c) => c.name), rigNames = rigs.map((r) => r.name);
  const key = names.join(",") + "|" + rigNames.join(",");
  if (nav.dataset.names !== key) {
    nav.dataset.names = key;
    nav.replaceChildren(...names.map((n) => {
      const b = el("button", { "data-camera": n }, n);
      b.onclick = () => { location.hash = encodeURIComponent(n); select(n); };
      return b;
    }), ...rigNames.map((n) => {
      const b = el("button", { "data-rig": n, class: "rig-tab" }, "rig " + n);
      b.onclick = () => { location.hash = "rig:" + encodeURIComponent(n); selectRig(n); };
      return b;
    }));
  }
  for (const b of nav.children)
    b.classList.toggle("active", b.dataset.rig !== undefined ? b.dataset.rig === state.rig : b.dataset.camera === state.camera);
}

// The hash names a camera, or a rig as "rig:NAME".
function route(hash, cameras, rigs) {
  if (hash.startsWith("rig:") && rigs.some((r) => r.name === hash.slice(4))) {
    selectRig(hash.slice(4));
  } else if (state.rig && !rigs.some((r) => r.name === state.rig)) {
    select((cameras[0] || {}).name);
  } else if (!state.rig && (!state.camera || !cameras.some((c) => c.name === state.camera))) {
    select((cameras.find((c) => c.name === hash) || cameras[0] || {}).name);
  }
}

function selectRig(name) {
  if (state.rig === name) return;
  state.rig = name;
  state.camera = null;
  $("live").removeAttribute("src"); // its stream ends; the rig's pictures stream instead
  $("camera").hidden = true;
  $("rig").hidden = false;
  $("empty").hidden = true;
}

function select(name) {
  if (state.camera === name && !state.rig) return;
  if (state.rig) {
    state.rig = null;
    $("rig").hidden = true;
    $("rig-cameras").replaceChildren(); // their streams end
    $("rig-cameras").dataset.rig = "";
  }
  state.camera = name;
  state.decisions = null;
  state.viewsKey = "";
  state.yamlKnown = false;
  state.imageSize = null;
  $("live").src = "/api/live?camera=" + encodeURIComponent(name);
  $("report-link").href = "/api/report.png?camera=" + encodeURIComponent(name);
  $("camera").hidden = false;
  $("empty").hidden = true;
}

// Why the last frame was refused or accepted: `last_frame` when calibd reports
// it, else the decision counter that moved since the previous poll.
function renderDecision(cam) {
  const lf = cam.last_frame;
  let text = "";
  if (lf && typeof lf === "object") {
    text = "frame " + lf.sequence + ": " + (lf.found ? "board found" : "no board") + (lf.decision ? " — " + lf.decision : "");
  } else if (cam.decisions) {
    const prev = state.decisions || {};
    const moved = Object.keys(cam.decisions).filter((k) => cam.decisions[k] !== (prev[k] || 0));
    if (moved.length) state.lastDecision = moved.join(", ");
    text = state.lastDecision ? "last frames: " + state.lastDecision : "";
  }
  state.decisions = Object.assign({}, cam.decisions || {});
  $("decision").textContent = text;
  const refused = /refus|moving|duplicate|partial|no board|timeout|off-grid|blur/i.test(text);
  $("decision").className = "decision " + (refused ? "refused" : "accepted");
}

function renderGuidance(cam) {
  const a = cam.assessment || {};
  const g = a.guidance || null;
  const overlay = $("overlay");
  const [w, h] = imageSize(cam);
  overlay.setAttribute("viewBox", "0 0 " + w + " " + h);
  overlay.replaceChildren();
  if (!g) {
    $("guidance").textContent = typeof cam.guidance === "string" ? cam.guidance : (a.done ? "done" : "");
    return;
  }
  let text = g.text || "";
  const tilt = g.tilt_deg || {};
  if (typeof g.distance_m === "number") text += " (≈" + fmt(g.distance_m, 2) + " m, tilt x " + fmt(tilt.about_x, 0) + "°, y " + fmt(tilt.about_y, 0) + "°)";
  $("guidance").textContent = text;
  if (Array.isArray(g.outline_px) && g.outline_px.length === 4) {
    overlay.append(el("svg:polygon", { points: g.outline_px.map((p) => p.join(",")).join(" "), class: "outline" }));
  } else if (Array.isArray(g.target_px)) {
    const [x, y] = g.target_px, r = Math.min(w, h) / 10;
    overlay.append(el("svg:circle", { cx: x, cy: y, r, class: "target" }));
  }
}

// A grid of numbers as coloured cells; `max` maps to the hottest colour.
function heatMap(canvas, rows, max, label) {
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (!rows.length) return;
  const cw = canvas.width / rows[0].length, ch = canvas.height / rows.length;
  rows.forEach((row, r) => row.forEach((v, c) => {
    const t = max > 0 ? Math.min(1, v / max) : 0;
    ctx.fillStyle = "hsl(" + (220 - 220 * t) + ",70%," + (20 + 35 * t) + "%)";
    ctx.fillRect(c * cw, r * ch, cw - 1, ch - 1);
    if (label && rows.length <= 12) {
      ctx.fillStyle = "#fff"; ctx.font = "9px sans-serif";
      ctx.fillText(label(v), c * cw + 2, r * ch + 10);
    }
  }));
}

function renderMaps(cam) {
  const a = cam.assessment || {};
  const grid = (a.coverage || {}).grid;
  if (grid && Array.isArray(grid.counts)) {
    const rows = [];
    for (let r = 0; r < grid.rows; r++) rows.push(grid.counts.slice(r * grid.cols, (r + 1) * grid.cols));
    heatMap($("coverage"), rows, Math.max(1, ...grid.counts), (v) => String(v));
  } else {
    heatMap($("coverage"), [], 1);
  }
  const u = a.uncertainty || cam.uncertainty || {};
  if (Array.isArray(u.values) && u.values.length) {
    heatMap($("uncertainty"), u.values, Math.max(...u.values.flat()), null);
    $("uncertainty-note").textContent = "worst " + fmt(u.worst_px) + " px";
  } else {
    heatMap($("uncertainty"), [], 1);
    $("uncertainty-note").textContent = u.valid ? "worst " + fmt(u.worst_px) + " px at (" + (u.worst_at || []).map((x) => fmt(x, 0)).join(", ") + "), mean " + fmt(u.mean_px) + " px" : "no calibration yet";
  }
  const cells = grid ? grid.cols * grid.rows : 0;
  const occupied = (a.coverage || {}).occupied || 0;
  const pct = a.done ? 100 : cells ? Math.round((100 * occupied) / cells) : 0;
  $("progress-bar").style.width = pct + "%";
  const missing = Array.isArray(a.missing) ? a.missing : cam.missing || [];
  $("progress-text").textContent = a.done ? "done: " + (a.stop_reason || "the stop rule is met") : "coverage " + pct + "%" + (missing.length ? " · still missing: " + missing.join("; ") : "");
}

function renderCalibration(cam) {
  const c = cam.calibration;
  const t = $("calibration");
  if (!c) { t.replaceChildren(el("tr", {}, "no calibration yet")); $("download").replaceChildren(); return; }
  const K = c.camera_matrix || [[]], sd = c.stddev || {};
  const rows = [["fx", K[0][0], sd.fx], ["fy", K[1] ? K[1][1] : NaN, sd.fy], ["cx", K[0][2], sd.cx], ["cy", K[1] ? K[1][2] : NaN, sd.cy]];
  (c.distortion_names || []).forEach((n, i) => rows.push([n, (c.distortion || [])[i], sd[n]]));
  t.replaceChildren(...rows.map(([n, v, s]) => {
    const tr = el("tr");
    tr.append(el("th", {}, n), el("td", {}, fmt(v, Math.abs(v) < 10 ? 5 : 2)), el("td", {}, "± " + fmt(s, Math.abs(v) < 10 ? 5 : 2)));
    return tr;
  }), el("tr", {}, "rms " + fmt(c.rms, 3) + " px over " + (c.views || []).length + " views (" + (c.model || "") + ")"));
  checkYaml();
}

async function checkYaml() {
  if (state.yamlKnown) return;
  state.yamlKnown = true;
  const url = "/api/calibration.yaml?camera=" + encodeURIComponent(state.camera);
  const r = await fetch(url, { method: "HEAD", cache: "no-store" });
  $("download").replaceChildren(r.ok ? el("a", { href: url, download: state.camera + ".yaml", id: "yaml-link" }, "download the saved YAML") : el("span", { class: "muted" }, "not saved yet"));
}

// One view as SVG: the image frame, the view's corners and the board's outline.
function thumbnail(view, size, rms) {
  const [w, h] = view.image_size || size;
  const svg = el("svg:svg", { viewBox: "0 0 " + w + " " + h, class: "thumb-svg" });
  svg.append(el("svg:rect", { x: 0, y: 0, width: w, height: h, class: "imgframe" }));
  const pts = view.points || [];
  const r = Math.max(w, h) / 160;
  for (const [x, y] of pts) svg.append(el("svg:circle", { cx: x, cy: y, r, class: "corner" }));
  const box = el("div", { class: "thumb", "data-view": view.id });
  box.append(svg, el("div", { class: "caption" }, "#" + view.id + " " + (view.frame || "") + " · rms " + fmt(rms, 3) + " px"));
  const b = el("button", { class: "discard", "data-view": view.id }, "discard");
  b.onclick = () => command("discard", { view: view.id });
  box.append(b);
  return box;
}

async function renderViews(cam) {
  const c = cam.calibration || {};
  const key = state.camera + "|" + cam.views + "|" + (c.rms || "");
  if (key === state.viewsKey) return;
  state.viewsKey = key;
  const r = await api("/api/views?camera=" + encodeURIComponent(state.camera));
  if (!r.body || !r.body.ok) return;
  const perView = {};
  for (const p of c.per_view_rms || []) perView[p.view] = p.rms;
  const views = r.body.views || [];
  if (views.length && views[0].image_size) state.imageSize = views[0].image_size;
  $("thumbs").replaceChildren(...views.map((v) => thumbnail(v, imageSize(cam), typeof v.rms === "number" ? v.rms : perView[v.frame])));
}

// The rotation of R (rows of a rotation matrix) in degrees.
function rotationDeg(R) {
  if (!Array.isArray(R) || R.length !== 3) return NaN;
  const c = (R[0][0] + R[1][1] + R[2][2] - 1) / 2;
  return (Math.acos(Math.max(-1, Math.min(1, c))) * 180) / Math.PI;
}

function polygon(points, cls) {
  return el("svg:polygon", { points: points.map((p) => p.join(",")).join(" "), class: cls });
}

// The cameras side by side, built once per rig (their live streams go on across
// polls); each poll redraws the overlays: the kept instants' boards and the target.
function renderRigCameras(rig) {
  const box = $("rig-cameras"), cams = rig.cameras || [];
  const key = rig.name + "|" + cams.map((c) => c.name).join(",");
  if (box.dataset.rig !== key) {
    box.dataset.rig = key;
    box.replaceChildren(...cams.map((c) => {
      const fig = el("figure", { class: "rig-camera", "data-camera": c.name });
      const frame = el("div", { class: "frame" });
      frame.append(el("img", { src: "/api/live?camera=" + encodeURIComponent(c.name), alt: c.name + " live picture" }),
        el("svg:svg", { preserveAspectRatio: "none", class: "rig-overlay" }));
      fig.append(frame, el("figcaption", {}, c.name));
      return fig;
    }));
  }
  cams.forEach((c, i) => {
    const fig = box.children[i];
    const img = fig.querySelector("img"), svg = fig.querySelector("svg");
    const [w, h] = c.image_size || (img.naturalWidth ? [img.naturalWidth, img.naturalHeight] : [640, 480]);
    svg.setAttribute("viewBox", "0 0 " + w + " " + h);
    const shapes = (c.kept_outlines_px || []).filter((o) => o.length >= 3).map((o) => polygon(o, "kept"));
    if (Array.isArray(c.target_outline_px) && c.target_outline_px.length === 4) shapes.push(polygon(c.target_outline_px, "outline"));
    svg.replaceChildren(...shapes);
    const pose = !c.posed ? "not placed yet" : i === 0 ? "the reference" :
      fmt(c.baseline_m * 1000, 1) + " mm, " + fmt(rotationDeg((c.rt_cam_ref || {}).R), 2) + "° ± " +
      fmt(c.sigma_translation_mm, 3) + " mm, " + fmt(c.sigma_rotation_deg, 4) + "° (" + fmt(c.projection_sigma_px, 3) + " px)";
    const away = c.camera_state && c.camera_state !== "capturing" ? " · " + c.camera_state : "";
    fig.querySelector("figcaption").textContent = c.name + away + " · " + pose;
    fig.classList.toggle("away", !!away);
  });
}

function renderRigPoses(rig) {
  const head = el("tr");
  for (const h of ["camera", "baseline", "rotation", "σ translation", "σ rotation", "σ as px", "RMS", "offered", "unpaired"])
    head.append(el("th", {}, h));
  const rows = (rig.cameras || []).map((c) => {
    const tr = el("tr", { "data-camera": c.name });
    const cells = c.posed ? [fmt(c.baseline_m * 1000, 1) + " mm", fmt(rotationDeg((c.rt_cam_ref || {}).R), 3) + "°",
      fmt(c.sigma_translation_mm, 3) + " mm", fmt(c.sigma_rotation_deg, 4) + "°", fmt(c.projection_sigma_px, 3) + " px",
      fmt(c.rms, 3) + " px"] : ["–", "–", "–", "–", "–", "–"];
    tr.append(el("th", {}, c.name), ...cells.concat([String(c.offered), String(c.unpaired)]).map((v) => el("td", {}, v)));
    return tr;
  });
  $("rig-poses").replaceChildren(head, ...rows);
}

function renderRig(rig) {
  $("rig-name").textContent = rig.name;
  $("rig-report-link").href = "/api/report.png?rig=" + encodeURIComponent(rig.name);
  $("rig-state").textContent = rig.state;
  $("rig-instants").textContent = rig.instants;
  const worst = rig.worst_sigma_px, target = rig.target_px;
  $("rig-figures").textContent = typeof rig.rms === "number"
    ? "RMS " + fmt(rig.rms, 3) + " px · worst pose σ " + fmt(worst, 3) + " px, target " + fmt(target, 2) + " px, at " + fmt(rig.distance_m, 2) + " m"
    : "not solved yet";
  const pct = rig.state === "done" ? 100 : typeof worst === "number" && worst > 0 && target > 0 ? Math.min(100, Math.round((100 * target) / worst)) : 0;
  $("rig-progress-bar").style.width = pct + "%";
  $("rig-message").textContent = [rig.attention, rig.message].filter((m) => m).join(" · ");
  $("rig-guidance").textContent = rig.guidance || (rig.state === "done" ? "done" : "");
  renderRigCameras(rig);
  renderRigPoses(rig);
}

async function poll() {
  let r;
  try { r = await api("/api/status"); } catch (e) { $("conn").textContent = "calibd does not answer"; return; }
  if (!r.body || !r.body.ok) { $("conn").textContent = "HTTP " + r.status; return; }
  $("conn").textContent = "";
  const cameras = r.body.cameras || [], rigs = r.body.rigs || [];
  route(decodeURIComponent(location.hash.slice(1)), cameras, rigs);
  renderTabs(cameras, rigs);
  if (state.rig) {
    const rig = rigs.find((g) => g.name === state.rig);
    if (rig) renderRig(rig);
    return;
  }
  const cam = cameras.find((c) => c.name === state.camera);
  if (!cam) return;
  state.status = cam;
  $("state").textContent = cam.state + (cam.done ? " · done" : "");
  $("views-count").textContent = cam.views;
  const f = cam.frames || {};
  $("frames").textContent = (f.processed || 0) + " looked at, " + (f.detected || 0) + " with the board, " + (f.kept || 0) + " views kept";
  renderDecision(cam);
  renderGuidance(cam);
  renderMaps(cam);
  renderCalibration(cam);
  renderViews(cam);
}

for (const b of document.querySelectorAll("button[data-cmd]"))
  b.onclick = () => {
    const cmd = b.dataset.cmd;
    if (cmd === "reset" && !confirm("Drop every view and the calibration?")) return;
    command(cmd, cmd === "calibrate" ? { wait: false } : {});
  };
window.addEventListener("hashchange", () => {
  const hash = decodeURIComponent(location.hash.slice(1));
  if (hash.startsWith("rig:")) selectRig(hash.slice(4)); else select(hash);
});
poll();
setInterval(poll, 1000);
