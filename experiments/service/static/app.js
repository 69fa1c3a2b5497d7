// gateplan's browser page: plain JavaScript and canvas, nothing loaded from elsewhere.
"use strict";
const $ = (id) => document.getElementById(id);
// Colours come from the server (/api/planners: experiments.palette), as in the reports' plots.
const state = { geometry: null, paths: [], upload: null, az: -0.7, el: 0.6, colors: {},
  planners: [], jobsBefore: [null], lastPlan: {}, watching: null };
const params = new URLSearchParams(location.search);
const JOBS_PAGE = Math.max(1, parseInt(params.get("jobs_page") || "10", 10));
const esc = (s) => String(s == null ? "" : s).replace(/[&<>"]/g,
  (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" })[c]);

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
    const err = new Error(`${r.status}: ${data.error}${where}`);
    err.problems = (data.problems || []).map((p) => p.error);
    throw err;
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
  return state.colors[name] || "#555555";
}

// ---- track ---------------------------------------------------------------------------
async function loadTrack() {
  state.paths = [];
  $("track-problems").innerHTML = "";
  try {
    const v = await api("POST", "/api/validate", trackRef());
    state.geometry = v.geometry;
    $("track-info").textContent = `${v.name}: ${v.geometry.gates.length} gates, ` +
      `${v.geometry.parts.filter((p) => p.name.startsWith("pole")).length} poles, ` +
      `order ${JSON.stringify(v.geometry.order)}`;
  } catch (e) {
    state.geometry = null;
    const problems = e.problems && e.problems.length ? e.problems : [e.message];
    $("track-info").textContent = `track rejected: ${problems.length} problem(s)`;
    $("track-problems").innerHTML = problems.map((p) => `<li>${esc(p)}</li>`).join("");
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
    `<span class="swatch" style="background:${p.color}"></span> ${esc(p.name)}` +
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
  for (const p of state.paths) {
    ctx.lineWidth = p.flown ? 3.5 : 2.5;
    ctx.setLineDash(p.flown ? [7, 4] : []);
    ctx.strokeStyle = p.color;
    ctx.beginPath();
    p.waypoints.forEach((w, i) => (i ? ctx.lineTo(X(w[0]), Y(w[1])) : ctx.moveTo(X(w[0]), Y(w[1]))));
    ctx.stroke();
  }
  ctx.setLineDash([]);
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
  for (const p of state.paths) {
    if (p.waypoints[0].length < 3) continue;
    ctx.lineWidth = p.flown ? 3.5 : 2.5;
    ctx.setLineDash(p.flown ? [7, 4] : []);
    ctx.strokeStyle = p.color;
    ctx.beginPath();
    p.waypoints.forEach((w, i) => { const q = P(w); i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1]); });
    ctx.stroke();
  }
  ctx.setLineDash([]);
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
function planBase() {
  return { ...trackRef(), ...budget(), seed: parseInt($("seed").value || "0", 10),
    simplify: $("simplify").checked };
}

async function plan() {
  const names = selectedPlanners();
  if (!names.length) return setStatus("plan-status", "choose at least one planner", true);
  $("plan-btn").disabled = true;
  setStatus("plan-status", `planning with ${names.join(", ")} ...`);
  const base = planBase();
  const t0 = performance.now();
  const answers = await Promise.all(names.map((planner) =>
    api("POST", "/api/plan", { ...base, planner }).then((r) => ({ planner, r }),
      (e) => ({ planner, e }))));
  state.paths = [];
  state.lastPlan = {};
  const rows = ["<tr><th>planner</th><th>solved</th><th>legs</th><th>length (m)</th>" +
    "<th>planning (s)</th><th></th></tr>"];
  const errors = [];
  for (const { planner, r, e } of answers) {
    if (e) { errors.push(`${planner}: ${e.message}`); continue; }
    const legs = r.legs.filter((l) => l.solved).length + "/" + r.legs.length;
    const time = r.legs.reduce((a, l) => a + (l.time_s || 0), 0);
    const fly = r.solved ? `<button class="small fly" data-planner="${esc(planner)}">Fly</button>` : "";
    rows.push(`<tr><td>${esc(planner)}</td><td>${r.solved ? "yes" : "no"}</td><td>${legs}</td>` +
      `<td>${r.length != null ? r.length.toFixed(3) : "-"}</td><td>${time.toFixed(3)}</td>` +
      `<td>${fly}</td></tr>`);
    state.lastPlan[planner] = { ...base, planner };
    if (r.waypoints.length >= 2) {
      state.paths.push({ name: planner, waypoints: r.waypoints, length: r.length,
        color: colorOf(planner) });
    }
  }
  $("plan-table").innerHTML = rows.join("");
  document.querySelectorAll("#plan-table button.fly").forEach((b) => {
    b.onclick = () => fly(b.dataset.planner);
  });
  const ms = (performance.now() - t0).toFixed(0);
  setStatus("plan-status", errors.length ? errors.join("; ") : `planned in ${ms} ms`,
    errors.length > 0);
  $("plan-btn").disabled = false;
  draw();
}

// ---- flying a planned path: a race job with the plan's very settings -----------------
async function fly(planner) {
  const ask = state.lastPlan[planner];
  if (!ask) return;
  document.querySelectorAll("#plan-table button.fly").forEach((b) => { b.disabled = true; });
  setStatus("fly-status", `flying ${planner}: trajectory and PyBullet flight ...`);
  try {
    const job = await api("POST", "/api/jobs", { kind: "race", ...ask });
    const last = await watch(job.id, "fly-status", `flight of ${planner}`);
    if (!last || last.status !== "done") throw new Error(`flight job ${last ? last.status : "lost"}`);
    const res = await api("GET", `/api/jobs/${job.id}/results`);
    const race = res.race || {};
    const f = race.flight || {};
    const t = race.trajectory || {};
    const fmt = (v, d) => (v == null ? "-" : Number(v).toFixed(d));
    $("fly-table").innerHTML = "<tr><th>flight</th><th></th></tr>" +
      [["planner", esc(planner)], ["success", f.success ? "yes" : `no: ${esc(race.failure)}`],
        ["lap (s)", fmt(f.lap_time_s, 3)], ["planned lap (s)", fmt(t.lap_duration_s, 3)],
        ["max tracking error (m)", fmt(f.max_tracking_error_m, 3)],
        ["gates passed", esc(JSON.stringify(f.gates_passed || []))]]
        .map(([k, v]) => `<tr><td>${k}</td><td class="fly-${k.split(" ")[0]}">${v}</td></tr>`)
        .join("");
    if ((race.flown_path || []).length >= 2) {
      state.paths = state.paths.filter((p) => !p.flown);
      state.paths.push({ name: `${planner} flown`, waypoints: race.flown_path, flown: true,
        color: colorOf(planner) });
    }
    setStatus("fly-status", f.success ? `flown: lap ${fmt(f.lap_time_s, 2)} s`
      : `flight failed: ${race.failure}`, !f.success);
    draw();
  } catch (e) {
    setStatus("fly-status", e.message, true);
  }
  document.querySelectorAll("#plan-table button.fly").forEach((b) => { b.disabled = false; });
  listJobs();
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
    listJobs();
    const last = await watch(job.id, "job-status", `job ${job.id}`, true);
    if (last && last.status === "done") await showResults(job.id);
  } catch (e) {
    setStatus("job-status", e.message, true);
  }
  $("bench-btn").disabled = false;
  listJobs();
}

async function cancelJob(id) {
  try {
    const j = await api("DELETE", `/api/jobs/${id}`);
    setStatus("job-status", `job ${id}: ${j.status}`);
  } catch (e) {
    setStatus("job-status", e.message, true);
  }
  listJobs();
}

// Follow a job's event stream to its end; the last event's data.
async function watch(id, statusId, what, cancellable) {
  const r = await fetch(`/api/jobs/${id}/events`, { headers: authHeaders(false) });
  if (!r.ok) throw new Error(`${r.status}: cannot follow job ${id}`);
  if (cancellable) {
    state.watching = id;
    $("cancel-btn").hidden = false;
    $("cancel-btn").onclick = () => cancelJob(id);
  }
  const reader = r.body.getReader(), dec = new TextDecoder();
  let buf = "", last = null;
  try {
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
        if (cancellable) {
          $("job-progress").max = Math.max(1, last.total);
          $("job-progress").value = last.done;
        }
        setStatus(statusId, `${what}: ${last.status}, ${last.done}/${last.total} runs` +
          (last.failed ? `, ${last.failed} failed` : ""), last.status === "failed");
      }
    }
  } finally {
    if (cancellable && state.watching === id) {
      $("cancel-btn").hidden = true;
      state.watching = null;
    }
  }
  return last;
}

async function blobUrl(id, name) {
  const r = await fetch(`/api/jobs/${id}/files/${name}`, { headers: authHeaders(false) });
  if (!r.ok) throw new Error(`${r.status}: ${name}`);
  return URL.createObjectURL(await r.blob());
}

function conditionsView(c) {
  const noisy = $("noisy"), table = $("conditions");
  noisy.hidden = !(c && c.noisy);
  table.hidden = !c;
  if (!c) return;
  if (c.noisy) {
    noisy.textContent = "Timings measured on a loaded machine (load " +
      `${Number(c.load_start).toFixed(2)} -> ${Number(c.load_end).toFixed(2)} on ${c.cores} ` +
      `cores): compare times with care.${c.note ? " " + c.note : ""}`;
  }
  const rows = [["cpu", c.cpu], ["cores", c.cores], ["workers", c.workers],
    ["load (start, end)", `${c.load_start}, ${c.load_end}`],
    ["budgets", JSON.stringify(c.budgets || {})], ["versions", JSON.stringify(c.versions || {})],
    ["note", c.note || ""]];
  table.innerHTML = "<tr><th>conditions</th><th></th></tr>" +
    rows.map(([k, v]) => `<tr><td>${k}</td><td>${esc(v)}</td></tr>`).join("");
}

async function showResults(id) {
  const res = await api("GET", `/api/jobs/${id}/results`);
  const fmt = (v, d) => (v == null ? "-" : Number(v).toFixed(d));
  const trivial = res.summary.some((s) => s.trivial_legs != null);
  const warm = res.summary.some((s) => s.median_warmup_s != null);
  const rows = ["<tr><th>track</th><th>planner</th><th>runs</th><th>solved %</th>" +
    "<th>median length (m)</th><th>median time (s)</th>" +
    (warm ? "<th>median warm-up (s)</th>" : "") + (trivial ? "<th>trivial legs</th>" : "") +
    "</tr>"];
  for (const s of res.summary) {
    rows.push(`<tr><td>${esc(s.track)}</td><td><span class="swatch" style="background:` +
      `${colorOf(s.planner)}"></span> ${esc(s.label)}</td><td>${s.runs}</td>` +
      `<td>${fmt(s.solved_pct, 0)}</td><td>${fmt(s.median_length, 3)}</td>` +
      `<td>${fmt(s.median_time_s, 3)}</td>` +
      (warm ? `<td>${fmt(s.median_warmup_s, 3)}</td>` : "") +
      (trivial ? `<td>${s.trivial_legs == null ? "-" : s.trivial_legs}</td>` : "") + "</tr>");
  }
  $("results-title").textContent = `Comparison results: ${res.name}`;
  $("results-table").innerHTML = rows.join("");
  $("results").hidden = false;
  conditionsView(res.conditions);
  drawCharts(res);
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
  // each planner's first solved run of the comparison, over the track (replacing any shown)
  state.paths = state.paths.filter((p) => !p.comparison);
  const seen = new Set();
  for (const run of res.runs) {
    if (!run.solved || seen.has(run.label) || !run.waypoints || !run.waypoints.length) continue;
    seen.add(run.label);
    state.paths.push({ name: `${run.label} (comparison, seed ${run.seed})`, comparison: true,
      waypoints: run.waypoints, length: run.length, color: colorOf(run.planner) });
  }
  draw();
}

// ---- charts: per track, one bar per planner config; dots are the single runs --------
function niceMax(v) {
  if (!(v > 0)) return 1;
  const p = Math.pow(10, Math.floor(Math.log10(v)));
  return [1, 2, 2.5, 5, 10].map((m) => m * p).find((m) => m >= v);
}

function barChart(id, summary, runs, value, runValue, fixedMax) {
  const cv = $(id), ctx = cv.getContext("2d");
  ctx.clearRect(0, 0, cv.width, cv.height);
  const tracks = [...new Set(summary.map((s) => s.track))];
  const labels = [...new Set(summary.map((s) => s.label))];
  const vals = summary.map(value).filter((v) => v != null);
  const dots = runs.map(runValue).filter((v) => v != null);
  const top = fixedMax || niceMax(Math.max(0, ...vals, ...dots) * 1.05);
  const L = 56, R = 12, T = 14, B = 48, W = cv.width - L - R, H = cv.height - T - B;
  const Y = (v) => T + H - (Math.min(v, top) / top) * H;
  ctx.font = "12px sans-serif";
  ctx.strokeStyle = "#ccc";
  ctx.fillStyle = "#333";
  ctx.textAlign = "right";
  for (let i = 0; i <= 4; i++) {
    const v = (top * i) / 4, y = Y(v);
    ctx.beginPath(); ctx.moveTo(L, y); ctx.lineTo(L + W, y); ctx.stroke();
    ctx.fillText(String(Number(v.toPrecision(3))), L - 6, y + 4);
  }
  const gw = W / Math.max(1, tracks.length), bw = Math.min(48, (gw * 0.8) / labels.length);
  let bars = 0;
  tracks.forEach((t, ti) => {
    const x0 = L + ti * gw + (gw - bw * labels.length) / 2;
    labels.forEach((lab, li) => {
      const s = summary.find((x) => x.track === t && x.label === lab);
      if (!s) return;
      const v = value(s), x = x0 + li * bw;
      ctx.fillStyle = colorOf(s.planner);
      if (v != null) { ctx.fillRect(x + 2, Y(v), bw - 4, T + H - Y(v)); bars++; }
      ctx.fillStyle = "#222";
      for (const r of runs.filter((r) => r.track === t && r.label === lab)) {
        const rv = runValue(r);
        if (rv == null) continue;
        ctx.beginPath(); ctx.arc(x + bw / 2, Y(rv), 2.5, 0, 2 * Math.PI); ctx.fill();
      }
      ctx.textAlign = "center";
      ctx.fillStyle = "#333";
      if (v != null) ctx.fillText(v >= 100 ? v.toFixed(0) : v.toPrecision(3), x + bw / 2, Y(v) - 3);
    });
    ctx.textAlign = "center";
    ctx.fillStyle = "#111";
    ctx.font = "bold 12px sans-serif";
    ctx.fillText(t, L + ti * gw + gw / 2, T + H + 18);
    ctx.font = "12px sans-serif";
  });
  // legend under the axis
  let lx = L;
  ctx.textAlign = "left";
  for (const lab of labels) {
    const s = summary.find((x) => x.label === lab);
    ctx.fillStyle = colorOf(s.planner);
    ctx.fillRect(lx, T + H + 28, 10, 10);
    ctx.fillStyle = "#333";
    ctx.fillText(lab, lx + 14, T + H + 37);
    lx += 22 + ctx.measureText(lab).width;
  }
  ctx.strokeStyle = "#666";
  ctx.beginPath(); ctx.moveTo(L, T); ctx.lineTo(L, T + H); ctx.lineTo(L + W, T + H); ctx.stroke();
  cv.dataset.bars = String(bars);
}

function drawCharts(res) {
  const num = (v) => (v == null || !isFinite(v) ? null : Number(v));
  barChart("chart-time", res.summary, res.runs, (s) => num(s.median_time_s),
    (r) => num(r.planning_time_s));
  barChart("chart-length", res.summary, res.runs, (s) => num(s.median_length),
    (r) => (r.solved ? num(r.length) : null));
  barChart("chart-solved", res.summary, [], (s) => num(s.solved_pct), () => null, 100);
}

// ---- the jobs list, a page at a time --------------------------------------------------
async function listJobs() {
  try {
    const before = state.jobsBefore[state.jobsBefore.length - 1];
    const q = `?limit=${JOBS_PAGE}` + (before ? `&before=${encodeURIComponent(before)}` : "");
    const page = await api("GET", "/api/jobs" + q);
    const ul = $("job-list");
    ul.innerHTML = "";
    for (const j of page.jobs) {
      const li = document.createElement("li"), a = document.createElement("a");
      a.href = "#";
      a.className = "job";
      a.textContent = `${j.name} ${j.status} ${j.done}/${j.total}`;
      a.addEventListener("click", (e) => {
        e.preventDefault();
        const go = j.status === "done" && j.kind === "bench" ? showResults(j.id)
          : watch(j.id, "job-status", `job ${j.id}`, true);
        go.catch((err) => setStatus("job-status", err.message, true));
      });
      li.appendChild(a);
      if (j.status === "running" || j.status === "queued") {
        const c = document.createElement("a");
        c.href = "#";
        c.className = "cancel";
        c.textContent = "cancel";
        c.addEventListener("click", (e) => { e.preventDefault(); cancelJob(j.id); });
        li.appendChild(c);
      }
      ul.appendChild(li);
    }
    $("jobs-older").disabled = !page.next;
    $("jobs-older").onclick = () => { state.jobsBefore.push(page.next); listJobs(); };
    $("jobs-newer").disabled = state.jobsBefore.length <= 1;
    $("jobs-newer").onclick = () => { state.jobsBefore.pop(); listJobs(); };
  } catch (e) { /* the token may be missing; the status line of the action says so */ }
}

// ---- start ---------------------------------------------------------------------------
async function refresh() {
  try {
    const [tracks, planners] = await Promise.all([api("GET", "/api/tracks"),
      api("GET", "/api/planners")]);
    $("track-select").innerHTML = tracks.map((t) =>
      `<option value="${esc(t.name)}"${t.default ? " selected" : ""}>${esc(t.name)} ` +
      `(${esc(t.format)}, ${t.gates} gates)</option>`).join("");
    state.planners = planners;
    for (const p of planners) state.colors[p.name] = p.color;
    const available = planners.filter((p) => p.available).length;
    $("planner-count").textContent = `(${planners.length} registered, ${available} available)`;
    $("planner-list").innerHTML = planners.map((p) => {
      const why = p.available ? p.description : `unavailable: ${p.reason}`;
      return `<label class="${p.available ? "" : "unavailable"}" title="${esc(why)}">` +
        `<input type="checkbox" value="${esc(p.name)}"` +
        `${p.name === "biased-rrtstar" ? " checked" : ""}${p.available ? "" : " disabled"}>` +
        `<span class="swatch" style="background:${p.color}"></span>${esc(p.name)}</label>`;
    }).join("");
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
