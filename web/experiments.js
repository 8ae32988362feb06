// snakecpg dashboard page: the Experiments view (start a shipped experiment, progress, report) and
// the Compare view (any runs' curves overlaid, with the mean and a 95 % band per experiment grid cell;
// downsampled on the server by GET /api/compare). Loaded after timeline.js, before app.js, which calls
// setupExperiments() and compareToggle() (the runs table's Cmp boxes).
"use strict";

const EXPERIMENTS_PERIOD_MS = 3000;
const COMPARE_POINTS = 300;
const RUN_COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"];

const exps = { open: null, detail: null };
const cmp = { ids: [], column: "w1", plot: null, busy: false };

// ------------------------------------------------------------------ experiments
async function loadShipped() {
  try {
    const list = await api("GET", "/api/experiments/shipped");
    const select = $("exp-name");
    select.replaceChildren();
    for (const e of list) {
      const opt = document.createElement("option");
      opt.value = e.name;
      opt.textContent = `${e.name} (${e.n_runs} runs)`;
      opt.title = e.description;
      select.appendChild(opt);
    }
  } catch (_) {
    setTimeout(loadShipped, 2000);
  }
}

async function startExperiment(ev) {
  ev.preventDefault();
  const msg = $("exp-msg");
  const body = { name: $("exp-name").value };
  for (const [key, id, max] of [["seeds", "exp-seeds", 1000], ["jobs", "exp-jobs", 64]]) {
    const raw = $(id).value.trim();
    if (raw === "") continue;
    const n = Number(raw);
    if (!Number.isInteger(n) || n < 1 || n > max) {
      say(msg, `${key}: a whole number from 1 to ${max}`, "bad");
      return;
    }
    body[key] = n;
  }
  say(msg, "starting…");
  try {
    const r = await api("POST", "/api/experiments", body);
    say(msg, `started ${r.experiment_id}: ${r.n_runs} runs, ${r.jobs} at a time`, "ok");
    refreshExperiments();
  } catch (e) {
    say(msg, e.message, "bad");
  }
}

function progressBar(e) {
  const bar = document.createElement("div");
  bar.className = "bar";
  bar.title = `${e.finished} finished, ${e.failed} failed, ${e.running} running of ${e.n_runs}`;
  for (const [n, cls] of [[e.finished, "ok"], [e.failed, "bad"]]) {
    const part = document.createElement("span");
    part.className = cls;
    part.style.width = (100 * n / Math.max(1, e.n_runs)).toFixed(2) + "%";
    bar.appendChild(part);
  }
  const wrap = document.createElement("span");
  wrap.className = "exp-progress";
  const text = document.createElement("small");
  text.textContent = ` ${e.done} / ${e.n_runs} done` + (e.failed ? `, ${e.failed} failed` : "") +
    (e.running ? `, ${e.running} running` : "");
  wrap.append(bar, text);
  return wrap;
}

async function refreshExperiments() {
  let rows;
  try {
    rows = await api("GET", "/api/experiments");
  } catch (_) {
    return;
  }
  const tbody = emptyTable("exp-table", rows, "no experiments yet");
  for (const e of rows) {
    const tr = document.createElement("tr");
    tr.dataset.experiment = e.experiment_id;
    const id = document.createElement("code");
    id.textContent = e.experiment_id;
    cell(tr, id);
    const badge = document.createElement("span");
    badge.className = "badge badge-" + e.state;
    badge.textContent = e.state;
    cell(tr, badge);
    cell(tr, progressBar(e));
    cell(tr, e.created_utc ? e.created_utc.replace("T", " ").replace("+00:00", "") : "—");
    const open = document.createElement("button");
    open.type = "button";
    open.className = "btn btn-small open";
    open.textContent = exps.open === e.experiment_id ? "Refresh" : "Open";
    open.addEventListener("click", () => openExperiment(e.experiment_id));
    cell(tr, open);
    tbody.appendChild(tr);
  }
  if (exps.open && rows.some((e) => e.experiment_id === exps.open && e.state === "running")) {
    openExperiment(exps.open, true);
  }
}

function fmtCi(ci, digits) {
  return ci && ci.every((x) => typeof x === "number" && isFinite(x)) ? `[${ci[0].toFixed(digits)}, ${ci[1].toFixed(digits)}]` : "";
}

async function openExperiment(id, quiet) {
  let d;
  try {
    d = await api("GET", `/api/experiments/${encodeURIComponent(id)}`);
  } catch (e) {
    if (!quiet) say($("exp-msg"), e.message, "bad");
    return;
  }
  exps.open = id;
  exps.detail = d;
  $("exp-detail").hidden = false;
  $("exp-detail-h").textContent = `${d.experiment_id}: ${d.done} of ${d.n_runs} runs done (${d.state})`;
  const table = $("exp-report");
  table.replaceChildren();
  const head = document.createElement("tr");
  for (const h of ["Grid cell", "Done", "Success (95 % CI)", "Phase", "μ", "Heading error (deg, 95 % CI)",
    "Speed (m/s, 95 % CI)", "Final w1 w2 w3 (mean ± sd)"]) {
    const th = document.createElement("th");
    th.textContent = h;
    head.appendChild(th);
  }
  table.appendChild(head);
  for (const c of d.report.cells) {
    const phases = c.phases.length ? c.phases : [null];
    phases.forEach((p, i) => {
      const tr = document.createElement("tr");
      cell(tr, i === 0 ? c.cell : "");
      cell(tr, i === 0 ? `${c.n_done}/${c.n_runs}` : "");
      cell(tr, i === 0 && c.successes != null ? `${c.successes}/${c.n_done} ${fmtCi(c.success_ci95, 2)}` : "");
      if (p) {
        cell(tr, `${p.start_s}-${p.end_s} s`);
        cell(tr, String(p.friction));
        cell(tr, `${fmt(p.heading_error_deg_mean, 1)} ${fmtCi(p.heading_error_deg_ci95, 1)}`);
        cell(tr, `${fmt(p.forward_speed_mps_mean, 3)} ${fmtCi(p.forward_speed_mps_ci95, 3)}`);
        cell(tr, p.final_weights_mean.map((m, j) => `${fmtWeight(m)}±${p.final_weights_sd[j].toFixed(4)}`).join(" "), "mono");
      } else {
        for (let k = 0; k < 5; k++) cell(tr, "");
      }
      table.appendChild(tr);
    });
  }
}

// ------------------------------------------------------------------ compare
function compareToggle(id, on) {
  const i = cmp.ids.indexOf(id);
  if (on && i < 0) cmp.ids.push(id);
  if (!on && i >= 0) cmp.ids.splice(i, 1);
  renderCompare();
}

function compareSet(ids) {
  cmp.ids = ids.slice(0, 50);
  for (const box of document.querySelectorAll("#runs-table input.cmp")) box.checked = cmp.ids.includes(box.value);
  renderCompare();
  $("compare").scrollIntoView({ behavior: "smooth", block: "start" });
}

function shortId(id) {
  const run = id.includes("/") ? id.split("/")[1] : id;
  return run.length > 28 ? run.slice(0, 28) + "…" : run;
}

async function renderCompare() {
  const msg = $("cmp-msg");
  const box = $("plot-compare");
  if (!cmp.ids.length) {
    if (cmp.plot) cmp.plot.destroy();
    cmp.plot = null;
    box.dataset.runs = "0";
    box.dataset.groups = "0";
    say(msg, "Tick runs in the runs table (Cmp), or open an experiment and compare its runs.");
    return;
  }
  const query = `runs=${encodeURIComponent(cmp.ids.join(","))}&columns=${cmp.column}&points=${COMPARE_POINTS}`;
  let d;
  try {
    d = await api("GET", "/api/compare?" + query);
  } catch (e) {
    say(msg, e.message, "bad");
    return;
  }
  const col = cmp.column;
  const scale = col.startsWith("w") ? 1e3 : 1; // weights in units of 10^-3, as the live plot
  const conv = (xs) => xs.map((x) => (x == null ? null : scale * x));
  const series = [{ label: "t (s)" }];
  const data = [d.t_s];
  d.runs.forEach((r, i) => {
    series.push({ label: shortId(r.id), stroke: RUN_COLOURS[i % RUN_COLOURS.length] + "99", width: 1 });
    data.push(conv(r.columns[col]));
  });
  const bands = [];
  d.groups.forEach((g, i) => {
    const colour = RUN_COLOURS[(d.runs.length + i) % RUN_COLOURS.length];
    const base = series.length;
    series.push({ label: `mean ${g.cell}`, stroke: "#111827", width: 2.5 });
    series.push({ label: "95 % hi", stroke: colour, width: 0.5, dash: [3, 3] });
    series.push({ label: "95 % lo", stroke: colour, width: 0.5, dash: [3, 3] });
    data.push(conv(g.columns[col].mean), conv(g.columns[col].hi), conv(g.columns[col].lo));
    bands.push({ series: [base + 1, base + 2], fill: colour + "33" });
  });
  if (cmp.plot) cmp.plot.destroy();
  const label = col.startsWith("w") ? `${col} ×10⁻³` : col === "s1_deg" ? "heading error s1 (°)" : col;
  cmp.plot = new uPlot({
    width: Math.max(300, box.clientWidth), height: 300,
    scales: { x: { time: false } },
    axes: [timeAxis(), { label, stroke: "#6b7280", grid: { stroke: "#eef0f3" } }],
    legend: { live: false },
    cursor: { drag: { x: false, y: false } },
    series, bands,
  }, data, box);
  box.dataset.runs = String(d.runs.length);
  box.dataset.groups = String(d.groups.length);
  box.dataset.column = col;
  say(msg, `${d.runs.length} run(s), ${d.groups.length} grid cell(s) with their mean and 95 % band; ` +
    `${d.points} points per curve.`);
}

function setupExperiments() {
  $("exp-form").addEventListener("submit", startExperiment);
  $("exp-compare").addEventListener("click", () => {
    if (exps.detail) compareSet(exps.detail.runs.filter((r) => r.state === "finished").map((r) => r.id));
  });
  for (const b of document.querySelectorAll("#cmp-columns button")) {
    b.addEventListener("click", () => {
      cmp.column = b.dataset.col;
      for (const o of document.querySelectorAll("#cmp-columns button")) {
        o.setAttribute("aria-selected", String(o === b));
      }
      renderCompare();
    });
  }
  $("cmp-clear").addEventListener("click", () => compareSet([]));
  loadShipped();
  refreshExperiments();
  setInterval(refreshExperiments, EXPERIMENTS_PERIOD_MS);
}
