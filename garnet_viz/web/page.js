// The workbench's page (page.html): the panel beside Rerun's embedded web viewer, and the
// calls the viewer bundle expects of a notebook widget. A module, loaded by page.html.
import "/page_start.js";  // the secure-context shim; the token dropped from the address
import {renderViewer} from "/page_start.js";  // and the viewer bundle's rendering
// The page's settings, which its server writes into the page as JSON (data, never code):
// mode: "workbench", "annotate" (the Annotate tab alone) or "maps" (imported maps, read-only);
// viewer: the address the viewer streams from, this page's own server (which forwards to
// Rerun's) by the name the browser asked it by; recordings: the key of the recordings'
// addresses (see rrdUrl).
const CONFIG = JSON.parse(document.getElementById("config").textContent);
const GRPC_URL = CONFIG.viewer;
const RECORDINGS = CONFIG.recordings;
const MODE = CONFIG.mode;
const SCHEMA = CONFIG.schema;  // each answer's fields and their kinds (pipeline/page_state.py)
let state = null;
let videos = [];
let shown = [];
let openUrl = null;
let wanted = null;  // the recording the viewer should show; asserted again as others open
let viewerReady;
const ready = new Promise((resolve) => { viewerReady = resolve; });
document.body.dataset.mode = MODE;

const $ = (id) => document.getElementById(id);
const esc = (s) => String(s ?? "").replace(/[&<>"]/g, (c) => ({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;"}[c]));
const pct = (v) => (v === null || v === undefined ? "" : Number(v).toFixed(1));
// A cell "68.0 (54.2-79.2)" as the accuracy over its interval, so that tables fit the panel.
const withInterval = (v) => {
  const [value, ...rest] = String(v ?? "").split(" (");
  return rest.length ? `${esc(value)}<br><span class="ci">(${esc(rest.join(" ("))}</span>` : esc(v ?? "");
};

// The one reader of the server's answers: ``value`` checked against the schema of ``kind``
// (an answer's name, "list:NAME", or a plain kind; "?" where null is allowed), so that an
// answer of another shape stops here, naming the field, instead of drawing half a panel.
function read(kind, value, where = kind) {
  if (kind.endsWith("?")) return value === null || value === undefined ? null : read(kind.slice(0, -1), value, where);
  const fail = () => { throw new Error(`the server's answer: ${where} is ${JSON.stringify(value)?.slice(0, 40)}, not ${kind}`); };
  if (kind.startsWith("list")) {
    if (!Array.isArray(value)) fail();
    const item = kind.split(":")[1];
    if (item) value.forEach((v, i) => read(item, v, `${where}[${i}]`));
    return value;
  }
  const plain = {str: "string", number: "number", bool: "boolean"}[kind];
  if (plain) { if (typeof value !== plain) fail(); return value; }
  if (kind === "any") return value;
  if (typeof value !== "object" || value === null || Array.isArray(value)) fail();
  for (const [name, inner] of Object.entries(SCHEMA[kind] ?? {})) read(inner, value[name], `${where}.${name}`);
  return value;
}
const STATE = MODE === "maps" ? "MapsState" : "AnnotationState";
const ANSWERS = {event: MODE === "maps" ? "MapsState" : "Clicked", videos: "Videos", nearest: "list:NearFrame", sequence_points: "SequencePoints"};
const answerKind = (action) => ANSWERS[action] ?? STATE;

async function api(action, body) {
  const post = body !== undefined;
  const response = await fetch(`/api/${action}`, {
    method: post ? "POST" : "GET",
    headers: {"Content-Type": "application/json"},
    body: post ? JSON.stringify({...body, base: state?.version?.number}) : undefined,
  });
  const data = await response.json();
  if (!response.ok) {
    showMessage({kind: "error", text: data.error || response.statusText});
    return;
  }
  state = read(answerKind(action), data);
  render();
  if ("point" in data) showPoint(data.point);
}

function showMessage(message) {
  $("message").textContent = message.text;
  $("message").className = message.kind;
}

function rows(items, cells, onPick, chosen) {
  const trs = items.map((item, i) => {
    const cls = onPick ? `pick${chosen && chosen(item) ? " chosen" : ""}` : "";
    return `<tr class="${cls}" data-i="${i}" id="${item.id ?? ""}">${cells(item).map((c) => `<td>${c}</td>`).join("")}</tr>`;
  });
  return `<table>${trs.join("")}</table>`;
}

function bindRows(container, items, onPick) {
  container.querySelectorAll("tr.pick").forEach((tr) => {
    tr.addEventListener("click", () => onPick(items[Number(tr.dataset.i)]));
  });
}

function renderSelected() {
  const s = state.selected;
  if (!s) { $("selected").textContent = "none: click a point on a map, or a garment below"; return; }
  const h = s.held_out || {};
  const options = state.bins.map((b) => `<option ${b === s.bin ? "selected" : ""}>${b}</option>`).join("");
  $("selected").innerHTML = `
    <div><b id="selected-garment">${esc(s.garment)}</b>, ${s.grams ?? "?"} g, bin <b id="selected-bin">${esc(s.bin)}</b>
      ${s.flagged ? '<span class="flag">flagged</span>' : ""}</div>
    <div>held-out votes: ${esc(h.current)} ${pct(100 * (h.current_share ?? NaN))}%,
      best other ${esc(h.suggested)} ${pct(100 * (h.suggested_share ?? NaN))}% (margin ${h.margin ?? "n/a"}, ${h.videos ?? 0} videos)</div>
    <div class="thumbs">${s.frames.map((u) => `<img src="${u}" alt="depth frame">`).join("")}</div>
    <div>move to <select id="bin-select">${options}</select> <button id="move-bin">Move</button>
      <button id="clear-selection">Clear</button></div>`;
  $("move-bin").addEventListener("click", () => api("set_bin", {garment: s.garment, bin: $("bin-select").value}));
  $("clear-selection").addEventListener("click", () => api("select", {garment: null}));
}

function renderMaps() {
  $("maps-note").textContent = `${state.note}. ${state.rules}.`;
  $("maps-message").textContent = state.message.text;
  $("maps-message").className = state.message.kind;
  const s = state.selected;
  $("selected-video").innerHTML = s ? `<span id="selected-sequence">${esc(s.sequence)}</span>: garment ${esc(s.garment)}, fold ${s.fold}; `
    + `${esc(s.truth)}, decided <b>${esc(s.prediction)}</b>${s.stop_frame ? ` at frame ${s.stop_frame}` : ""} by the regions of all the other videos` : "none: click a point on a map";
  const report = state.report || [];
  const columns = report.length ? Object.keys(report[0]) : [];
  $("maps-report").innerHTML = `<table><tr>${columns.map((c) => `<th>${esc(c).replaceAll("_", "_<wbr>")}</th>`).join("")}</tr>`
    + report.map((r) => `<tr>${columns.map((c) => `<td>${esc(r[c])}</td>`).join("")}</tr>`).join("") + "</table>";
  document.body.dataset.selectedVideo = s ? s.sequence : "";
}

function render() {
  $("data").textContent = `data: ${state.data}`;
  $("root").textContent = state.root;
  if (MODE === "maps") { renderMaps(); return; }
  showMessage(state.message);
  renderSelected();
  const t = state.thresholds;
  $("thresholds-now").textContent = `now: ${state.bins_from}`;
  if (t && document.activeElement.type !== "number") { $("threshold-lo").value = t[0]; $("threshold-hi").value = t[1]; }
  $("change").textContent = state.change;
  $("test-decisions").checked = state.test_decisions;
  const acc = state.accuracy;
  $("accuracy").innerHTML = `<table><tr>${acc.columns.map((c) => `<th>${esc(c)}</th>`).join("")}</tr>` +
    acc.rows.map((r) => `<tr>${r.map((v, i) => `<td>${!i ? esc(v) : typeof v === "string" ? withInterval(v) : pct(v)}</td>`).join("")}</tr>`).join("") + "</table>"
    + `<div class="note">${esc(state.accuracy_note)}</div>`;
  $("undo").disabled = state.version.parent === null;
  const versions = [...state.versions].reverse();
  $("versions").innerHTML = rows(versions,
    (v) => [`v${v.number}${v.head ? " (current)" : ""}`, esc(v.note), v.head ? "" : "revert to"],
    true, (v) => v.head);
  bindRows($("versions"), versions, (v) => { if (!v.head) api("revert", {version: v.number}); });
  $("coverage").innerHTML = state.coverage.length
    ? state.coverage.map((w) => `<div>${esc(w)}</div>`).join("")
    : "every fold trains each bin on two shapes or more";
  $("shape-alone").textContent = "knowing each garment's shape alone gives held-out triplet accuracy "
    + state.shape_alone.map((v) => (v === null ? "-" : v.toFixed(2))).join(" / ")
    + " (per fold): a map beats it only by telling garments of one shape apart";
  const suggestions = state.suggestions.map((s) => ({...s, id: `suggestion-${s.garment}`}));
  $("suggestions").innerHTML = suggestions.length ? rows(suggestions,
    (s) => [esc(s.garment), `${esc(s.current)} &rarr; ${esc(s.suggested)}`, `margin ${s.margin}`],
    true, (s) => s.garment === state.selected?.garment) : "none";
  bindRows($("suggestions"), suggestions, (s) => api("select", {garment: s.garment}));
  const garments = state.garments.map((g) => ({...g, id: `garment-${g.garment}`}));
  $("garments").innerHTML = rows(garments,
    (g) => [esc(g.garment), g.grams === null ? "" : `${g.grams} g`, esc(g.bin), g.flagged ? '<span class="flag">flagged</span>' : ""],
    true, (g) => g.garment === state.selected?.garment);
  bindRows($("garments"), garments, (g) => api("select", {garment: g.garment}));
  document.body.dataset.version = state.version.number;
}

// ---- the viewer's recordings: one sequence at a time ------------------------------
function toViewer(message) { (handlers["msg:custom"] || []).forEach((cb) => cb(message, [])); }
// the viewer fetches a recording without the page's cookie: its address carries the key
// the server gave this page for its recordings alone
const rrdUrl = (name) => `${location.origin}/rrd/${RECORDINGS}/${encodeURIComponent(name)}.rrd`;

function showRecording(name) {
  wanted = name;
  toViewer({type: "recording_id", recording_id: name});
}

function openRecording(name, url) {
  if (openUrl && openUrl !== url) toViewer({type: "close_url", url: openUrl});
  if (openUrl !== url) toViewer({type: "open_url", url});
  openUrl = url;
  showRecording(name);
}

function openSequence(name, frame) {
  if (!videos.some((v) => v.sequence === name)) {
    $("open-sequence").textContent = `no test video ${name}`;
    return;
  }
  seekTo(name, frame);
  openRecording(name, rrdUrl(name));
  loadSequencePoints(name);
  $("open-sequence").textContent = name;
  document.body.dataset.openSequence = name;
  const query = new URLSearchParams(location.search);  // the other parts stay
  query.set("sequence", name);
  if (Number.isInteger(frame)) query.set("frame", frame); else query.delete("frame");
  history.replaceState(null, "", `?${query}`);
  renderVideos();
}

function showTab(tab) {
  document.querySelectorAll("#tabs button").forEach((b) => b.classList.toggle("active", b.dataset.tab === tab));
  document.querySelectorAll(".tab").forEach((t) => t.classList.toggle("active", t.id === `tab-${tab}`));
  if (tab === "annotate") showRecording("annotate");
  if (tab === "folds") openRecording("folds", rrdUrl("folds"));
  if (tab === "videos" && document.body.dataset.openSequence) openSequence(document.body.dataset.openSequence);
}

const TASKS = ["shape", "weight"];
let comparison = null;  // two runs compared: {a, b, summary}, else null
function videoCells(v) {
  const cells = [`${v.fold}`, esc(v.sequence)];
  for (const task of TASKS) {
    const t = v[task];
    cells.push(t ? `${esc(t.truth)} &rarr; <span class="s">${esc(t.prediction)}</span> @${t.stop_frame ?? "-"} ${t.share === null ? "" : pct(100 * t.share) + "%"}` : "");
    if (comparison) cells.push(t && t.a_prediction !== undefined ? pairCell(t) : "");
  }
  return cells;
}

// Both runs' decisions of one task: A's and B's prediction, each marked right or wrong.
function pairCell(t) {
  const mark = (ok) => (ok ? "&#10003;" : "&#10007;");
  const moved = t.b_truth !== t.a_truth ? ` (truth: A ${esc(t.a_truth)}, B ${esc(t.b_truth)})` : "";
  return `<span class="f">A ${esc(t.a_prediction)} ${mark(t.a_correct)} / B ${esc(t.b_prediction)} ${mark(t.b_correct)}</span>${moved}`;
}

const FLIP_FILTERS = {flipped: (v) => v.flipped, "right->wrong": (v) => v.flips.includes("right->wrong"), "wrong->right": (v) => v.flips.includes("wrong->right")};

function renderComparison() {
  if (!comparison) return;
  const fmt = (x, d) => (x === null ? "n/a" : Number(x).toFixed(d));
  const signed = (x) => (x === null ? "n/a" : `${x >= 0 ? "+" : ""}${Number(x).toFixed(1)}`);
  const body = comparison.summary.map((r) => `<tr data-task="${esc(r.task)}"><td>${esc(r.task)}</td><td>${r.videos}</td><td>${r.a_right}</td><td>${r.b_right}</td>`
    + `<td>${r.a_only}</td><td>${r.b_only}</td><td>${fmt(r.p_value, 3)}</td><td>${signed(r.difference)}${r.low === null ? "" : ` (${signed(r.low)} to ${signed(r.high)})`}</td></tr>`).join("");
  $("comparison").innerHTML = `<div>A: ${esc(comparison.a)}</div><div>B: ${esc(comparison.b)}</div>`
    + `<table><tr><th>task</th><th>videos</th><th>A right</th><th>B right</th><th>A only</th><th>B only</th><th>McNemar p</th><th>B - A, points (95%)</th></tr>${body}</table>`
    + (comparison.note ? `<div class="note">${esc(comparison.note)}</div>` : "");
}

function renderVideos() {
  const q = $("search").value.trim().toLowerCase();
  const fold = $("filter-fold").value, cls = $("filter-class").value, right = $("filter-right").value;
  const flip = FLIP_FILTERS[$("filter-flip").value];
  shown = videos.filter((v) => (!q || v.sequence.includes(q)) && (!fold || String(v.fold) === fold)
    && (!cls || TASKS.some((t) => v[t]?.truth === cls)) && (!right || (right === "wrong") === v.wrong)
    && (!flip || (comparison && flip(v))));
  $("video-count").textContent = `${shown.length} of ${videos.length} test videos (wrong first)`;
  const pairHead = (t) => (comparison ? `<th>${t}: A / B</th>` : "");
  const head = `<tr><th>fold</th><th>sequence</th>${TASKS.map((t) => `<th>${t}: truth &rarr; decided @stop share</th>${pairHead(t)}`).join("")}</tr>`;
  const open = document.body.dataset.openSequence;
  $("video-list").innerHTML = `<table>${head}${shown.map((v) =>
    `<tr class="pick${v.wrong ? " wrong" : ""}${v.sequence === open ? " open" : ""}" data-sequence="${esc(v.sequence)}" data-flipped="${v.flipped === true}">${videoCells(v).map((c) => `<td>${c}</td>`).join("")}</tr>`).join("")}</table>`;
  $("video-list").querySelectorAll("tr[data-sequence]").forEach((tr) =>
    tr.addEventListener("click", () => openSequence(tr.dataset.sequence)));
}

function step(offset, wrongOnly) {
  if (!shown.length) return;
  const at = shown.findIndex((v) => v.sequence === document.body.dataset.openSequence);
  for (let i = 1; i <= shown.length; i++) {
    const v = shown[(((at + offset * i) % shown.length) + shown.length) % shown.length];
    if (!wrongOnly || v.wrong) { openSequence(v.sequence); return; }
  }
}

// Each task's accuracy per fold and over the folds, with its interval (decision points).
function renderVideoAccuracy(acc) {
  if (!acc) return;
  $("video-accuracy").innerHTML = `<table><tr>${acc.columns.map((c) => `<th>${esc(c)}</th>`).join("")}</tr>`
    + acc.rows.map((r) => `<tr>${r.map((v, i) => `<td>${i ? withInterval(v) : esc(v)}</td>`).join("")}</tr>`).join("") + "</table>"
    + `<div class="note">${esc(acc.note)}</div>`;
}

async function loadVideos() {
  const response = await fetch("/api/videos");
  const data = read("Videos", await response.json());
  videos = data.videos;
  comparison = data.comparison ?? null;
  renderVideoAccuracy(data.accuracy);
  $("filter-flip").hidden = !comparison;
  renderComparison();
  for (const f of data.folds) $("filter-fold").insertAdjacentHTML("beforeend", `<option>${f}</option>`);
  for (const c of data.classes) $("filter-class").insertAdjacentHTML("beforeend", `<option>${esc(c)}</option>`);
  renderVideos();
  document.body.dataset.videos = String(videos.length);
}

document.querySelectorAll("#tabs button").forEach((b) => b.addEventListener("click", () => showTab(b.dataset.tab)));
$("open-folds").addEventListener("click", () => openRecording("folds", rrdUrl("folds")));
for (const id of ["search", "filter-fold", "filter-class", "filter-right", "filter-flip"]) $(id).addEventListener("input", renderVideos);
document.addEventListener("keydown", (e) => {
  if (MODE !== "workbench" || e.target.matches("input, select")) return;
  if (e.key === "j") step(1, false);
  else if (e.key === "k") step(-1, false);
  else if (e.key === "w") step(1, true);
});

$("apply-thresholds").addEventListener("click", () =>
  api("thresholds", {thresholds: [$("threshold-lo").value, $("threshold-hi").value]}));
$("undo").addEventListener("click", () => api("undo", {}));
$("test-decisions").addEventListener("change", (e) => api("test_decisions", {show: e.target.checked}));

// ---- the frame of a point, the time cursor and the nearest training frames --------
let seek = null;  // {recording, frame}: the time cursor to set once that recording opens
const cursor = {};  // recording id -> the frame its time cursor is on, as the viewer reports
let sequencePoints = null;  // the open sequence's own point per frame on each task's map
let clicked = null;  // the clicked point, whose nearest frames the panel shows till the cursor moves
const colours = {};  // class -> its colour on the maps

function seekTo(name, frame) {
  seek = Number.isInteger(frame) && frame > 0 ? {recording: name, frame, tries: 0} : null;
  if (seek && openUrl === rrdUrl(name)) seekNow();  // open already: no recording_open to come
}

// the time cursor of the active recording to the frame asked for, paused
function seekNow() {
  toViewer({type: "recording_id", recording_id: seek.recording});
  toViewer({type: "time_ctrl", timeline: "frame", sequence: String(seek.frame), duration_nanos: null, timestamp_nanos: null, play: false});
}

function cursorFrame(recording) { return cursor[recording] ?? null; }

function onTimeUpdate(event) {
  const frame = Math.round(Number(event.time));
  if (!Number.isFinite(frame)) return;
  if (seek && event.recording_id === seek.recording) {
    // the recording's own start may move it on: set again, a few times at most
    if (frame !== seek.frame && ++seek.tries <= 5) { seekNow(); return; }
    seek = null;
  }
  cursor[event.recording_id] = frame;
  if (event.recording_id === wanted) { document.body.dataset.frame = String(frame); document.body.dataset.frameOf = wanted; }
  if (sequencePoints && event.recording_id === sequencePoints.sequence) { clicked = null; nearestAtCursor(); }
}

async function loadSequencePoints(name) {
  sequencePoints = null;
  const response = await fetch(`/api/sequence_points`, {method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify({sequence: name})});
  if (!response.ok || document.body.dataset.openSequence !== name) return;
  sequencePoints = read("SequencePoints", await response.json());
  for (const t of Object.values(sequencePoints.tasks)) Object.assign(colours, t.colours);
  setNearestTasks(Object.keys(sequencePoints.tasks));
  if (cursor[name] !== undefined) nearestAtCursor();
}

function setNearestTasks(tasks) {
  const select = $("nearest-task"), now = select.value;
  const have = [...select.options].map((o) => o.value);
  if (have.join() === tasks.join()) return;
  select.innerHTML = tasks.map((t) => `<option${t === now ? " selected" : ""}>${esc(t)}</option>`).join("");
}

function nearestAtCursor() {
  const name = sequencePoints.sequence, frame = cursor[name];
  const task = sequencePoints.tasks[$("nearest-task").value] ? $("nearest-task").value : Object.keys(sequencePoints.tasks)[0];
  const at = sequencePoints.tasks[task];
  const place = at?.points[frame - 1];
  if (!place) return;
  askNearest({task, fold: at.fold, x: place[0], y: place[1]}, `${esc(name)} at frame ${frame}`);
}

const frameLink = (sequence, frame) => {
  const query = new URLSearchParams(location.search);  // the other parts stay
  query.set("sequence", sequence);
  query.set("frame", frame);
  return `?${query}`;
};

function showPoint(p) {
  clicked = p;
  if (!p) return;
  Object.assign(colours, p.colours);
  const images = [p.image && `<img id="point-depth" src="${esc(p.image)}" alt="depth frame">`, p.grey && `<img id="point-grey" src="${esc(p.grey)}" alt="grey frame">`].filter(Boolean).join("");
  const link = MODE === "workbench" ? ` <a id="point-link" href="${esc(frameLink(p.sequence, p.frame))}" data-sequence="${esc(p.sequence)}" data-frame="${p.frame}">open it at this frame</a>` : "";
  $("point").innerHTML = `<div><b id="point-sequence">${esc(p.sequence)}</b> frame <b id="point-frame">${p.frame}</b> (${esc(p.kind)} point, ${esc(p.task)} map of fold ${p.fold})${link}</div>
    <div>garment ${esc(p.garment)}, class <span style="color:${colours[p.class] ?? "inherit"}">${esc(p.class)}</span>, weight bin ${esc(p.bin ?? "none")}</div>
    <div>inside the regions of: ${p.regions.length ? p.regions.map(esc).join(", ") : "no class"}</div>
    <div id="point-images">${images}</div>`;
  $("point-link")?.addEventListener("click", (e) => { e.preventDefault(); showTab("videos"); openSequence(p.sequence, p.frame); });
  document.body.dataset.point = `${p.sequence}:${p.frame}`;
  setNearestTasks([...new Set([p.task, ...[...$("nearest-task").options].map((o) => o.value)])]);
  $("nearest-task").value = p.task;
  askNearest({task: p.task, fold: p.fold, x: p.x, y: p.y}, `the clicked point (${esc(p.sequence)} frame ${p.frame})`);
}

// One question at a time, the latest: while one is answered, newer places replace each
// other, so a playing sequence asks at most once per frame shown; an answer to a place no
// longer wanted is dropped.
let nearestWanted = null, nearestBusy = false, nearestLast = "";
function askNearest(place, what) {
  const query = new URLSearchParams({...place, k: $("nearest-k").value || 8}).toString();
  if (query === nearestLast && !nearestWanted) return;
  nearestWanted = {query, what};
  if (!nearestBusy) sendNearest();
}

async function sendNearest() {
  const asked = nearestWanted;
  nearestWanted = null;
  nearestBusy = true;
  nearestLast = asked.query;
  try {
    const response = await fetch(`/api/nearest?${asked.query}`);
    const data = await response.json();
    const frames = response.ok ? read("list:NearFrame", data) : null;
    if (!nearestWanted) renderNearest(asked, frames, response.ok ? "" : data.error);
  } finally {
    nearestBusy = false;
    if (nearestWanted) sendNearest();
  }
}

function renderNearest(asked, frames, error) {
  $("nearest-of").innerHTML = error ? `<span class="flag">${esc(error)}</span>` : `nearest ${asked.what}`;
  $("nearest-list").innerHTML = (frames || []).map((f) => `<figure data-sequence="${esc(f.sequence)}" data-frame="${f.frame}">
    <a href="${esc(frameLink(f.sequence, f.frame))}"><img src="${esc(f.image)}" alt="${esc(f.sequence)} frame ${f.frame}" style="border-color:${colours[f.class] ?? "#888"}"></a>
    <figcaption>${esc(f.sequence)} #${f.frame}<br><span style="color:${colours[f.class] ?? "inherit"}">${esc(f.class)}</span> d=${f.distance.toFixed(3)}</figcaption></figure>`).join("");
  document.body.dataset.nearest = asked.query;
}

function askAgain() {
  if (clicked && clicked.task === $("nearest-task").value) showPoint(clicked);
  else if (sequencePoints && cursor[sequencePoints.sequence] !== undefined) nearestAtCursor();
}
$("nearest-task").addEventListener("change", askAgain);
$("nearest-k").addEventListener("change", askAgain);

// The embedded viewer, and what the page does with its messages.
const handlers = {};  // the viewer's handlers of the page's messages (toViewer)
function onViewerMessage(event, opened) {
  // a recording that opens (the annotation's, arriving late) would take the view
  if (opened && wanted) toViewer({type: "recording_id", recording_id: wanted});
  if (opened && opened === seek?.recording) seekNow();
  if (event.includes('"time_update"')) onTimeUpdate(JSON.parse(event));
  if (event.includes('"selection_change"')) api("event", {event, frame: cursorFrame(JSON.parse(event).recording_id)});
}
await renderViewer({
  bundle: "/widget.js",
  url: GRPC_URL,
  panels: {top: "expanded", blueprint: "hidden", selection: "hidden", time: "collapsed"},
  element: $("viewer"),
  handlers,
  onReady: viewerReady,
  onMessage: onViewerMessage,
});
await api("state");
if (MODE === "workbench") {
  await loadVideos();
  const linked = new URLSearchParams(location.search).get("sequence");
  const at = new URLSearchParams(location.search).get("frame");
  if (linked) { await ready; openSequence(linked, at === null ? undefined : Number(at)); }
} else if (MODE === "maps") {
  document.querySelectorAll(".tab").forEach((t) => t.classList.toggle("active", t.id === "tab-maps"));
  showRecording("annotate");
} else {
  showTab("annotate");
}
