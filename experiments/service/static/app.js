// gateplan's browser page: plain JavaScript and canvas, nothing loaded from elsewhere.
"use strict";
const $ = (id) => document.getElementById(id);
const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b",
  "#e377c2", "#7f7f7f", "#bcbd22"];
const state = { geometry: null, paths: [], upload: null, az: -0.7, el: 0.6 };

function authHeaders(json) {
  const h = {};
  if (json) h["Content-Type"] = "application/json";
  const tok = $("token").value.trim();
  if (tok) h["Authorization"] = "Bearer " + tok;
  return h;
}

async function api(method, path, body) {
  const r = await fetch(path, { method, headers: authHeaders(body !== undefined),
    body: body !== undefined ? JSON.stringify(body) : undefined });
  const data = await r.json().catch(() => ({ error: r.statusText }));
  if (!r.ok) {
    const where = data.where ? ` (at ${data.where})` : "";
    throw new Error(`${r.status}: ${data.error}${where}`);
  }
  return data;
}

function setStatus(id, text, error) {
  const el = $(id);
  el.textContent = text;
  el.className = "status" + (error ? " error" : "");
}

function trackRef() {
  if (state.upload) return { track: state.upload.text, filename: state.upload.name };
  return { track_name: $("track-select").value };
}

function selectedPlanners() {
  return [...document.querySelectorAll("#planner-list input:checked")].map((el) => el.value);
}

function budget() {
  const b = {};
  const it = $("iterations").value.trim(), tl = $("time-limit").value.trim();
  if (it) b.iterations = parseInt(it, 10);
  if (tl) b.time_limit = parseFloat(tl);
  return b;
}

function colorOf(name) {
  const i = (state.plannerNames || []).indexOf(name);
  return COLORS[(i >= 0 ? i : state.paths.length) % COLORS.length];
}

// ---- track ---------------------------------------------------------------------------
async function loadTrack() {
  state.paths = [];
  try {
    const v = await api("POST", "/api/validate", trackRef());
    state.geometry = v.geometry;
    $("track-info").textContent = `${v.name}: ${v.geometry.gates.length} gates, ` +
      `${v.geometry.parts.filter((p) => p.name.startsWith("pole")).length} poles, ` +
      `order ${JSON.stringify(v.geometry.order)}`;
  } catch (e) {
    state.geometry = null;
    $("track-info").textContent = "track rejected: " + e.message;
  }
  draw();
}

// ---- geometry helpers ------------------------------------------------------------------
function boxCorners(p) {
  const out = [];
  for (const sx of [-1, 1]) for (const sy of [-1, 1]) for (const sz of [-1, 1]) {
    const c = p.center.slice();
    [sx, sy, sz].forEach((s, k) => {
      for (let d = 0; d < 3; d++) c[d] += s * p.half[k] * p.axes[k][d];
    });
    out.push(c);
  }
  return out;
}
const BOX_EDGES = [[0, 1], [2, 3], [4, 5], [6, 7], [0, 2], [1, 3], [4, 6], [5, 7], [0, 4],
  [1, 5], [2, 6], [3, 7]];

function hull(points) {
  const pts = points.slice().sort((a, b) => a[0] - b[0] || a[1] - b[1]);
  const cross = (o, a, b) => (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
  const half = (list) => {
    const h = [];
    for (const p of list) {
      while (h.length >= 2 && cross(h[h.length - 2], h[h.length - 1], p) <= 0) h.pop();
      h.push(p);
    }
    h.pop();
    return h;
  };
  return half(pts).concat(half(pts.slice().reverse()));
}

// ---- drawing -------------------------------------------------------------------------
function draw() {
  drawTop();
  draw3d();
  const legend = state.paths.map((p) =>
    `<span class="swatch" style="background:${p.color}"></span> ${p.name}` +
    (p.length != null ? ` ${p.length.toFixed(2)} m` : "")).join(" &nbsp; ");
  $("legend").innerHTML = legend;
}

// A cleared canvas marked with the number of paths it will show (the browser test reads it).
function blank(id) {
  const cv = $(id), ctx = cv.getContext("2d");
  ctx.clearRect(0, 0, cv.width, cv.height);
  cv.dataset.paths = String(state.paths.length);
  return [cv, ctx, state.geometry];
}

function drawTop() {
  const [cv, ctx, g] = blank("top");
  if (!g) return;
  const m = 24, lo = g.arena.low, hi = g.arena.high;
  const s = Math.min((cv.width - 2 * m) / (hi[0] - lo[0]), (cv.height - 2 * m) / (hi[1] - lo[1]));
  const X = (x) => m + (x - lo[0]) * s, Y = (y) => cv.height - m - (y - lo[1]) * s;
  ctx.strokeStyle = "#999";
  ctx.strokeRect(X(lo[0]), Y(hi[1]), (hi[0] - lo[0]) * s, (hi[1] - lo[1]) * s);
  ctx.fillStyle = "#999";
  ctx.font = "11px sans-serif";
  ctx.fillText(`x [${lo[0]}, ${hi[0]}]  y [${lo[1]}, ${hi[1]}] m`, X(lo[0]), Y(lo[1]) + 16);
  const shape = (p, fill, stroke) => {
    ctx.beginPath();
    if (p.kind === "box") {
      const h = hull(boxCorners(p).map((c) => [X(c[0]), Y(c[1])]));
      h.forEach((q, i) => (i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1])));
      ctx.closePath();
    } else {
      ctx.arc(X(p.xy[0]), Y(p.xy[1]), Math.max(1, p.radius * s), 0, 2 * Math.PI);
    }
    ctx.fillStyle = fill;
    ctx.fill();
    if (stroke) { ctx.strokeStyle = stroke; ctx.stroke(); }
  };
  g.inflated.forEach((p) => shape(p, "rgba(230,90,60,0.16)", "rgba(230,90,60,0.45)"));
  g.parts.forEach((p) => shape(p, "#555", null));
  ctx.fillStyle = "#124";
  ctx.font = "bold 12px sans-serif";
  g.gates.forEach((gt) => ctx.fillText(String(gt.id), X(gt.center[0]) + 8, Y(gt.center[1]) - 8));
  ctx.fillStyle = "#2a2";
  ctx.beginPath();
  ctx.arc(X(g.start[0]), Y(g.start[1]), 5, 0, 2 * Math.PI);
  ctx.fill();
  if (g.goal) {
    ctx.fillStyle = "#c22";
    ctx.fillRect(X(g.goal[0]) - 4, Y(g.goal[1]) - 4, 8, 8);
  }
  ctx.lineWidth = 2.5;
  for (const p of state.paths) {
    ctx.strokeStyle = p.color;
    ctx.beginPath();
    p.waypoints.forEach((w, i) => (i ? ctx.lineTo(X(w[0]), Y(w[1])) : ctx.moveTo(X(w[0]), Y(w[1]))));
    ctx.stroke();
  }
  ctx.lineWidth = 1;
}

function projector(cv, g) {
  const lo = g.arena.low, hi = g.arena.high;
  const c = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2];
  const diag = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
  const s = 0.95 * Math.min(cv.width, cv.height) / diag;
  const ca = Math.cos(state.az), sa = Math.sin(state.az);
  const ce = Math.cos(state.el), se = Math.sin(state.el);
  return (p) => {
    const x = p[0] - c[0], y = p[1] - c[1], z = p[2] - c[2];
    const xr = x * ca - y * sa, yr = x * sa + y * ca;
    const up = z * ce + yr * se;
    return [cv.width / 2 + s * xr, cv.height / 2 - s * up];
  };
}

function draw3d() {
  const [cv, ctx, g] = blank("view3d");
  if (!g) return;
  const P = projector(cv, g);
  const line = (a, b) => { const p = P(a), q = P(b); ctx.moveTo(p[0], p[1]); ctx.lineTo(q[0], q[1]); };
  const lo = g.arena.low, hi = g.arena.high;
  ctx.strokeStyle = "#ddd";
  ctx.beginPath();
  for (let x = Math.ceil(lo[0]); x <= hi[0]; x++) line([x, lo[1], 0], [x, hi[1], 0]);
  for (let y = Math.ceil(lo[1]); y <= hi[1]; y++) line([lo[0], y, 0], [hi[0], y, 0]);
  ctx.stroke();
  const wire = (p) => {
    if (p.kind === "box") {
      const k = boxCorners(p);
      BOX_EDGES.forEach(([a, b]) => line(k[a], k[b]));
    } else {
      const n = 20;
      for (const z of [p.z_low, p.z_high]) {
        for (let i = 0; i < n; i++) {
          const a = (2 * Math.PI * i) / n, b = (2 * Math.PI * (i + 1)) / n;
          line([p.xy[0] + p.radius * Math.cos(a), p.xy[1] + p.radius * Math.sin(a), z],
            [p.xy[0] + p.radius * Math.cos(b), p.xy[1] + p.radius * Math.sin(b), z]);
        }
      }
      for (const a of [0, Math.PI / 2, Math.PI, 1.5 * Math.PI]) {
        const x = p.xy[0] + p.radius * Math.cos(a), y = p.xy[1] + p.radius * Math.sin(a);
        line([x, y, p.z_low], [x, y, p.z_high]);
      }
    }
  };
  ctx.strokeStyle = "rgba(230,90,60,0.35)";
  ctx.beginPath();
  g.inflated.forEach(wire);
  ctx.stroke();
  ctx.strokeStyle = "#444";
  ctx.beginPath();
  g.parts.forEach(wire);
  ctx.stroke();
  ctx.lineWidth = 2.5;
  for (const p of state.paths) {
    ctx.strokeStyle = p.color;
    ctx.beginPath();
    p.waypoints.forEach((w, i) => { const q = P(w); i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1]); });
    ctx.stroke();
  }
  ctx.lineWidth = 1;
  const s = P(g.start);
  ctx.fillStyle = "#2a2";
  ctx.beginPath();
  ctx.arc(s[0], s[1], 5, 0, 2 * Math.PI);
  ctx.fill();
}

function enableDrag() {
  const cv = $("view3d");
  let last = null;
  cv.addEventListener("mousedown", (e) => { last = [e.clientX, e.clientY]; });
  window.addEventListener("mouseup", () => { last = null; });
  window.addEventListener("mousemove", (e) => {
    if (!last) return;
    state.az += (e.clientX - last[0]) * 0.01;
    state.el = Math.max(-0.1, Math.min(Math.PI / 2, state.el + (e.clientY - last[1]) * 0.01));
    last = [e.clientX, e.clientY];
    draw3d();
  });
}

// ---- planning ------------------------------------------------------------------------
async function plan() {
  const names = selectedPlanners();
  if (!names.length) return setStatus("plan-status", "choose at least one planner", true);
  $("plan-btn").disabled = true;
  setStatus("plan-status", `planning with ${names.join(", ")} ...`);
  const base = { ...trackRef(), ...budget(), seed: parseInt($("seed").value || "0", 10),
    simplify: $("simplify").checked };
  const t0 = performance.now();
  const answers = await Promise.all(names.map((planner) =>
    api("POST", "/api/plan", { ...base, planner }).then((r) => ({ planner, r }),
      (e) => ({ planner, e }))));
  state.paths = [];
  const rows = ["<tr><th>planner</th><th>solved</th><th>legs</th><th>length (m)</th>" +
    "<th>planning (s)</th></tr>"];
  const errors = [];
  for (const { planner, r, e } of answers) {
    if (e) { errors.push(`${planner}: ${e.message}`); continue; }
    const legs = r.legs.filter((l) => l.solved).length + "/" + r.legs.length;
    const time = r.legs.reduce((a, l) => a + (l.time_s || 0), 0);
    rows.push(`<tr><td>${planner}</td><td>${r.solved ? "yes" : "no"}</td><td>${legs}</td>` +
      `<td>${r.length != null ? r.length.toFixed(3) : "-"}</td><td>${time.toFixed(3)}</td></tr>`);
    if (r.waypoints.length >= 2) {
      state.paths.push({ name: planner, waypoints: r.waypoints, length: r.length,
        color: colorOf(planner) });
    }
  }
  $("plan-table").innerHTML = rows.join("");
  const ms = (performance.now() - t0).toFixed(0);
  setStatus("plan-status", errors.length ? errors.join("; ") : `planned in ${ms} ms`,
    errors.length > 0);
  $("plan-btn").disabled = false;
  draw();
}

// ---- comparison jobs -----------------------------------------------------------------
function tomlString(s) { return JSON.stringify(s); }

async function startComparison() {
  const names = selectedPlanners();
  if (!names.length) return setStatus("job-status", "choose at least one planner", true);
  const b = budget();
  const trackEntry = state.upload ? state.upload.name : $("track-select").value;
  const lines = ["[bench]", 'name = "web"', `tracks = [${tomlString(trackEntry)}]`,
    `seeds = ${parseInt($("seeds").value || "1", 10)}`];
  if (b.iterations) lines.push(`iterations = ${b.iterations}`);
  if (b.time_limit) lines.push(`time_limit = ${b.time_limit}`);
  if (!b.iterations && !b.time_limit) lines.push("iterations = 2000");
  lines.push(`simplify = ${$("simplify").checked}`);
  for (const n of names) lines.push("", "[[planners]]", `name = ${tomlString(n)}`);
  const body = { kind: "bench", config: lines.join("\n") + "\n", tracks: {} };
  if (state.upload) body.tracks[state.upload.name] = state.upload.text;
  $("bench-btn").disabled = true;
  try {
    const job = await api("POST", "/api/jobs", body);
    setStatus("job-status", `job ${job.id}: queued, ${job.total} runs`);
    await watch(job.id);
  } catch (e) {
    setStatus("job-status", e.message, true);
  }
  $("bench-btn").disabled = false;
  listJobs();
}

async function watch(id) {
  const r = await fetch(`/api/jobs/${id}/events`, { headers: authHeaders(false) });
  if (!r.ok) throw new Error(`${r.status}: cannot follow job ${id}`);
  const reader = r.body.getReader(), dec = new TextDecoder();
  let buf = "", last = null;
  for (;;) {
    const { value, done } = await reader.read();
    if (done) break;
    buf += dec.decode(value, { stream: true });
    let cut;
    while ((cut = buf.indexOf("\n\n")) >= 0) {
      const block = buf.slice(0, cut);
      buf = buf.slice(cut + 2);
      const data = block.split("\n").find((l) => l.startsWith("data: "));
      if (!data) continue;
      last = JSON.parse(data.slice(6));
      $("job-progress").max = Math.max(1, last.total);
      $("job-progress").value = last.done;
      setStatus("job-status", `job ${id}: ${last.status}, ${last.done}/${last.total} runs` +
        (last.failed ? `, ${last.failed} failed` : ""), last.status === "failed");
    }
  }
  if (last && last.status === "done") await showResults(id);
}

async function blobUrl(id, name) {
  const r = await fetch(`/api/jobs/${id}/files/${name}`, { headers: authHeaders(false) });
  if (!r.ok) throw new Error(`${r.status}: ${name}`);
  return URL.createObjectURL(await r.blob());
}

async function showResults(id) {
  const res = await api("GET", `/api/jobs/${id}/results`);
  const fmt = (v, d) => (v == null ? "-" : v.toFixed(d));
  const rows = ["<tr><th>planner</th><th>runs</th><th>solved %</th><th>median length (m)</th>" +
    "<th>median time (s)</th></tr>"];
  for (const s of res.summary) {
    rows.push(`<tr><td>${s.label}</td><td>${s.runs}</td><td>${fmt(s.solved_pct, 0)}</td>` +
      `<td>${fmt(s.median_length, 3)}</td><td>${fmt(s.median_time_s, 3)}</td></tr>`);
  }
  $("results-table").innerHTML = rows.join("");
  $("results").hidden = false;
  const plots = $("plots");
  plots.innerHTML = "";
  for (const name of res.files.filter((f) => f.startsWith("plots/") && f.endsWith(".png"))) {
    const img = document.createElement("img");
    img.alt = name;
    img.src = await blobUrl(id, name);
    plots.appendChild(img);
  }
  const files = $("files");
  files.innerHTML = "";
  for (const name of res.files) {
    const li = document.createElement("li"), a = document.createElement("a");
    a.href = "#";
    a.textContent = name;
    a.addEventListener("click", async (e) => {
      e.preventDefault();
      const link = document.createElement("a");
      link.href = await blobUrl(id, name);
      link.download = name.split("/").pop();
      link.click();
    });
    li.appendChild(a);
    files.appendChild(li);
  }
  // each planner's first solved run of the comparison, over the track
  const seen = new Set();
  for (const run of res.runs) {
    if (!run.solved || seen.has(run.label) || !run.waypoints) continue;
    seen.add(run.label);
    const wp = typeof run.waypoints === "string" ? JSON.parse(run.waypoints) : run.waypoints;
    state.paths.push({ name: `${run.label} (comparison, seed ${run.seed})`, waypoints: wp,
      length: run.length, color: colorOf(run.planner) });
  }
  draw();
}

async function listJobs() {
  try {
    const jobs = await api("GET", "/api/jobs");
    const ul = $("job-list");
    ul.innerHTML = "";
    for (const j of jobs.slice(-10).reverse()) {
      const li = document.createElement("li"), a = document.createElement("a");
      a.href = "#";
      a.textContent = `${j.name} ${j.status} ${j.done}/${j.total}`;
      a.addEventListener("click", (e) => {
        e.preventDefault();
        (j.status === "done" ? showResults(j.id) : watch(j.id)).catch((err) =>
          setStatus("job-status", err.message, true));
      });
      li.appendChild(a);
      ul.appendChild(li);
    }
  } catch (e) { /* the token may be missing; the status line of the action says so */ }
}

// ---- start ---------------------------------------------------------------------------
async function refresh() {
  try {
    const [tracks, planners] = await Promise.all([api("GET", "/api/tracks"),
      api("GET", "/api/planners")]);
    $("track-select").innerHTML = tracks.map((t) =>
      `<option value="${t.name}"${t.default ? " selected" : ""}>${t.name} (${t.format}, ` +
      `${t.gates} gates)</option>`).join("");
    state.plannerNames = planners.filter((p) => p.available).map((p) => p.name);
    $("planner-list").innerHTML = planners.filter((p) => p.available).map((p, i) =>
      `<label title="${p.description.replace(/"/g, "&quot;")}"><input type="checkbox" ` +
      `value="${p.name}"${p.name === "biased-rrtstar" ? " checked" : ""}>` +
      `<span class="swatch" style="background:${COLORS[i % COLORS.length]}"></span>` +
      `${p.name}</label>`).join("");
    setStatus("plan-status", "");
    await loadTrack();
    listJobs();
  } catch (e) {
    setStatus("plan-status", e.message, true);
  }
}

function setup() {
  $("token").value = sessionStorage.getItem("gateplan-token") || "";
  $("token").addEventListener("change", () => {
    const tok = $("token").value.trim();
    if (tok === (sessionStorage.getItem("gateplan-token") || "")) return;
    sessionStorage.setItem("gateplan-token", tok);
    refresh();
  });
  enableDrag();
  $("plan-btn").onclick = plan;
  $("bench-btn").onclick = startComparison;
  $("track-select").onchange = () => { state.upload = null; $("track-file").value = ""; loadTrack(); };
  $("track-file").onchange = async () => {
    const f = $("track-file").files[0];
    if (!f) return;
    state.upload = { name: f.name.replace(/[^A-Za-z0-9._-]/g, "-"), text: await f.text() };
    loadTrack();
  };
  refresh();
}
setup();
