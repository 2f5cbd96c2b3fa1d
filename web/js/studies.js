// Gain studies: start one, its live progress, the front of force change against tracking error
// (hover shows a candidate's gains and figures, a click opens its point's run), and Apply.

import { ApiError, get, post } from "./api.js";
import { byId, el, formatTime, say, withPending } from "./dom.js";
import { clearRefusals, showRefusals } from "./fielderrors.js";
import uPlot from "../vendor/uplot/uPlot.esm.js";
import { liveRunId, subscribe } from "./state.js";
import { showGains } from "./tuning.js";
import { NICE_STEPS, tickLabels } from "./axes.js";
import { CHANGE_PCT, fmt, mm } from "./units.js";

const ALL = "all objects";
const GAINS = ["mass_kg", "damping_n_s_per_m", "stiffness_n_per_m", "force_setpoint_n"];
const LABELS = {
  mass_kg: "M (kg)", damping_n_s_per_m: "D (N·s/m)", stiffness_n_per_m: "K (N/m)",
  force_setpoint_n: "F_d (N)", q_position_per_m2: "Q_x", q_velocity_s2_per_m2: "Q_v", r_per_pa2: "R",
};
const SHORT = {
  mass_kg: ["M", "kg"], damping_n_s_per_m: ["D", "N·s/m"], stiffness_n_per_m: ["K", "N/m"],
  force_setpoint_n: ["F_d", "N"],
};
/** Where the server's refusals of a study (POST /api/studies) are shown. */
const STUDY_FIELDS = {
  name: { id: "study-name" },
  objects: { id: "study-objects", label: "Objects" },
  modes: { id: "study-modes", label: "Modes" },
  seeds: { id: "study-seeds", label: "Seeds" },
  "base.duration_s": { id: "study-duration", label: "Duration per point (s)", unit: { name: "s" } },
  "base.rate_hz": { id: "study-rate", label: "Control rate (Hz)", unit: { name: "Hz" } },
  space: { id: "study-space", label: "Gains to vary" },
  "search.kind": { id: "study-search", label: "Search" },
  "search.n_candidates": { id: "study-candidates", label: "Candidates" },
  ...Object.fromEntries(Object.entries(SHORT).flatMap(([param, [name, unit]]) => [
    [`space.${param}`, { id: `study-${param}-low`, label: `${name} range (${unit})` }],
    ...["low", "high", "steps"].map((end) => [
      `space.${param}.${end}`,
      end === "steps"
        ? { id: `study-${param}-steps`, label: `${name} steps` }
        : { id: `study-${param}-${end}`, label: `${name} ${end} (${unit})`, unit: { name: unit } },
    ]),
  ])),
};
const POLL_MS = 1000;
const HOVER_PX = 14;
let current = null; // the shown study (GET /api/studies/{id})
let chart = null;
let shown = []; // the candidates drawn, in x order
let poll = null;
let nextGains = null; // gains kept for the next run started from the dashboard

/** Gains Apply kept for the next run (control.js adds them to its request), or null. */
export function nextRunGains() {
  return nextGains;
}

export function clearNextRunGains() {
  nextGains = null;
  byId("run-study-gains").hidden = true;
  const message = byId("study-apply-message");
  if (message.dataset.about === "next-run") say(message, ""); // the next run has them now
}

/** The apply message is about a live run or the next run: cleared once that is past. */
function sayApplied(text, about) {
  const message = byId("study-apply-message");
  say(message, text, "ok");
  message.dataset.about = about;
}

function onLiveRun(run) {
  const message = byId("study-apply-message");
  if (message.dataset.about?.startsWith("run:") && message.dataset.about !== `run:${run?.id}`) {
    say(message, "");
    delete message.dataset.about;
  }
}

/** The start message says how the study it started stands, to its end. */
function followStudy(study) {
  const message = byId("study-message");
  if (message.dataset.study !== String(study.id)) return;
  const live = study.status === "pending" || study.status === "running";
  const text = live
    ? `Study #${study.id} started: ${study.n_points} points (${study.n_done} done).`
    : `Study #${study.id} ${study.status}: ${study.n_done}/${study.n_points} points${study.reason ? ` (${study.reason})` : ""}.`;
  say(message, text, study.status === "failed" ? "error" : "ok");
}

/** The numbers of a study's `base` the form sets: {field name: input id}. */
const BASE_INPUTS = { duration_s: "study-duration", rate_hz: "study-rate" };

/**
 * The study's `base` numbers the form sets; a blank one is left to the server's default (the
 * greyed number). Throws an Error naming the field for text that is not a number, which the
 * browser would otherwise hand over as blank.
 */
function baseBody(data) {
  const base = {};
  for (const [name, id] of Object.entries(BASE_INPUTS)) {
    if (byId(id).validity.badInput) throw new Error(`${STUDY_FIELDS[`base.${name}`].label}: expected a number`);
    const text = String(data.get(name) ?? "").trim();
    if (text) base[name] = Number(text);
  }
  return base;
}

/** Each base number's default (greyed) and bounds, from GET /api/config/defaults' study_base. */
function fillBaseDefaults(defaults) {
  for (const [name, id] of Object.entries(BASE_INPUTS)) {
    const field = defaults.study_base?.[name];
    if (field?.default !== undefined) byId(id).placeholder = String(field.default);
    if (field?.maximum !== undefined) byId(id).max = String(field.maximum);
  }
}

/** The POST /api/studies body from the form (SI units throughout). */
export function studyBody(form) {
  const data = new FormData(form);
  const list = (name) => data.getAll(name).map(String);
  const space = {};
  for (const row of form.querySelectorAll("tr[data-param]")) {
    if (!row.querySelector("input[name='vary']").checked) continue;
    const value = (name) => Number(row.querySelector(`input[name='${name}']`).value);
    space[row.dataset.param] = {
      low: value("low"), high: value("high"), steps: value("steps"),
      log: row.querySelector("input[name='log']").checked,
    };
  }
  const search = { kind: String(data.get("search")) };
  if (search.kind !== "grid") search.n_candidates = Number(data.get("candidates"));
  return {
    name: String(data.get("name") ?? "").trim(),
    objects: list("object"),
    modes: list("mode"),
    seeds: String(data.get("seeds")).split(/[,\s]+/).filter(Boolean).map(Number),
    base: baseBody(data),
    space,
    search,
  };
}

async function start(event) {
  event.preventDefault();
  const form = byId("study-form");
  const message = byId("study-message");
  say(message, "");
  message.removeAttribute("title");
  delete message.dataset.study; // the line now answers this start, not the last study's progress
  clearRefusals(form);
  await withPending(byId("btn-study-start"), message, async () => {
    let study;
    try {
      study = await post("/api/studies", studyBody(form));
    } catch (err) {
      if (!(err instanceof ApiError) || err.status !== 422) throw err;
      say(message, `Not started: ${showRefusals(form, err, STUDY_FIELDS).join("; ")}`, "error");
      message.title = err.message; // the server's own words
      return;
    }
    say(message, `Study #${study.id} started: ${study.n_points} points.`, "ok");
    message.dataset.study = String(study.id);
    window.location.hash = `#/studies/${study.id}`;
  });
}

function studyRow(study) {
  return el("tr", { "data-study": study.id },
    el("td", {}, el("a", { href: `#/studies/${study.id}` }, `#${study.id}`)),
    el("td", {}, el("a", { href: `#/studies/${study.id}` }, study.name || "(unnamed)")),
    el("td", { class: `status-${study.status}` }, study.status),
    el("td", { class: "num" }, `${study.n_done}/${study.n_points}`),
    el("td", {}, formatTime(study.created_at)));
}

export async function loadStudies() {
  const list = await get("/api/studies");
  byId("studies-table").querySelector("tbody").replaceChildren(...list.data.map(studyRow));
  for (const study of list.data) followStudy(study);
  const message = byId("study-message");
  if (message.dataset.study && !list.data.some((s) => String(s.id) === message.dataset.study)) {
    say(message, ""); // the study it was about is deleted
    delete message.dataset.study;
  }
}

/** Show #/studies (id null) or #/studies/<id>, polling while it runs. */
export async function showStudies(id) {
  window.clearTimeout(poll);
  try {
    await loadStudies();
  } catch (err) {
    say(byId("study-message"), err.message, "error");
  }
  byId("study-detail").hidden = id === null;
  if (id !== null && current?.id !== id) byId("study-candidate").hidden = true; // another study
  if (id !== null) await refresh(id);
}

async function refresh(id) {
  try {
    current = await get(`/api/studies/${id}`);
  } catch (err) {
    say(byId("study-apply-message"), err.message, "error");
    // a busy server (503, or a lost connection) does not end the study: keep following it, or
    // the page goes stale; a 4xx (the study was deleted) does end it
    const busy = !(err instanceof ApiError) || err.status >= 500;
    if (busy && window.location.hash === `#/studies/${id}`) {
      poll = window.setTimeout(() => refresh(id), POLL_MS);
    }
    return;
  }
  drawStudy(current);
  followStudy(current);
  const live = current.status === "pending" || current.status === "running";
  if (live && window.location.hash === `#/studies/${id}`) {
    poll = window.setTimeout(() => refresh(id), POLL_MS);
  } else if (!live) {
    loadStudies().catch(() => {});
  }
}

function drawStudy(study) {
  const p = study.summary.progress;
  byId("study-title").textContent = `Study #${study.id}${study.name ? `: ${study.name}` : ""}`;
  byId("study-progress").value = p.total ? p.done / p.total : 0;
  const eta = p.eta_s === null ? "" : `, ETA ${Math.round(p.eta_s)} s`;
  const speed = p.simulated_s_per_cpu_s ? `, ${Math.round(p.simulated_s_per_cpu_s)}× real time per core` : "";
  byId("study-progress-text").textContent = `${study.status}: ${p.done}/${p.total} points${eta}${speed}`;
  byId("study-progress-text").dataset.done = String(p.done);
  byId("study-cluster").textContent = [study.cluster, p.note, study.reason].filter(Boolean).join(" · ");
  const base = study.spec?.base;
  byId("study-setup").textContent = base ? `Each point: ${fmt(base.duration_s)} s at ${fmt(base.rate_hz)} Hz, simulated` : "";
  byId("study-csv").href = `/api/studies/${study.id}/points.csv`;
  byId("study-parquet").href = `/api/studies/${study.id}/points.parquet`;
  byId("btn-study-stop").disabled = !["pending", "running"].includes(study.status);
  const select = byId("study-group");
  const groups = Object.keys(study.summary.groups);
  if ([...select.options].map((o) => o.value).join() !== groups.join()) {
    select.replaceChildren(...groups.map((g) => el("option", { value: g }, g)));
  }
  drawFront(study, select.value || ALL);
  drawRecommended(study);
}

function drawFront(study, group) {
  const data = study.summary.groups[group];
  const front = new Set(data.front);
  shown = data.candidates.filter((c) => c.feasible).sort((a, b) => a.tracking_rms_m - b.tracking_rms_m);
  const x = shown.map((c) => mm(c.tracking_rms_m));
  const all = shown.map((c) => c.mean_force_change_pct);
  const onFront = shown.map((c) => (front.has(c.candidate) ? c.mean_force_change_pct : null));
  const best = shown.map((c) => (c.candidate === data.recommended ? c.mean_force_change_pct : null));
  if (!chart) chart = frontChart(byId("study-plot"));
  chart.setData([x, all, onFront, best]);
  chart.root.dataset.points = String(x.length);
  chart.root.dataset.front = String(front.size);
  chart.root.dataset.group = group;
  chart.root.dataset.candidates = JSON.stringify(shown.map((c) => c.candidate));
}

const dots = (color, size) => ({ show: true, size, fill: color, stroke: color });

/** The scatter: every feasible candidate, the front joined, the recommended one large. */
function frontChart(parent) {
  const root = el("figure", { class: "plot" },
    el("figcaption", { class: "plot-title" },
      "Mean force change against tracking error (a dot per candidate; hover for its gains, click for its run)"));
  root.style.margin = "0";
  parent.append(root);
  const u = new uPlot({
    width: Math.max(300, parent.clientWidth || 800),
    height: 320,
    scales: { x: { time: false } },
    // no drag zoom; and uPlot must not swallow the click it would take for the end of a drag
    cursor: { drag: { x: false, y: false, click: () => {} }, points: { show: false } },
    legend: { live: false },
    axes: [
      { label: "tracking RMS vs x_d (mm)", size: 38, labelSize: 18, incrs: NICE_STEPS, values: tickLabels },
      { label: "mean force change (%)", size: 60, labelSize: 18, incrs: NICE_STEPS, values: tickLabels },
    ],
    series: [
      {},
      { label: "candidates", stroke: "#7f8c9a", paths: () => null, points: dots("#7f8c9a", 8) },
      { label: "Pareto front", stroke: "#d62728", width: 2, spanGaps: true, points: dots("#d62728", 9) },
      { label: "recommended", stroke: "#2ca02c", paths: () => null, points: dots("#2ca02c", 16) },
    ],
  }, [[], [], [], []], root);
  new ResizeObserver(() => {
    const width = parent.clientWidth;
    if (width > 0 && Math.abs(width - u.width) > 2) u.setSize({ width, height: 320 });
  }).observe(parent);
  u.over.addEventListener("mousemove", hover);
  u.over.addEventListener("mouseleave", () => { byId("study-tooltip").hidden = true; });
  u.over.addEventListener("click", click);
  root.uplot = u; // the browser tests find a candidate's pixel through it
  return { root, chart: u, setData: (data) => u.setData(data) };
}

/** The drawn candidate nearest the cursor (within HOVER_PX), or null. */
function nearest(event) {
  const u = chart.chart;
  const rect = u.over.getBoundingClientRect();
  const px = event.clientX - rect.left;
  const py = event.clientY - rect.top;
  let found = null;
  let best = HOVER_PX;
  shown.forEach((c, i) => {
    const dx = u.valToPos(u.data[0][i], "x") - px;
    const dy = u.valToPos(u.data[1][i], "y") - py;
    const d = Math.hypot(dx, dy);
    if (d < best) { best = d; found = c; }
  });
  return found;
}

function describe(c) {
  const params = Object.entries(c.params).map(([k, v]) => `${LABELS[k] ?? k} ${fmt(v)}`).join(", ");
  return `candidate ${c.candidate}: ${params} · mean force ${fmt(c.mean_force_change_pct, CHANGE_PCT)} %, ` +
    `peak ${fmt(c.peak_force_change_pct, CHANGE_PCT)} %, tracking RMS ${fmt(mm(c.tracking_rms_m))} mm`;
}

function hover(event) {
  const tip = byId("study-tooltip");
  const c = nearest(event);
  tip.hidden = c === null;
  if (c === null) return;
  tip.textContent = describe(c);
  tip.dataset.candidate = String(c.candidate);
  tip.style.left = `${event.offsetX + 16}px`;
  tip.style.top = `${event.offsetY + 16}px`;
}

async function click(event) {
  const c = nearest(event);
  if (c === null || !current) return;
  selectCandidate(c);
  if (c.points.length === 1) await openPoint(c.points[0], c.candidate);
}

/** Where a point runs, as its run is named: "gelatin-round, custom, base, seed 1". */
function scenarioOf(index) {
  const scenarios = current.summary.scenarios;
  const s = scenarios[index % scenarios.length];
  return `${s.object}, ${s.mode}, ${s.variation}, seed ${s.seed}`;
}

/** Open a point (by its index in the API) as a run; the page names it by its candidate. */
async function openPoint(index, candidate) {
  const message = byId("study-apply-message");
  say(message, `Simulating candidate ${candidate} on ${scenarioOf(index)} as a run…`);
  try {
    const made = await post(`/api/studies/${current.id}/points/${index}/run`);
    say(message, ""); // done: the run's page is opening
    window.location.hash = `#/runs/${made.run_id}`;
  } catch (err) {
    say(message, err.message, "error");
  }
}

function selectCandidate(c) {
  const panel = byId("study-candidate");
  panel.hidden = false;
  panel.dataset.candidate = String(c.candidate);
  const scenarios = current.summary.scenarios;
  const n = scenarios.length;
  const rows = c.points.map((index) => {
    const s = scenarios[index % n];
    return el("tr", { "data-point": index },
      el("td", {}, s.object), el("td", {}, s.mode),
      el("td", {}, s.variation), el("td", {}, String(s.seed)),
      el("td", {}, el("button", { type: "button", onclick: () => openPoint(index, c.candidate) }, "Open run")));
  });
  byId("study-candidate-title").textContent = describe(c);
  byId("study-points").querySelector("tbody").replaceChildren(...rows);
}

function drawRecommended(study) {
  const rec = study.summary.recommended;
  const box = byId("study-recommended");
  byId("btn-study-apply").disabled = rec === null;
  if (rec === null) {
    box.textContent = "No candidate has run in every scenario yet.";
    return;
  }
  const gains = GAINS.map((k) => `${LABELS[k]} ${fmt(rec.gains[k])}`).join(", ");
  box.textContent = `Recommended (candidate ${rec.candidate}, ${rec.rule}): ${gains}; mean force ` +
    `${fmt(rec.figures.mean_force_change_pct, CHANGE_PCT)} %, tracking RMS ${fmt(mm(rec.figures.tracking_rms_m))} mm.`;
  box.dataset.candidate = String(rec.candidate);
}

/** Apply the selected (or recommended) candidate: to the live run now, else to the next run. */
async function apply() {
  const message = byId("study-apply-message");
  const panel = byId("study-candidate");
  const candidate = panel.hidden ? current.summary.recommended.candidate : Number(panel.dataset.candidate);
  await withPending(byId("btn-study-apply"), message, async () => {
    if (liveRunId() !== null) {
      const done = await post(`/api/studies/${current.id}/apply`, { candidate });
      sayApplied(`Gains of candidate ${candidate} applied to run #${done.run_id} (ramped).`, `run:${done.run_id}`);
      return;
    }
    const figures = current.summary.groups[ALL].candidates.find((c) => c.candidate === candidate);
    keepForNextRun(candidate, figures.gains);
    sayApplied(`No run is live: the next run started from the Dashboard uses the gains of candidate ${candidate}.`, "next-run");
  });
}

/** Keep a candidate's gains for the next run and show them in the Tuning fields. */
function keepForNextRun(candidate, gains) {
  nextGains = { ...gains };
  const note = byId("run-study-gains");
  note.hidden = false;
  note.textContent = `Next run: gains of study #${current.id} candidate ${candidate} (` +
    GAINS.map((k) => `${LABELS[k]} ${fmt(gains[k])}`).join(", ") + ")";
  showGains(gains);
  byId("tuning-form").dataset.edited = "true";
}

async function stop() {
  await withPending(byId("btn-study-stop"), byId("study-apply-message"), async () => {
    await post(`/api/studies/${current.id}/stop`);
    await refresh(current.id);
  });
}

export function initStudies() {
  subscribe("defaults", fillBaseDefaults);
  byId("study-form").addEventListener("submit", start);
  subscribe("liveRun", onLiveRun);
  byId("study-group").addEventListener("change", () => {
    byId("study-candidate").hidden = true;
    if (current) drawFront(current, byId("study-group").value);
  });
  byId("btn-study-apply").addEventListener("click", apply);
  byId("btn-study-stop").addEventListener("click", stop);
}
