"use strict";
// tilecast dashboard: a dependency-free single page app embedded in the coordinator.
// Routes: #/jobs (default), #/jobs/<id>, #/workers, #/login. Everything talks to the same-origin /api.
// Server strings only ever reach the page through textContent or attributes, never through innerHTML.

// ---------------------------------------------------------------- helpers

// h("tag", {attr: value, onclick: fn, dataset: {...}}, ...children): children may be strings (become text nodes).
function h(tag, props = {}, ...kids) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(props)) {
    if (v == null || v === false) continue;
    if (k === "class") e.className = v;
    else if (k === "dataset") Object.assign(e.dataset, v);
    else if (typeof v === "function") e.addEventListener(k.replace(/^on/, ""), v);
    else e.setAttribute(k, v === true ? "" : String(v));
  }
  for (const c of kids.flat(Infinity)) if (c != null && c !== false) e.append(c instanceof Node ? c : String(c));
  return e;
}

const num = (v) => Number(v ?? 0) || 0;  // protobuf JSON writes int64 as strings; absent means 0
const pad = (n) => String(n).padStart(2, "0");
const TERMINAL = new Set(["JOB_STATE_COMPLETED", "JOB_STATE_FAILED", "JOB_STATE_CANCELLED"]);
const JOB_STATES = ["JOB_STATE_QUEUED", "JOB_STATE_RUNNING", "JOB_STATE_COMPLETED", "JOB_STATE_FAILED", "JOB_STATE_CANCELLED"];

function shortState(s) { return (s || "UNSPECIFIED").replace(/^(JOB|WORKER)_STATE_/, ""); }
function stateChip(s, id) { return h("span", {id, class: `state s-${shortState(s).toLowerCase()}`}, shortState(s)); }

// Local wall-clock time; the date is left out for today so tables stay narrow.
function fmtTime(ts) {
  if (!ts) return "—";
  const d = new Date(ts);
  if (isNaN(d)) return "—";
  const t = `${pad(d.getHours())}:${pad(d.getMinutes())}:${pad(d.getSeconds())}`;
  return d.toDateString() === new Date().toDateString() ? t : `${d.getFullYear()}-${pad(d.getMonth() + 1)}-${pad(d.getDate())} ${t}`;
}
function fmtSeconds(s) {
  if (!isFinite(s) || s < 0) return "—";
  if (s < 60) return `${s.toFixed(1)} s`;
  const m = Math.floor(s / 60);
  return m < 60 ? `${m} min ${Math.round(s % 60)} s` : `${Math.floor(m / 60)} h ${m % 60} min`;
}
const fmtDuration = (d) => (d ? fmtSeconds(parseFloat(d)) : "—");  // protobuf Duration JSON: "12.5s"
function fmtSI(v, unit = "") {
  v = Number(v) || 0;
  for (const [p, f] of [["G", 1e9], ["M", 1e6], ["k", 1e3]]) if (Math.abs(v) >= f) return `${(v / f).toFixed(2)} ${p}${unit}`;
  return `${v.toFixed(v % 1 ? 1 : 0)} ${unit}`.trim();
}
function fmtBytes(n) {
  n = num(n);
  for (const [p, f] of [["GiB", 2 ** 30], ["MiB", 2 ** 20], ["KiB", 1024]]) if (n >= f) return `${(n / f).toFixed(1)} ${p}`;
  return `${n} B`;
}
function fmtMicros(v) { return v < 10 ? v.toFixed(2) : v < 100 ? v.toFixed(1) : v.toFixed(0); }

function progressBar(done, total) {
  const pct = total > 0 ? Math.min(100, (100 * done) / total) : 0;
  const fill = h("span");
  fill.style.width = `${pct}%`;
  return h("span", {class: "progress"}, h("span", {class: "bar"}, fill), h("span", {class: "ptext"}, `${done}/${total}`));
}

// Updates a <tbody> in place, one row per item keyed by data-<key>, so the 2 s refreshes keep row identity
// (selenium handles, hover, a half-done click); `fill` runs only when the row's content signature changed.
function syncRows(tbody, items, key, idOf, sigOf, fill) {
  const old = new Map([...tbody.rows].map((r) => [r.dataset[key], r]));
  items.forEach((item, i) => {
    const id = idOf(item);
    let row = old.get(id);
    if (row) old.delete(id);
    else (row = h("tr")).dataset[key] = id;
    const sig = sigOf(item);
    if (row._sig !== sig) { row._sig = sig; fill(row, item); }
    if (tbody.rows[i] !== row) tbody.insertBefore(row, tbody.rows[i] || null);
  });
  for (const r of old.values()) r.remove();
}

// ---------------------------------------------------------------- API

let session = null;  // {user, role, csrf, auth}

class ApiError extends Error {
  constructor(status, code, message) { super(message); this.status = status; this.code = code; }
}

async function api(path, {method = "GET", body} = {}) {
  const opts = {method, credentials: "same-origin", headers: {Accept: "application/json"}};
  if (method !== "GET") {
    opts.headers["Content-Type"] = "application/json";
    opts.headers["X-CSRF-Token"] = session?.csrf ?? "";
    opts.body = JSON.stringify(body ?? {});
  }
  let res;
  try { res = await fetch(path, opts); } catch {
    throw new ApiError(0, "UNAVAILABLE", "coordinator unreachable (network error)");
  }
  const text = res.status === 204 ? "" : await res.text();
  let data = null;
  try { data = text ? JSON.parse(text) : null; } catch { /* a proxy's HTML error page: fall back to the status */ }
  if (!res.ok) {
    // A 401 from anything but the session probes means the session expired: back to the login page.
    if (res.status === 401 && path !== "/api/login" && path !== "/api/session") signedOut();
    throw new ApiError(res.status, data?.code ?? "", data?.error ?? `HTTP ${res.status} ${res.statusText}`);
  }
  return data;
}

function signedOut() {
  session = null;
  showNav();
  if (location.hash !== "#/login") location.hash = "#/login";
}

function showNav() {
  const nav = document.getElementById("nav");
  nav.hidden = !session;
  if (!session) return;
  document.getElementById("nav-user").textContent = session.user || "anonymous";
  document.getElementById("nav-role").textContent = session.role || (session.auth ? "user" : "no auth");
  document.getElementById("logout-button").hidden = !session.auth;  // --no-auth: nothing to log out of
}

document.getElementById("logout-button").addEventListener("click", async () => {
  try { await api("/api/logout", {method: "POST"}); } catch { /* signed out locally either way */ }
  signedOut();
});

// ---------------------------------------------------------------- router

// One Page per visited route: it owns the route's timers and streams, all stopped when the route changes.
class Page {
  constructor() { this.alive = true; this.cleanups = []; }
  onClose(fn) { this.cleanups.push(fn); }
  close() { this.alive = false; for (const f of this.cleanups) f(); }
  // Runs fn now and again ms after each run ends, so a slow coordinator never piles up requests.
  every(ms, fn) {
    let t = 0;
    const tick = async () => {
      try { await fn(); } catch (e) { console.warn(e); }
      if (this.alive) t = setTimeout(tick, ms);
    };
    this.onClose(() => clearTimeout(t));
    tick();
  }
}

const ROUTES = [
  [/^\/jobs\/?$/, "jobs", renderJobs],
  [/^\/jobs\/([^/]+)\/?$/, "job", renderJob],
  [/^\/workers\/?$/, "workers", renderWorkers],
  [/^\/login\/?$/, "login", renderLogin],
];
let page = null;

async function route() {
  page?.close();
  const me = (page = new Page());
  const main = document.getElementById("app");
  const path = location.hash.replace(/^#/, "") || "/jobs";
  const hit = ROUTES.find(([re]) => re.test(path));
  if (!hit) { location.replace("#/jobs"); return; }
  const [re, name, render] = hit;
  if (!session) {
    try { session = await api("/api/session"); } catch (e) {
      if (!me.alive) return;
      if (e.status !== 401) return renderUnavailable(main, me, e);
    }
    if (!me.alive) return;
  }
  if (!session && name !== "login") { location.replace("#/login"); return; }
  if (session && !session.auth && name === "login") { location.replace("#/jobs"); return; }
  showNav();
  document.body.dataset.page = name;
  for (const a of document.querySelectorAll("#nav nav a")) a.classList.toggle("active", a.id === `nav-${name.replace(/^job$/, "jobs")}`);
  main.replaceChildren();
  render(main, me, ...path.match(re).slice(1).map(decodeURIComponent));
}

function renderUnavailable(main, me, err) {
  document.body.dataset.page = "error";
  main.replaceChildren(h("p", {class: "error", id: "page-error"}, `Cannot reach the coordinator: ${err.message}. Retrying…`));
  const t = setTimeout(route, 3000);
  me.onClose(() => clearTimeout(t));
}

// ---------------------------------------------------------------- login

function renderLogin(main) {
  const token = h("input", {id: "login-token", type: "password", autocomplete: "current-password", placeholder: "API token", autofocus: true});
  const button = h("button", {id: "login-button", type: "submit"}, "Log in");
  const err = h("p", {id: "login-error", class: "error"});
  const form = h("form", {class: "login card", onsubmit: async (e) => {
    e.preventDefault();
    err.textContent = "";
    if (!token.value) { err.textContent = "token: enter your API token"; return; }
    button.disabled = true;
    try {
      session = await api("/api/login", {method: "POST", body: {token: token.value}});
      location.hash = "#/jobs";
    } catch (ex) {
      err.textContent = ex.message;
      token.select();
    } finally { button.disabled = false; }
  }}, h("h1", {}, "tilecast"), h("p", {class: "muted"}, "Sign in with your API token."), token, button, err);
  main.append(form);
  token.focus();
}

// ---------------------------------------------------------------- jobs list

let jobsFilter = "";  // kept while the page lives, so going back to the list keeps the filter

function renderJobs(main, page) {
  let tokens = [""];  // page_token of every page visited since the first; the last one is shown
  let nextToken = "", seq = 0;
  const filter = h("select", {id: "state-filter", onchange: () => { jobsFilter = filter.value; tokens = [""]; load(); }},
    h("option", {value: ""}, "All states"), JOB_STATES.map((s) => h("option", {value: s}, shortState(s))));
  filter.value = jobsFilter;
  const tbody = h("tbody");
  const cols = ["ID", "Label", "Owner", "State", "Progress", "Priority", "Created", "Started", "Ended"];
  const empty = h("p", {class: "muted empty", hidden: true}, "No jobs.");
  const err = h("p", {id: "page-error", class: "error"});
  const first = h("button", {id: "first-page", type: "button", onclick: () => { tokens = [""]; load(); }}, "« First");
  const next = h("button", {id: "next-page", type: "button", onclick: () => { if (nextToken) { tokens.push(nextToken); load(); } }}, "Next »");
  const where = h("span", {class: "muted"});
  main.append(
    h("div", {class: "toolbar"}, h("h1", {}, "Jobs"), h("label", {}, "State ", filter)),
    err,
    h("table", {id: "jobs-table", class: "grid"}, h("thead", {}, h("tr", {}, cols.map((c) => h("th", {}, c)))), tbody),
    empty,
    h("div", {class: "pager"}, first, where, next));

  async function load() {
    const mine = ++seq;  // a filter change or page click overtakes an older poll still in flight
    const q = new URLSearchParams({page_size: "20"});
    if (jobsFilter) q.set("state", jobsFilter);
    if (tokens[tokens.length - 1]) q.set("page_token", tokens[tokens.length - 1]);
    let data;
    try { data = await api(`/api/jobs?${q}`); } catch (e) {
      if (mine === seq && page.alive) err.textContent = e.message;
      return;
    }
    if (mine !== seq || !page.alive) return;
    err.textContent = "";
    const jobs = data?.jobs ?? [];
    nextToken = data?.next_page_token ?? "";
    syncRows(tbody, jobs, "jobId", (j) => j.job_id, JSON.stringify, fillJobRow);
    empty.hidden = jobs.length > 0;
    next.disabled = !nextToken;
    first.disabled = tokens.length === 1;
    where.textContent = `Page ${tokens.length}`;
  }
  page.every(2000, load);
}

function fillJobRow(row, j) {
  const td = (...c) => h("td", {}, ...c);
  row.replaceChildren(
    td(h("a", {href: `#/jobs/${encodeURIComponent(j.job_id)}`}, j.job_id)),
    td(j.label || ""), td(j.owner || "—"), td(stateChip(j.state)),
    td(progressBar(num(j.tiles_done), num(j.tiles_total))),
    h("td", {class: "num"}, String(num(j.priority))),
    h("td", {title: j.create_time || ""}, fmtTime(j.create_time)),
    h("td", {title: j.start_time || ""}, fmtTime(j.start_time)),
    h("td", {title: j.end_time || ""}, fmtTime(j.end_time)));
}

// ---------------------------------------------------------------- colours

// 12 well-separated colours (Trubetskoy's list); worker i of the sorted ids gets PALETTE[i % 12].
const PALETTE = ["#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4",
  "#f032e6", "#bfef45", "#fabed4", "#469990", "#ffe119", "#9a6324"];
const jobWorkers = new Map();  // job id -> Set of every worker id seen for it during the page's life
let activeWorkers = new Set();  // the set of the job page now shown

function workerColor(id, ids = activeWorkers) {
  // An id not seen yet gets the colour of the place it would take in the sorted list.
  let i = 0;
  for (const w of ids) if (w < id) i++;
  return PALETTE[i % PALETTE.length];
}
window.tilecastWorkerColor = (id) => workerColor(String(id));

// Cividis-like ramp, dark blue -> yellow, perceptually even and readable for colour-blind users.
const HEAT = [[0, 32, 77], [49, 68, 107], [102, 104, 112], [149, 143, 120], [203, 186, 105], [255, 234, 70]];
function heatColor(t) {
  t = Math.min(1, Math.max(0, t)) * (HEAT.length - 1);
  const i = Math.min(Math.floor(t), HEAT.length - 2), f = t - i;
  return "#" + HEAT[i].map((a, k) => pad(Math.round(a + (HEAT[i + 1][k] - a) * f).toString(16))).join("");
}

// ---------------------------------------------------------------- pixels

function halfToFloat(x) {
  const s = x & 0x8000 ? -1 : 1, e = (x >> 10) & 0x1f, m = x & 0x3ff;
  if (e === 0) return s * m * 2 ** -24;  // zero and subnormals
  if (e === 31) return m ? NaN : s * Infinity;
  return s * (1 + m / 1024) * 2 ** (e - 15);
}
const HALF = new Float32Array(65536).map((_, i) => halfToFloat(i));  // every half is exact in a float32

// base64 of little-endian binary16 values -> Float32Array of the linear values.
function decodeHalves(b64) {
  const bin = atob(b64 || ""), n = bin.length >> 1, out = new Float32Array(n);
  for (let i = 0; i < n; i++) out[i] = HALF[bin.charCodeAt(2 * i) | (bin.charCodeAt(2 * i + 1) << 8)];
  return out;
}

// Linear -> sRGB byte, exactly as specified (tests reproduce it): exposure, optional Reinhard, sRGB curve.
function toByte(v, reinhard) {
  if (reinhard && v > 0) v = v / (1 + v);
  if (!(v > 0)) return 0;
  if (v >= 1) return 255;
  const e = v <= 0.0031308 ? 12.92 * v : 1.055 * Math.pow(v, 1 / 2.4) - 0.055;
  return Math.round(e * 255);
}

const rectOf = (a) => (a || [0, 0, 0, 0]).map(num);

// ---------------------------------------------------------------- one job

function renderJob(main, page, jobId) {
  const seen = jobWorkers.get(jobId) ?? new Set();
  jobWorkers.set(jobId, seen);
  activeWorkers = seen;
  page.onClose(() => { activeWorkers = new Set(); });

  let job = null, img = null, ended = false, es = null, tonemapSet = false;

  // --- header
  const stateEl = h("span", {id: "job-state", class: "state"});
  const progress = h("span", {id: "job-progress"});
  const live = h("span", {id: "live-status", class: "muted"});
  const facts = new Map();
  const factList = h("dl", {class: "facts"}, ["ETA", "Rays/s", "Owner", "Priority", "Queue position", "Scene", "Settings",
    "Format", "Created", "Started", "Ended"].map((k) => { const dd = h("dd"); facts.set(k, dd); return h("div", {}, h("dt", {}, k), dd); }));
  const setFact = (k, v) => { facts.get(k).textContent = v; facts.get(k).parentElement.hidden = v === null; };
  const labelEl = h("span", {class: "muted"});
  const jobErr = h("p", {id: "job-error", class: "error"});
  const actions = h("div", {id: "job-actions", class: "actions"});
  const download = h("span");
  const actionErr = h("p", {id: "action-error", class: "error"});

  // --- image controls
  const exposure = h("input", {id: "exposure", type: "range", min: "-8", max: "8", step: "0.5", value: "0"});
  const expOut = h("output", {}, "0 EV");
  const tonemap = h("select", {id: "tonemap"}, h("option", {value: "clip"}, "clip"), h("option", {value: "reinhard"}, "reinhard"));
  const overlayMode = h("select", {id: "overlay-mode"}, ["none", "worker", "time"].map((m) => h("option", {value: m}, m)));
  const timeMin = h("span", {id: "time-min"}), timeMax = h("span", {id: "time-max"}), ramp = h("span", {class: "ramp"});
  ramp.style.background = `linear-gradient(to right, ${HEAT.map((c, i) => `rgb(${c}) ${(100 * i) / (HEAT.length - 1)}%`).join(", ")})`;
  const timeLegend = h("span", {id: "time-legend", hidden: true}, timeMin, ramp, timeMax, " µs/px");

  const canvas = h("canvas", {id: "image-canvas", width: "0", height: "0"});
  const overlay = h("canvas", {id: "overlay-canvas", width: "0", height: "0"});
  // willReadFrequently: tests and tools read these pixels back; a CPU-side bitmap keeps that cheap and silent.
  const ctx = canvas.getContext("2d", {willReadFrequently: true}), octx = overlay.getContext("2d", {willReadFrequently: true});
  const wrap = h("div", {class: "canvas-wrap", hidden: true}, canvas, overlay);  // shown from the first snapshot
  const stage = h("div", {class: "stage"}, wrap);
  const tileInfo = h("p", {id: "tile-info", class: "muted"}, "\u00a0");
  const legendBody = h("tbody");

  main.append(
    h("p", {class: "crumbs"}, h("a", {href: "#/jobs"}, "← Jobs")),
    h("div", {class: "job-head"},
      h("h1", {}, h("span", {id: "job-id"}, jobId), " ", labelEl),
      h("div", {class: "statusline"}, stateEl, progress, live),
      factList, jobErr, h("div", {class: "actionbar"}, actions, download), actionErr),
    h("div", {class: "job-body"},
      h("div", {class: "viewer"},
        h("div", {class: "toolbar controls"},
          h("label", {}, "Exposure ", exposure, expOut), h("label", {}, "Tone map ", tonemap),
          h("label", {}, "Overlay ", overlayMode), timeLegend),
        stage, tileInfo),
      h("aside", {class: "card"}, h("h2", {}, "Workers"),
        h("table", {id: "worker-legend", class: "grid"}, h("thead", {}, h("tr", {}, h("th"), h("th", {}, "Worker"), h("th", {class: "num"}, "Tiles"))), legendBody))));

  // --- job status
  function showJob(j) {
    job = j;
    stateEl.textContent = j.state || "JOB_STATE_UNSPECIFIED";
    stateEl.className = `state s-${shortState(j.state).toLowerCase()}`;
    labelEl.textContent = j.label || "";
    progress.replaceChildren(progressBar(num(j.tiles_done), num(j.tiles_total)),
      num(j.tiles_in_flight) ? h("span", {class: "muted"}, ` ${num(j.tiles_in_flight)} in flight`) : "");
    const running = j.state === "JOB_STATE_RUNNING";
    setFact("ETA", running ? fmtDuration(j.eta) : null);
    setFact("Rays/s", num(j.rays_per_second) ? fmtSI(j.rays_per_second, "rays/s") : "—");
    setFact("Owner", j.owner || "anonymous");
    setFact("Priority", String(num(j.priority)));
    setFact("Queue position", j.state === "JOB_STATE_QUEUED" ? String(num(j.queue_position)) : null);
    setFact("Scene", j.scene_path || "—");
    const s = j.settings || {};
    setFact("Settings", `${num(s.width)}×${num(s.height)}, ${num(s.spp)} spp, tiles ${num(j.tile_size)} px`);
    setFact("Format", (j.format || "").replace(/^IMAGE_FORMAT_/, "") + (num(j.image_size_bytes) ? `, ${fmtBytes(j.image_size_bytes)}` : ""));
    setFact("Created", fmtTime(j.create_time));
    setFact("Started", fmtTime(j.start_time));
    setFact("Ended", j.end_time ? fmtTime(j.end_time) : null);
    jobErr.textContent = j.error || "";
    // HDR output gets Reinhard by default; set once, so a user's choice is never overridden.
    if (!tonemapSet) { tonemapSet = true; tonemap.value = j.format === "IMAGE_FORMAT_EXR" ? "reinhard" : "clip"; redrawImage(); }
    for (const w of j.worker_tiles || []) noteWorker(w.worker_id);
    updateActions();
    updateLegend();
  }

  // Action controls exist only while the user may act and the job can still change.
  function updateActions() {
    const canAct = job.can_act === true && !TERMINAL.has(job.state);
    if (canAct && !actions.firstChild) {
      const input = h("input", {id: "priority-input", type: "number", min: "-100", max: "100", step: "1", value: String(num(job.priority))});
      const cancel = h("button", {id: "cancel-button", type: "button", class: "danger"}, "Cancel job");
      cancel.addEventListener("click", () => act(cancel, "cancel", {}));
      // novalidate: range errors go to #action-error instead of the browser's own bubble.
      const form = h("form", {class: "priority", novalidate: true, onsubmit: (e) => {
        e.preventDefault();
        const p = Number(input.value);
        if (input.value === "" || !Number.isInteger(p) || p < -100 || p > 100) {
          actionErr.textContent = "priority: must be an integer from -100 to 100";
          return;
        }
        act(form.querySelector("button"), "priority", {priority: p}).then((j) => { if (j) input.value = String(num(j.priority)); });
      }}, h("label", {}, "Priority ", input), h("button", {id: "priority-button", type: "submit"}, "Set"));
      actions.replaceChildren(cancel, form);
    } else if (!canAct && actions.firstChild) {
      actions.replaceChildren();
    }
    const done = job.state === "JOB_STATE_COMPLETED";
    if (done && !download.firstChild) {
      download.append(h("a", {id: "download-link", class: "button", href: `/api/jobs/${encodeURIComponent(jobId)}/image`, download: true},
        `Download ${(job.format || "").replace(/^IMAGE_FORMAT_/, "").toLowerCase() || "image"}`));
    } else if (!done && download.firstChild) download.replaceChildren();
  }

  async function act(button, verb, body) {
    actionErr.textContent = "";
    button.disabled = true;
    try {
      const j = await api(`/api/jobs/${encodeURIComponent(jobId)}/${verb}`, {method: "POST", body});
      if (page.alive && j) showJob(j);
      return j;
    } catch (e) {
      if (page.alive) actionErr.textContent = e.message;
      return null;
    } finally { button.disabled = false; }
  }

  function noteWorker(id) {
    if (!id || seen.has(id)) return false;
    seen.add(id);
    return true;
  }

  function updateLegend() {
    const counts = new Map((job?.worker_tiles || []).map((w) => [w.worker_id, num(w.tiles)]));
    const ids = [...seen].sort();
    syncRows(legendBody, ids, "workerId", (id) => id, (id) => `${workerColor(id, seen)} ${counts.get(id) ?? 0}`, (row, id) => {
      const color = workerColor(id, seen);
      row.dataset.color = color;
      const sw = h("span", {class: "swatch"});
      sw.style.background = color;
      row.replaceChildren(h("td", {}, sw), h("td", {}, id), h("td", {class: "num"}, String(counts.get(id) ?? 0)));
    });
  }

  // --- image: linear floats + coverage mask of the display image, so tone changes re-encode without new data
  function resetImage(snap) {
    const dw = num(snap.display_width), dh = num(snap.display_height);
    img = {dw, dh, lin: new Float32Array(dw * dh * 4), mask: new Uint8Array(dw * dh), tiles: []};
    for (const c of [canvas, overlay]) { c.width = dw; c.height = dh; }  // also clears both bitmaps
    delete canvas.dataset.complete;
    const full = decodeHalves(snap.rgba);
    for (const t of snap.tiles || []) storeTile(t, full, dw, 0, 0);
    canvas.dataset.tiles = String(img.tiles.length);
    wrap.hidden = false;
    fitCanvas();
    redrawImage();
    updateLegend();
    redrawOverlay();
  }

  // Copies a tile's display rect from src (rows of `stride` pixels whose first pixel is display (ox, oy)).
  function storeTile(t, src, stride, ox, oy) {
    const [u0, v0, u1, v1] = rectOf(t.display);
    const x0 = Math.max(0, u0), y0 = Math.max(0, v0), x1 = Math.min(img.dw, u1), y1 = Math.min(img.dh, v1);
    img.tiles.push({rect: rectOf(t.rect), display: [x0, y0, x1, y1], worker_id: t.worker_id || "", render_micros: num(t.render_micros)});
    noteWorker(t.worker_id);
    if (x1 <= x0 || y1 <= y0) return null;
    if (src.length < ((y1 - 1 - oy) * stride + (x1 - ox)) * 4) { console.warn("tile pixels too short", t.display); return null; }
    for (let y = y0; y < y1; y++) {
      const s = ((y - oy) * stride + (x0 - ox)) * 4;
      img.lin.set(src.subarray(s, s + (x1 - x0) * 4), (y * img.dw + x0) * 4);
      img.mask.fill(1, y * img.dw + x0, y * img.dw + x1);
    }
    return [x0, y0, x1, y1];
  }

  // Encodes display pixels [x0,x1)×[y0,y1) into image-canvas; pixels not rendered yet stay transparent
  // so the CSS checkerboard behind the canvas shows through.
  function encodeRect(x0, y0, x1, y1) {
    const w = x1 - x0, hh = y1 - y0;
    if (w <= 0 || hh <= 0) return;
    const out = ctx.createImageData(w, hh), o = out.data, {lin, mask, dw} = img;
    const scale = Math.pow(2, Number(exposure.value)), reinhard = tonemap.value === "reinhard";
    for (let y = 0; y < hh; y++) {
      for (let x = 0; x < w; x++) {
        const d = (y0 + y) * dw + x0 + x;
        if (!mask[d]) continue;
        const p = (y * w + x) * 4;
        o[p] = toByte(lin[d * 4] * scale, reinhard);
        o[p + 1] = toByte(lin[d * 4 + 1] * scale, reinhard);
        o[p + 2] = toByte(lin[d * 4 + 2] * scale, reinhard);
        o[p + 3] = 255;
      }
    }
    ctx.putImageData(out, x0, y0);
  }
  function redrawImage() { if (img) encodeRect(0, 0, img.dw, img.dh); }

  function onTiles(data) {
    if (!img) return;  // tiles always follow a snapshot; without one there is no image to add them to
    for (const t of data.tiles || []) {
      const [u0, v0, u1] = rectOf(t.display);
      const r = storeTile(t, decodeHalves(t.rgba), u1 - u0, u0, v0);
      if (r) encodeRect(...r);  // only the tile's own rect, never the whole canvas
    }
    canvas.dataset.tiles = String(img.tiles.length);
    updateLegend();
    redrawOverlay();  // fillRects are cheap; a new worker or a new min/max cost can change every tile's colour
  }

  // Render cost per image pixel, for the "time" overlay.
  const costOf = (t) => { const [x0, y0, x1, y1] = t.rect, a = (x1 - x0) * (y1 - y0); return a > 0 ? t.render_micros / a : 0; };

  function redrawOverlay() {
    octx.clearRect(0, 0, overlay.width, overlay.height);
    const mode = overlayMode.value;
    timeLegend.hidden = mode !== "time";
    if (!img || mode === "none") return;
    let lo = Infinity, hi = -Infinity;
    if (mode === "time") {
      for (const t of img.tiles) { const c = costOf(t); if (c > 0) { lo = Math.min(lo, c); hi = Math.max(hi, c); } }
      timeMin.textContent = lo <= hi ? fmtMicros(lo) : "—";
      timeMax.textContent = lo <= hi ? fmtMicros(hi) : "—";
    }
    const llo = Math.log(lo), span = Math.log(hi) - llo;
    for (const t of img.tiles) {
      let color;
      if (mode === "worker") {
        if (!t.worker_id) continue;  // e.g. a finished image sent as one tile: no worker to show
        color = workerColor(t.worker_id, seen);
      } else {
        const c = costOf(t);
        if (!(c > 0)) continue;  // unknown cost
        color = heatColor(span > 0 ? (Math.log(c) - llo) / span : 0.5);
      }
      const [x0, y0, x1, y1] = t.display;
      octx.fillStyle = color;
      octx.fillRect(x0, y0, x1 - x0, y1 - y0);
    }
  }

  // Scales both canvases together (CSS only; the bitmaps keep display_width × display_height).
  function fitCanvas() {
    if (!img || !img.dw || !img.dh) return;
    const top = stage.getBoundingClientRect().top + window.scrollY;
    const availW = stage.clientWidth || 640, availH = Math.max(240, window.innerHeight - Math.min(top, 360) - 40);
    const s = Math.min(availW / img.dw, availH / img.dh);
    wrap.style.width = `${Math.max(1, Math.floor(img.dw * s))}px`;
    wrap.style.height = `${Math.max(1, Math.floor(img.dh * s))}px`;
  }
  window.addEventListener("resize", fitCanvas);
  page.onClose(() => window.removeEventListener("resize", fitCanvas));

  const showEV = () => { expOut.textContent = `${Number(exposure.value) > 0 ? "+" : ""}${exposure.value} EV`; };
  exposure.addEventListener("input", () => {
    showEV();
    if (!exposure._raf) exposure._raf = requestAnimationFrame(() => { exposure._raf = 0; redrawImage(); });  // coalesce drags
  });
  exposure.addEventListener("change", () => { showEV(); redrawImage(); });  // synchronous, so the canvas is current right after a change
  tonemap.addEventListener("change", redrawImage);
  overlayMode.addEventListener("change", redrawOverlay);

  // Hovering shows which tile is under the pointer (the overlay canvas ignores the pointer).
  canvas.addEventListener("mousemove", (e) => {
    if (!img || !img.dw) return;
    const r = canvas.getBoundingClientRect();
    const x = ((e.clientX - r.left) * img.dw) / r.width, y = ((e.clientY - r.top) * img.dh) / r.height;
    let t = null;  // the newest tile under the pointer
    for (const c of img.tiles) { const [a, b, cc, d] = c.display; if (x >= a && x < cc && y >= b && y < d) t = c; }
    tileInfo.textContent = t
      ? `tile [${t.rect.join(", ")}] · ${t.worker_id || "no worker"} · ${(t.render_micros / 1000).toFixed(1)} ms · ${fmtMicros(costOf(t))} µs/px`
      : "not rendered yet";
  });
  canvas.addEventListener("mouseleave", () => { tileInfo.textContent = "\u00a0"; });

  // --- live stream. EventSource reconnects by itself; each (re)connection starts with a snapshot.
  const handle = (fn) => (ev) => { if (!page.alive) return; try { fn(JSON.parse(ev.data)); } catch (e) { console.warn(ev.type, e); } };
  function connect() {
    es = new EventSource(`/api/jobs/${encodeURIComponent(jobId)}/events`);
    es.onopen = () => { live.textContent = "● live"; };
    es.addEventListener("snapshot", handle(resetImage));
    es.addEventListener("tiles", handle(onTiles));
    es.addEventListener("status", handle(showJob));
    es.addEventListener("end", handle((j) => {
      ended = true;
      es.close();  // otherwise EventSource would reconnect forever
      showJob(j);
      live.textContent = "";
      if (j.state === "JOB_STATE_COMPLETED" && img && img.mask.length && img.mask.every((m) => m === 1)) canvas.dataset.complete = "true";
    }));
    es.onerror = () => {
      if (ended || !page.alive) return;
      if (es.readyState !== EventSource.CLOSED) { live.textContent = "reconnecting…"; return; }
      // The browser gave up (e.g. an HTTP error instead of a stream): check why, then try again.
      live.textContent = "disconnected, retrying…";
      const t = setTimeout(start, 3000);
      page.onClose(() => clearTimeout(t));
    };
  }
  page.onClose(() => es?.close());

  async function start() {
    try {
      const j = await api(`/api/jobs/${encodeURIComponent(jobId)}`);
      if (!page.alive) return;
      showJob(j);
      connect();
    } catch (e) {
      if (!page.alive || e.status === 401) return;
      jobErr.textContent = e.message;
      if (e.status !== 404 && e.status !== 403) { const t = setTimeout(start, 3000); page.onClose(() => clearTimeout(t)); }
    }
  }
  start();
}

// ---------------------------------------------------------------- workers

function renderWorkers(main, page) {
  const prev = new Map();  // worker id -> {credited, at}: tiles/s comes from the change between polls
  const err = h("p", {id: "page-error", class: "error"});
  const stats = h("dl", {id: "worker-stats", class: "facts"});
  const tbody = h("tbody");
  const cols = ["Worker", "Name", "State", "Threads", "In flight / window", "Tiles/s", "Tiles credited", "Cached scenes", "Last heartbeat"];
  const table = h("table", {id: "workers-table", class: "grid"}, h("thead", {}, h("tr", {}, cols.map((c) => h("th", {}, c)))), tbody);
  const empty = h("p", {class: "muted empty", hidden: true}, "No workers connected.");
  main.append(h("div", {class: "toolbar"}, h("h1", {}, "Workers")), err, stats, table, empty);

  page.every(2000, async () => {
    let data;
    try { data = await api("/api/workers"); } catch (e) {
      if (page.alive) { err.textContent = e.message; table.hidden = true; stats.hidden = true; }
      return;
    }
    if (!page.alive) return;
    err.textContent = "";
    table.hidden = stats.hidden = false;
    const now = performance.now(), workers = data?.workers ?? [];
    const rows = workers.map((w) => {
      const credited = num(w.tiles_credited), p = prev.get(w.worker_id);
      prev.set(w.worker_id, {credited, at: now});
      const rate = p && now > p.at ? Math.max(0, (credited - p.credited) / ((now - p.at) / 1000)) : null;
      const seen = Date.parse(w.last_seen_time);
      return {w, credited, rate, ago: isNaN(seen) ? null : Math.max(0, (Date.now() - seen) / 1000)};
    });
    syncRows(tbody, rows, "workerId", (r) => r.w.worker_id, (r) => JSON.stringify([r.w, r.rate, r.ago?.toFixed(0)]), fillWorkerRow);
    empty.hidden = workers.length > 0;
    stats.replaceChildren(...Object.entries(data?.stats ?? {}).map(([k, v]) =>
      h("div", {}, h("dt", {}, k.replace(/_/g, " ")), h("dd", {}, typeof v === "object" ? JSON.stringify(v) : String(v)))));
  });
}

function fillWorkerRow(row, {w, credited, rate, ago}) {
  const c = w.counters || {}, scenes = w.cached_scenes || [];
  const td = (...k) => h("td", {}, ...k), n = (v) => h("td", {class: "num"}, v);
  row.replaceChildren(
    td(h("code", {}, w.worker_id)),
    td(w.name || "", h("div", {class: "muted small"}, w.peer || "")),
    td(stateChip(w.state)),
    n(String(num(w.threads))),
    n(`${num(w.tiles_in_flight)} / ${num(w.window)}`),
    n(rate === null ? "—" : rate.toFixed(2)),
    n(String(credited)),
    td(h("ul", {class: "scenes", title: scenes.join("\n")}, scenes.slice(0, 4).map((s) => h("li", {}, s)),
      scenes.length > 4 ? h("li", {class: "muted"}, `+${scenes.length - 4} more`) : null),
    h("div", {class: "muted small"}, `${num(c.scene_builds)} builds · ${num(c.scene_cache_hits)} hits · ${num(c.tiles_rendered)} rendered`)),
    h("td", {title: w.last_seen_time || ""}, ago === null ? "—" : `${ago.toFixed(0)} s ago`));
}

// ---------------------------------------------------------------- boot

window.addEventListener("hashchange", route);
route();
