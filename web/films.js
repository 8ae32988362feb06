// snakecpg dashboard page: films and ghosts.
// Film: POST /api/runs/RUN/film renders a run (or a stretch of it) as film.mp4 in a background job
// on the server; the card follows GET /api/runs/RUN/film and offers the file when it is whole.
// Ghost: PUT /api/views/KEY/ghost draws a second run's snake translucent in this tab's 3D view, on
// the time axis of what the view shows (live or the timeline's time).
// Loaded after timeline.js (tl.key) and before app.js, which calls setupFilms() and filmRuns(rows).
"use strict";

const FILM_POLL_MS = 1000;
const film = { runId: null, polling: false };

function filmMsg(text, bad) {
  const msg = document.getElementById("film-msg");
  msg.textContent = text;
  msg.classList.toggle("error", !!bad);
}

// Fill the run selects (film, the film's ghost, this view's ghost), keeping what is picked.
function filmRuns(rows) {
  const withPoses = rows.filter((r) => (r.files || []).includes("pose.bin"));
  for (const [id, none] of [["film-run", null], ["film-ghost", "no ghost"], ["ghost-run", "no ghost"]]) {
    const select = document.getElementById(id);
    const keep = select.value;
    select.replaceChildren();
    if (none) select.appendChild(new Option(none, ""));
    for (const r of withPoses) select.appendChild(new Option(r.run_id + (r.current ? " (live)" : ""), r.run_id));
    if ([...select.options].some((o) => o.value === keep)) select.value = keep;
  }
}

function pickFilmRun(runId) {
  document.getElementById("film-run").value = runId;
  document.getElementById("film-form").scrollIntoView({ block: "nearest" });
  showFilm(runId);
}

function numberOrNull(input) {
  return input.value.trim() === "" ? null : Number(input.value);
}

async function startFilm(event) {
  event.preventDefault();
  const form = document.getElementById("film-form");
  const runId = form.elements["run"].value;
  if (!runId) return filmMsg("pick a run with a pose log", true);
  const [width, height] = form.elements["size"].value.split("x").map(Number);
  const body = {
    from_s: numberOrNull(form.elements["from_s"]),
    to_s: numberOrNull(form.elements["to_s"]),
    fps: Number(form.elements["fps"].value),
    width, height,
    ghost: form.elements["ghost"].value || null,
  };
  try {
    const job = await api("POST", `/api/runs/${encodeURIComponent(runId)}/film`, body);
    renderFilm(job);
    followFilm(runId);
  } catch (e) {
    filmMsg(e.message, true);
  }
}

async function cancelFilm() {
  if (!film.runId) return;
  try {
    renderFilm(await api("DELETE", `/api/runs/${encodeURIComponent(film.runId)}/film`));
  } catch (e) {
    filmMsg(e.message, true);
  }
}

async function showFilm(runId) {
  if (!runId) return;
  try {
    const job = await api("GET", `/api/runs/${encodeURIComponent(runId)}/film`);
    renderFilm(job);
    if (job.state === "rendering") followFilm(runId);
  } catch (_) { /* a run that went away */ }
}

function followFilm(runId) {
  film.runId = runId;
  if (film.polling) return;
  film.polling = true;
  const tick = async () => {
    let job = null;
    try {
      job = await api("GET", `/api/runs/${encodeURIComponent(film.runId)}/film`);
      renderFilm(job);
    } catch (_) { /* try again */ }
    if (job && job.state !== "rendering") {
      film.polling = false;
      return;
    }
    setTimeout(tick, FILM_POLL_MS);
  };
  setTimeout(tick, FILM_POLL_MS);
}

function renderFilm(job) {
  film.runId = job.run_id;
  const bar = document.getElementById("film-progress");
  const link = document.getElementById("film-link");
  const rendering = job.state === "rendering";
  bar.hidden = !rendering && job.state !== "finished";
  bar.value = job.progress || 0;
  document.getElementById("film-cancel").hidden = !rendering;
  link.hidden = !job.file;
  if (job.file) {
    link.href = `/api/runs/${encodeURIComponent(job.run_id)}/${job.file}`;
    link.textContent = `${job.file} (${(job.file_bytes / 1e6).toFixed(1)} MB)`;
  }
  const r = job.request;
  const what = r ? `${r.from_s.toFixed(1)}–${r.to_s.toFixed(1)} s at ${r.fps} fps, ${r.width}×${r.height}` +
    (r.ghost ? `, ghost ${r.ghost}` : "") : "";
  if (rendering) filmMsg(`rendering ${job.run_id}: ${job.frames_done} of ${job.frames} frames (${what})`);
  else if (job.state === "finished") filmMsg(`film of ${job.run_id} made: ${job.frames} frames, ${what}, in ${job.wall_s.toFixed(0)} s`);
  else if (job.state === "failed") filmMsg(`the film failed: ${job.error}`, true);
  else if (job.state === "cancelled") filmMsg("cancelled");
  else filmMsg(job.file ? `${job.run_id} has a film` : "");
}

// ------------------------------------------------------------------ this view's ghost
async function setGhost() {
  const runId = document.getElementById("ghost-run").value || null;
  const info = document.getElementById("ghost-info");
  try {
    await api("PUT", `/api/views/${tl.key}/ghost`, { run_id: runId });
    info.textContent = runId ? `pale blue, see-through: ${runId} at the time on show` : "";
    info.classList.remove("error");
  } catch (e) {
    info.textContent = e.message;
    info.classList.add("error");
  }
}

function setupFilms() {
  document.getElementById("film-form").addEventListener("submit", startFilm);
  document.getElementById("film-cancel").addEventListener("click", cancelFilm);
  document.getElementById("film-run").addEventListener("change", (e) => showFilm(e.target.value));
  document.getElementById("ghost-run").addEventListener("change", setGhost);
}
