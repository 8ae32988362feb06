// snakecpg dashboard page: the timeline under the 3D view (time travel).
// This tab's viser view connects with a random view key in its websocket path (ws://…/view/KEY);
// PUT /api/views/KEY tells the server what that view shows: the live run, or any run at a time t,
// held or playing at x1 / x10. Only this browser's view changes (viser's per-client scene).
// Loaded after curves.js and before app.js; app.js calls setupTimeline() and timelineStatus().
"use strict";

const VIEW_POLL_MS = 250;
const TIMELINE_REFRESH_MS = 2000;

function newViewKey() {
  const bytes = new Uint8Array(16);
  crypto.getRandomValues(bytes);
  return Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
}

const tl = {
  key: newViewKey(),
  live: true,        // this view shows the live run (the shared scene)
  runId: null,       // the run on show when not live
  tStart: 0, tEnd: 0, // its logged range (s)
  t: null,           // the time on show (s)
  playing: false,
  rate: 1,
  runIsLive: false,  // the run on show is the one training now
  changes: [],
  sending: false, queued: null, // one PUT in flight at a time; the latest wish waits
  wish: 0,           // counts the user's wishes; an answer to an older one is not drawn
};

function viewPath() {
  return "/view/" + tl.key;
}

function fmtT(t) {
  return typeof t === "number" && isFinite(t) ? t.toFixed(1) : "—";
}

// ------------------------------------------------------------------ talking to the server
function putView(body) {
  // Latest wins: while one request is in flight, only the newest wish is kept, and an answer is
  // drawn only if no newer wish was made meanwhile (else a late answer would undo, say, Live).
  tl.wish += 1;
  if (tl.sending) {
    tl.queued = body;
    return;
  }
  tl.sending = true;
  const wish = tl.wish;
  api("PUT", "/api/views/" + tl.key, body)
    .then((v) => {
      if (wish === tl.wish) applyView(v);
    })
    .catch((e) => showInfo(e.message, true))
    .finally(() => {
      tl.sending = false;
      if (tl.queued) {
        const next = tl.queued;
        tl.queued = null;
        putView(next);
      }
    });
}

function applyView(v) {
  if (v.live) {
    tl.live = true;
    tl.playing = false;
    tl.t = null;
    renderTimeline();
    return;
  }
  tl.live = false;
  tl.runId = v.run_id;
  tl.playing = v.playing;
  tl.rate = v.rate;
  tl.t = v.t_s;
  if (v.t_start_s != null) tl.tStart = v.t_start_s;
  if (v.t_end_s != null) tl.tEnd = v.t_end_s;
  // Played to the end of a run that no longer grows: stop there.
  if (tl.playing && !tl.runIsLive && tl.t >= tl.tEnd - 1e-6) {
    tl.playing = false;
    putView({ run_id: tl.runId, t_s: tl.tEnd, playing: false, rate: tl.rate });
  }
  renderTimeline(v.pose);
  if (v.pose) showPoseCurves(v.pose);
}

async function loadTimeline(runId) {
  const info = await api("GET", `/api/runs/${encodeURIComponent(runId)}/timeline`);
  if (info.t_start_s == null) throw new Error(`run ${runId} has no logged step yet`);
  tl.tStart = info.t_start_s;
  tl.tEnd = info.t_end_s;
  tl.changes = info.changes;
  tl.runIsLive = info.live;
  renderMarks();
  return info;
}

async function pollView() {
  if (tl.live) return;
  const wish = tl.wish;
  try {
    const v = await api("GET", "/api/views/" + tl.key);
    if (wish === tl.wish && !tl.sending) applyView(v); // not an answer from before the last wish
  } catch (_) {
    // the status poll reports a lost server
  }
}

async function refreshTimeline() {
  // A run still being written grows: extend the slider and its marks.
  if (tl.live || !tl.runIsLive || !tl.runId) return;
  try {
    await loadTimeline(tl.runId);
    renderTimeline();
  } catch (_) {
    // ignore: the next refresh tries again
  }
}

// ------------------------------------------------------------------ what the user does
async function watchRun(runId, t) {
  // Leave live at once, so the slider's next moves (while the timeline loads) seek in this run.
  tl.live = false;
  tl.runId = runId;
  tl.playing = false;
  tl.t = t == null ? null : t;
  try {
    await loadTimeline(runId);
  } catch (e) {
    goLive();
    showInfo(e.message, true);
    return;
  }
  if (tl.live || tl.runId !== runId) return; // the user moved on meanwhile
  const start = tl.t == null ? tl.tStart : Math.min(Math.max(tl.t, tl.tStart), tl.tEnd);
  tl.t = start;
  renderTimeline();
  loadRunCurves(runId);
  putView({ run_id: runId, t_s: start, playing: false, rate: tl.rate });
}

function goLive() {
  tl.live = true;
  tl.playing = false;
  tl.runId = null;
  tl.changes = [];
  renderMarks();
  putView({ run_id: null });
  showLiveCurves();
  renderTimeline();
}

function seek(t) {
  if (tl.live) {
    // Scrubbing back from live: open the live run at that time (training goes on).
    const st = state.status;
    if (!st || !st.run_id) return;
    watchRun(st.run_id, t);
    return;
  }
  tl.t = t;
  renderTimeline();
  if (tl.tEnd > tl.tStart) putView({ run_id: tl.runId, t_s: t, playing: tl.playing, rate: tl.rate });
}

function togglePlay() {
  if (tl.live || !tl.runId) return;
  let t = tl.t == null ? tl.tStart : tl.t;
  if (!tl.playing && !tl.runIsLive && t >= tl.tEnd - 1e-6) t = tl.tStart; // replay from the start
  tl.playing = !tl.playing;
  tl.t = t;
  renderTimeline();
  putView({ run_id: tl.runId, t_s: t, playing: tl.playing, rate: tl.rate });
}

function setRate(rate) {
  tl.rate = rate;
  renderTimeline();
  if (!tl.live && tl.runId) putView({ run_id: tl.runId, t_s: tl.t, playing: tl.playing, rate });
}

// ------------------------------------------------------------------ drawing
function showInfo(text, bad) {
  const el = $("tl-info");
  el.textContent = text;
  el.className = "tl-info" + (bad ? " msg bad" : tl.live ? "" : " scrubbing");
}

function renderMarks() {
  const box = $("tl-marks");
  box.replaceChildren();
  const span = tl.tEnd - tl.tStart;
  if (tl.live || !(span > 0)) return;
  for (const c of tl.changes) {
    if (c.t_s < tl.tStart || c.t_s > tl.tEnd) continue;
    const mark = document.createElement("span");
    mark.className = "tl-mark tl-mark-" + c.kind;
    mark.style.left = (100 * (c.t_s - tl.tStart) / span).toFixed(3) + "%";
    mark.textContent = "▼";
    mark.title = c.kind === "friction" ? `t = ${fmtT(c.t_s)} s: friction μ → ${c.value}`
      : `t = ${fmtT(c.t_s)} s: target → ${c.value}°`;
    mark.dataset.t = String(c.t_s);
    box.appendChild(mark);
  }
}

function renderTimeline(pose) {
  const slider = $("tl-slider");
  const live = $("tl-live");
  live.setAttribute("aria-pressed", String(tl.live));
  live.disabled = tl.live;
  $("tl-play").disabled = tl.live;
  $("tl-play").textContent = tl.playing ? "❚❚ Pause" : "▶ Play";
  for (const b of document.querySelectorAll("#tl-rate button")) {
    b.setAttribute("aria-pressed", String(Number(b.dataset.rate) === tl.rate));
  }
  const st = state.status;
  if (tl.live) {
    const t = st && st.run_id ? st.sim_time_s : null;
    slider.disabled = !(t > 0);
    slider.min = "0";
    slider.max = String(t || 0);
    if (!slider.matches(":active")) slider.value = String(t || 0);
    $("tl-time").textContent = t == null ? "live" : `live · ${fmtT(t)} s`;
    setCursor(null);
    if (!pose) {
      showInfo("Showing the live run. Drag the slider to go back in time (training goes on); " +
        "Watch in the runs table opens any run.");
    }
    markWatched(null);
    return;
  }
  slider.disabled = false;
  slider.min = String(tl.tStart);
  slider.max = String(tl.tEnd);
  if (!slider.matches(":active") && tl.t != null) slider.value = String(tl.t);
  $("tl-time").textContent = `${fmtT(tl.t)} / ${fmtT(tl.tEnd)} s`;
  setCursor(tl.t);
  markWatched(tl.runId);
  if (pose) {
    const head = pose.head_xy.map((v) => v.toFixed(3)).join(", ");
    showInfo(`Run ${tl.runId}${tl.runIsLive ? " (live, still training)" : ""} · t = ${fmtT(pose.t_s)} s · ` +
      `μ = ${pose.friction} · target ${pose.target_deg}° · head (${head}) m` +
      (tl.playing ? ` · playing x${tl.rate}` : ""));
    const info = $("tl-info");
    info.dataset.t = String(pose.t_s);
    info.dataset.headX = String(pose.head_xy[0]);
    info.dataset.headY = String(pose.head_xy[1]);
  }
}

function markWatched(runId) {
  for (const tr of document.querySelectorAll("#runs-table tbody tr")) {
    tr.classList.toggle("watching", runId != null && tr.dataset.run === runId);
  }
}

// Called by app.js with every status: the live slider follows the live run.
function timelineStatus(st) {
  if (tl.live) renderTimeline();
  else if (tl.runIsLive && st.run_id !== tl.runId) tl.runIsLive = false; // that run has ended
}

function setupTimeline() {
  const slider = $("tl-slider");
  slider.addEventListener("input", () => seek(Number(slider.value)));
  $("tl-play").addEventListener("click", togglePlay);
  $("tl-live").addEventListener("click", goLive);
  for (const b of document.querySelectorAll("#tl-rate button")) {
    b.addEventListener("click", () => setRate(Number(b.dataset.rate)));
  }
  setInterval(refreshTimeline, TIMELINE_REFRESH_MS);
  // While playing, the server advances the time on show; the page reads it back to draw it.
  setInterval(() => {
    if (!tl.live && tl.playing) pollView();
  }, VIEW_POLL_MS);
  renderTimeline();
}
