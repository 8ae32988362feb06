// snakecpg dashboard page: status polling, controls and the runs table, on top of the REST API
// (the curves are in curves.js, the timeline in timeline.js, the Floor card in floor.js).
// Nothing is fetched from anywhere but this server (and the viser view, from its own port).
"use strict";

const TOKEN_KEY = "snakecpg-token";
const STATUS_PERIOD_MS = 500;
const RUNS_PERIOD_MS = 5000;
const LOG_FILES = ["metrics.csv", "events.jsonl", "config.json", "summary.json", "film.mp4", "bundle.zip"];

const $ = (id) => document.getElementById(id);
const state = {
  info: null, status: null, lastRunId: null, failures: 0,
  maxFriction: null, plots: {}, curvesKey: null, tab: "weights",
  curvesRun: null, cursorT: null, // timeline.js: another run's curves on show, the time on show
};

// ------------------------------------------------------------------ API
function token() {
  return sessionStorage.getItem(TOKEN_KEY);
}

async function api(method, path, body) {
  const headers = {};
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const tok = token();
  if (tok && method !== "GET") headers["Authorization"] = "Bearer " + tok;
  const response = await fetch(path, {
    method,
    headers,
    body: body === undefined ? undefined : JSON.stringify(body),
    cache: "no-store",
  });
  let data = null;
  try {
    data = await response.json();
  } catch (_) {
    data = null;
  }
  if (!response.ok) {
    const err = new Error(errorText(response.status, data));
    err.status = response.status;
    if (response.status === 401) askToken();
    throw err;
  }
  return data;
}

function errorText(status, data) {
  if (data && typeof data.message === "string") return data.message;
  if (data && typeof data.detail === "string") return data.detail;
  if (data && Array.isArray(data.detail)) {
    return data.detail.map((d) => `${(d.loc || []).filter((p) => p !== "body").join(".") || "body"}: ${d.msg}`).join("; ");
  }
  return `request failed (HTTP ${status})`;
}

function say(el, text, kind) {
  el.textContent = text;
  el.className = "msg" + (kind ? " " + kind : "");
}

// ------------------------------------------------------------------ token
function askToken() {
  const dialog = $("token-dialog");
  if (!dialog.open) {
    $("token-input").value = "";
    dialog.showModal();
  }
}

function setupToken() {
  const dialog = $("token-dialog");
  dialog.addEventListener("close", () => {
    if (dialog.returnValue === "ok" && $("token-input").value.trim()) {
      sessionStorage.setItem(TOKEN_KEY, $("token-input").value.trim());
    }
    updateTokenUi();
  });
  $("token-btn").addEventListener("click", askToken);
  $("token-banner-btn").addEventListener("click", askToken);
}

function updateTokenUi() {
  const needed = state.info && state.info.token_required;
  const have = !!token();
  $("token-btn").hidden = !needed;
  $("token-btn").textContent = have ? "Change access token" : "Enter access token";
  $("token-banner").hidden = !needed || have;
}

// ------------------------------------------------------------------ status
function fmt(x, digits) {
  return typeof x === "number" && isFinite(x) ? x.toFixed(digits) : "—";
}

function fmtWeight(x) {
  return typeof x === "number" ? (x >= 0 ? "+" : "") + x.toFixed(5) : "—";
}

function renderStatus(st) {
  const stateEl = $("st-state");
  stateEl.textContent = st.state;
  stateEl.className = "state state-" + st.state;
  $("st-run").textContent = st.run_id || "no run";
  $("st-sim").textContent = st.run_id ? `${fmt(st.sim_time_s, 1)} / ${st.duration_s} s` : "—";
  const frac = st.duration_s ? Math.min(1, st.sim_time_s / st.duration_s) : 0;
  $("st-progress").style.width = (100 * frac).toFixed(2) + "%";
  $("st-rtf").textContent = st.run_id ? "×" + fmt(st.real_time_factor, 1) : "—";
  $("st-speed").textContent = st.speed;
  $("st-friction").textContent = st.friction == null ? "—" : String(st.friction);
  $("st-target").textContent = st.target_heading_deg == null ? "—" : st.target_heading_deg + "°";
  const w = st.weights;
  $("st-weights").textContent = w ? `${fmtWeight(w.w1)} ${fmtWeight(w.w2)} ${fmtWeight(w.w3)}` : "—";
  const f = st.features;
  $("st-features").textContent = f ? `${fmt(f.s3, 2)} · ${fmt(f.s4, 2)}` : "—";
  $("st-s1").textContent = f ? `${fmt(f.s1_deg, 1)}°` : "—";
  $("st-viewers").textContent = String(st.viewers);
  // The friction box shows the run's friction, unless someone is typing in it.
  const box = $("friction-value");
  if (st.friction != null && document.activeElement !== box) box.value = String(st.friction);
  const problem = st.failure || st.error;
  $("st-error").hidden = !problem;
  $("st-error").textContent = problem ? (st.failure ? "Run failed: " : "Error: ") + problem : "";

  const active = st.state === "running" || st.state === "paused";
  const pause = $("pause-btn");
  pause.disabled = !active;
  pause.textContent = st.state === "paused" ? "Resume" : "Pause";
  pause.dataset.action = st.state === "paused" ? "resume" : "pause";
  for (const b of document.querySelectorAll("#speed-group button")) {
    const label = b.dataset.speed === "max" ? "max" : "x" + b.dataset.speed;
    b.setAttribute("aria-pressed", String(label === st.speed));
  }
  for (const b of document.querySelectorAll(".preset")) {
    b.setAttribute("aria-pressed", String(Number(b.dataset.mu) === st.friction));
  }
  if (st.run_id !== state.lastRunId) {
    state.lastRunId = st.run_id;
    refreshRuns();
  }
  timelineStatus(st);
  floorStatus(st);
}

async function pollStatus() {
  try {
    const st = await api("GET", "/api/status");
    state.status = st;
    state.failures = 0;
    setConn(true);
    renderStatus(st);
  } catch (_) {
    state.failures += 1;
    if (state.failures >= 2) setConn(false);
  } finally {
    setTimeout(pollStatus, STATUS_PERIOD_MS);
  }
}

function setConn(ok) {
  const el = $("conn");
  el.textContent = ok ? "connected" : "server unreachable";
  el.className = "pill " + (ok ? "pill-ok" : "pill-bad");
}

// ------------------------------------------------------------------ controls
async function applyFriction(value) {
  const msg = $("friction-msg");
  const mu = Number(value);
  if (state.maxFriction == null) {
    say(msg, "not connected to the server yet", "bad");
    return;
  }
  if (String(value).trim() === "" || !isFinite(mu) || mu <= 0 || mu > state.maxFriction) {
    say(msg, `μ must be a number with 0 < μ ≤ ${state.maxFriction}.`, "bad");
    return;
  }
  say(msg, "applying…");
  try {
    const r = await api("POST", "/api/friction", { value: mu });
    say(msg, r.applied ? `μ = ${r.value} from t = ${fmt(r.applies_at_s, 1)} s.`
      : `μ = ${r.value} will apply when the run resumes (t = ${fmt(r.applies_at_s, 1)} s).`, "ok");
    $("friction-value").value = String(r.value);
  } catch (e) {
    say(msg, e.message, "bad");
  }
}

function setupControls() {
  $("friction-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    applyFriction($("friction-value").value);
  });
  for (const b of document.querySelectorAll(".preset")) {
    b.addEventListener("click", () => {
      $("friction-value").value = b.dataset.mu;
      applyFriction(b.dataset.mu);
    });
  }
  $("pause-btn").addEventListener("click", async () => {
    const action = $("pause-btn").dataset.action || "pause";
    try {
      renderStatus(await api("POST", "/api/" + action));
      say($("run-msg"), "");
    } catch (e) {
      say($("run-msg"), e.message, "bad");
    }
  });
  for (const b of document.querySelectorAll("#speed-group button")) {
    b.addEventListener("click", async () => {
      const factor = b.dataset.speed === "max" ? "max" : Number(b.dataset.speed);
      try {
        const r = await api("POST", "/api/speed", { factor });
        say($("run-msg"), "speed " + r.speed, "ok");
      } catch (e) {
        say($("run-msg"), e.message, "bad");
      }
    });
  }
  $("new-run-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const form = ev.target;
    const body = {};
    for (const name of ["seed", "duration_s", "target_heading_deg", "initial_heading_deg"]) {
      const raw = form.elements[name].value.trim();
      if (raw === "") continue;
      const num = Number(raw);
      if (!isFinite(num)) {
        say($("new-run-msg"), `${name}: not a number`, "bad");
        return;
      }
      body[name] = name === "seed" ? Math.trunc(num) : num;
    }
    const schedule = form.elements["friction_schedule"].value.trim();
    if (schedule) body.friction_schedule = schedule;
    const rule = form.elements["drive_rule"].value;
    if (rule) body.learner = { drive_rule: rule };
    const preset = form.elements["preset"].value;
    if (preset) body.preset = preset;
    say($("new-run-msg"), "starting…");
    try {
      const r = await api("POST", "/api/runs", body);
      say($("new-run-msg"), "started " + r.run_id, "ok");
      renderStatus(r.status);
      refreshRuns();
    } catch (e) {
      say($("new-run-msg"), e.message, "bad");
    }
  });
  $("runs-refresh").addEventListener("click", refreshRuns);
}

// ------------------------------------------------------------------ runs table
function cell(tr, content, cls) {
  const td = document.createElement("td");
  if (content instanceof Node) td.appendChild(content);
  else td.textContent = content;
  if (cls) td.className = cls;
  tr.appendChild(td);
  return td;
}

// The table's body, emptied; with one "none yet" row spanning every column if ``rows`` is empty.
function emptyTable(tableId, rows, emptyText) {
  const table = $(tableId);
  const tbody = table.querySelector("tbody");
  tbody.replaceChildren();
  if (!rows.length) {
    const tr = document.createElement("tr");
    cell(tr, emptyText, "muted").colSpan = table.querySelectorAll("thead th").length || 1;
    tbody.appendChild(tr);
  }
  return tbody;
}

async function refreshRuns() {
  let rows;
  try {
    rows = await api("GET", "/api/runs");
  } catch (_) {
    return;
  }
  const tbody = emptyTable("runs-table", rows, "no runs yet");
  filmRuns(rows);
  if (!rows.length) return;
  for (const r of rows) {
    const tr = document.createElement("tr");
    if (r.current) tr.className = "current";
    tr.dataset.run = r.run_id;
    const pick = document.createElement("input");
    pick.type = "checkbox";
    pick.className = "cmp";
    pick.value = r.run_id;
    pick.checked = cmp.ids.includes(r.run_id);
    pick.title = "compare this run's curves (Compare, below)";
    pick.setAttribute("aria-label", "compare " + r.run_id);
    pick.addEventListener("change", () => compareToggle(r.run_id, pick.checked));
    cell(tr, pick);
    const id = document.createElement("code");
    id.textContent = r.run_id;
    const idCell = cell(tr, id);
    if (r.driver) {  // a run driven through the Gymnasium environment (config.json's driver)
      const by = document.createElement("small");
      by.className = "driver";
      by.textContent = " driven by " + r.driver;
      by.title = "the drives came from this policy, through the Gymnasium environment (docs/gym.md)";
      idCell.appendChild(by);
    }
    cell(tr, r.started_utc ? r.started_utc.replace("T", " ").replace("+00:00", "") : "—");
    const badge = document.createElement("span");
    badge.className = "badge badge-" + r.state;
    badge.textContent = r.state;
    cell(tr, badge);
    cell(tr, r.sim_time_s == null ? "—" : `${fmt(r.sim_time_s, 1)}${r.duration_s ? " / " + r.duration_s : ""} s`);
    cell(tr, r.seed == null ? "—" : String(r.seed));
    const watch = document.createElement("button");
    watch.type = "button";
    watch.className = "btn btn-small watch";
    watch.textContent = "Watch";
    const hasPoses = (r.files || []).includes("pose.bin");
    watch.disabled = !hasPoses;
    watch.title = hasPoses ? "replay this run in the 3D view (only in this browser)"
      : "this run has no pose log (written before pose logs existed, or with pose_log off)";
    watch.addEventListener("click", () => watchRun(r.run_id));
    const filmIt = document.createElement("button");
    filmIt.type = "button";
    filmIt.className = "btn btn-small btn-ghost film";
    filmIt.textContent = "Film";
    filmIt.disabled = !hasPoses;
    filmIt.title = "make an mp4 of this run (the Film form, under the table)";
    filmIt.addEventListener("click", () => pickFilmRun(r.run_id));
    const buttons = document.createElement("span");
    buttons.append(watch, " ", filmIt);
    cell(tr, buttons);
    const links = document.createElement("span");
    links.className = "links";
    for (const name of LOG_FILES) {
      if (name !== "bundle.zip" && !(r.files || []).includes(name)) continue;
      const a = document.createElement("a");
      a.href = `/api/runs/${encodeURIComponent(r.run_id)}/${name}`;
      a.textContent = name;
      a.setAttribute("download", "");
      links.appendChild(a);
    }
    cell(tr, links);
    tbody.appendChild(tr);
  }
  markWatched(tl.live ? null : tl.runId);
}

// The new-run form's placeholders show what an empty field means: the server's config.
function showDefaults(cfg) {
  const form = $("new-run-form");
  if (cfg.duration_s != null) form.elements["duration_s"].placeholder = String(cfg.duration_s);
  if (cfg.seed != null) form.elements["seed"].value = String(cfg.seed);
  if (Array.isArray(cfg.friction_schedule)) {
    form.elements["friction_schedule"].placeholder = cfg.friction_schedule.map((e) => `${e[0]}:${e[1]}`).join(",");
  }
  if (cfg.target_heading_deg != null) form.elements["target_heading_deg"].placeholder = String(cfg.target_heading_deg);
}

// ------------------------------------------------------------------ start
async function start() {
  try {
    state.info = await api("GET", "/api/info");
  } catch (_) {
    setConn(false);
    setTimeout(start, 2000);
    return;
  }
  updateTokenUi();
  state.maxFriction = state.info.max_friction;
  $("friction-value").max = String(state.maxFriction);
  $("friction-range").textContent = `0 < μ ≤ ${state.maxFriction}`;
  showDefaults(state.info.base_config || {});
  if (state.info.viser_port) {
    const host = location.hostname.includes(":") ? `[${location.hostname}]` : location.hostname;
    const ws = location.protocol === "https:" ? "wss" : "ws";
    const port = state.info.viser_port;
    // The view key in the websocket path tells this tab's view apart (timeline.js).
    $("viser").src = `${location.protocol}//${host}:${port}/?websocket=${ws}://${host}:${port}${viewPath()}`;
  } else {
    $("viser").replaceWith(Object.assign(document.createElement("p"), {
      className: "muted", textContent: "This server runs without the 3D view.",
    }));
  }
  pollStatus();
  setupPlots();
  pollCurves();
  refreshRuns();
  setInterval(refreshRuns, RUNS_PERIOD_MS);
}

document.addEventListener("DOMContentLoaded", () => {
  setupToken();
  setupControls();
  setupTimeline();
  setupFloor();
  setupExperiments();
  setupFilms();
  start();
});
