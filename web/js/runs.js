// Run history (filters, paging, selection for comparison) and the page of one run.

import { apiToken, del, get, query, setApiToken } from "./api.js";
import { byId, el, formatTime, say, withPending } from "./dom.js";
import { eventDetail } from "./events.js";
import { eventMarks, fillOf, lineChart, onSelectX, windowView } from "./plots.js";
import { buildSignalCharts, chartData, chartSpecs, spreadNote } from "./signals.js";
import { subscribe } from "./state.js";
import { fmt, METRIC_ORDER, metricDisplay, metricLabel, timeUnit } from "./units.js";

const PAGE = 25;
// Entries asked of the samples API per plot: about one min/max bucket per pixel column.
const PLOT_POINTS = 1000;
let offset = 0;
let total = 0;
const selected = new Set();
let runCharts = [];
let runSamples = null;
let runWindow = null; // {id, t0, t1} of what the plots show; t0 = t1 = null: the whole run
let runMarks = []; // the run's gain and mode changes, marked on its plots

function filters() {
  const data = new FormData(byId("runs-filter"));
  return Object.fromEntries([...data.entries()].map(([k, v]) => [k, String(v).trim()]));
}

/** The date filter (local dates, both inclusive) as the server's created_after/before bounds. */
function dateBounds(from, to) {
  const bounds = {};
  if (from) bounds.created_after = new Date(`${from}T00:00:00`).toISOString();
  if (to) {
    const next = new Date(`${to}T00:00:00`);
    next.setDate(next.getDate() + 1);
    bounds.created_before = next.toISOString();
  }
  return bounds;
}

function statusCell(status) {
  return el("td", { class: `status-${status}` }, status);
}

/** Admittance off or on as the run started (what a comparison of two runs turns on), then
 * each state a live change of mode or gains switched it to: "on → off". */
function admittanceCell(run) {
  const onOff = (enabled) => (enabled === true ? "on" : enabled === false ? "off" : "–");
  const states = [run.config?.admittance?.enabled, ...(run.admittance_changes ?? [])].map(onOff);
  const text = states.filter((s, i) => i === 0 || s !== states[i - 1]).join(" → ");
  const title = states.length > 1 ? "as the run started, then after each live change" : "as the run started";
  return el("td", { "data-admittance": text, title }, text);
}

function runRow(run) {
  const box = el("input", {
    type: "checkbox",
    "aria-label": `select run ${run.id} for comparison`,
    checked: selected.has(run.id),
    onchange: (event) => {
      if (event.target.checked) selected.add(run.id);
      else selected.delete(run.id);
      byId("runs-compare").disabled = selected.size !== 2;
    },
  });
  return el(
    "tr",
    { "data-run": run.id },
    el("td", {}, el("a", { href: `#/runs/${run.id}` }, `#${run.id}`)),
    el("td", {}, el("a", { href: `#/runs/${run.id}` }, run.name || "(unnamed)")),
    statusCell(run.status),
    el("td", {}, run.object),
    el("td", {}, modeText(run)),
    admittanceCell(run),
    el("td", {}, run.operator),
    el("td", {}, formatTime(run.created_at)),
    el("td", { class: "num" }, fmt(run.n_samples)),
    meanForceCell(run.metrics),
    el("td", {}, box),
  );
}

/** A run's mode, and for a protocol run the protocol it played: "protocol mmc-demo". */
function modeText(run) {
  const protocol = run.config?.protocol;
  return protocol ? `protocol ${protocol.name}` : run.mode;
}

/** Where a run's protocol came from: "preset mmc-demo", "saved #3 v2", "given inline". */
function protocolSource(protocol) {
  if (protocol.preset) return `preset ${protocol.preset}`;
  if (protocol.protocol_id) return `saved #${protocol.protocol_id} v${protocol.version}`;
  return "given inline";
}

/** The metrics a step's row shows (the run's own table has them all). */
const STEP_METRICS = ["mean_force_n", "rms_force_n", "peak_force_n", "time_above_s", "cycle_freq_hz", "tracking_rms_m"];
const LIVE_STATUSES = new Set(["pending", "running"]);

/**
 * A protocol run's metrics step by step (GET /api/runs/{id}/metrics?by=step), each at the run's
 * own threshold: a row per step, with the reason where a step has none (too short, a hold).
 */
async function stepMetrics(run) {
  const card = byId("run-steps-card");
  const protocol = run.config?.protocol;
  card.hidden = !protocol;
  if (!protocol) return;
  byId("run-steps-protocol").textContent = `Protocol ${protocol.name} (${protocolSource(protocol)}${protocol.compressed ? ", compressed" : ""}), ${protocol.steps.length} steps.`;
  const head = byId("run-step-metrics").querySelector("thead");
  const body = byId("run-step-metrics").querySelector("tbody");
  const note = byId("run-steps-note");
  note.textContent = "";
  head.replaceChildren(el("tr", {},
    el("th", { scope: "col", class: "num" }, "#"), el("th", { scope: "col" }, "Step"), el("th", { scope: "col" }, "Kind"),
    el("th", { scope: "col", class: "num", id: "run-steps-span" }, "From–to"),
    ...STEP_METRICS.map((name) => el("th", { scope: "col", class: "num" }, metricLabel(name)))));
  const only = (text) => body.replaceChildren(el("tr", { "data-step": "none" }, el("td", { colspan: 4 + STEP_METRICS.length }, text)));
  if (LIVE_STATUSES.has(run.status)) {
    only("The metrics of each step come at the run's end.");
    return;
  }
  let answer;
  try {
    answer = await get(`/api/runs/${run.id}/metrics?by=step`);
  } catch (err) {
    only(`No metrics per step: ${err.message}`);
    return;
  }
  const { unit, perS } = timeUnit(answer.steps.at(-1)?.end_s ?? 0);
  byId("run-steps-span").textContent = `From–to (${unit})`;
  const rows = answer.steps.map((step) => {
    const cells = [
      el("td", { class: "num" }, String(step.index + 1)),
      el("th", { scope: "row" }, step.name),
      el("td", {}, step.kind),
      el("td", { class: "num" }, `${fmt(step.start_s * perS, 3)}–${fmt(step.end_s * perS, 3)}`),
    ];
    const why = step.metrics?.unavailable;
    if (why) {
      cells.push(el("td", { class: "unavailable", colspan: STEP_METRICS.length, "data-unavailable": "true" }, why));
    } else {
      for (const name of STEP_METRICS) {
        const { scale } = metricDisplay(name);
        const value = step.metrics?.[name];
        cells.push(el("td", { class: "num", "data-metric": name }, value === null || value === undefined ? "–" : fmt(value * scale)));
      }
    }
    return el("tr", { "data-step": step.index }, ...cells);
  });
  body.replaceChildren(...rows);
  const threshold = answer.force_threshold_n;
  note.textContent = threshold === null || threshold === undefined
    ? "Bellow averages over each step's own span, the first cycle of each discarded."
    : `Bellow averages over each step's own span, the first cycle of each discarded; time above and cycles at the run's own threshold, ${fmt(threshold)} N.`;
}

/** The list's mean force, or a dash that says why there is none. */
function meanForceCell(metrics) {
  const why = metrics?.unavailable;
  if (why) return el("td", { class: "num unavailable", "data-metric": "mean_force_n", title: why }, "n/a");
  return el("td", { class: "num", "data-metric": "mean_force_n" }, fmt(metrics?.mean_force_n));
}

export async function loadRuns() {
  const message = byId("runs-message");
  const f = filters();
  try {
    const params = { status: f.status, mode: f.mode, object: f.object, ...dateBounds(f.from, f.to) };
    const response = await get(`/api/runs${query({ ...params, offset, limit: PAGE })}`);
    const runs = response.data ?? response;
    total = response.count ?? runs.length;
    byId("runs-table").querySelector("tbody").replaceChildren(...runs.map(runRow));
    byId("runs-count").textContent = `${total ? offset + 1 : 0}–${Math.min(offset + PAGE, total)} of ${total}`;
    byId("runs-prev").disabled = offset === 0;
    byId("runs-next").disabled = offset + PAGE >= total;
    byId("runs-compare").disabled = selected.size !== 2;
    say(message, "");
  } catch (err) {
    say(message, err.message, "error");
  }
}

/** The run's own metrics as stored at its end (its own threshold), or why there are none. */
function metricsTable(metrics, protocol) {
  const body = byId("run-metrics").querySelector("tbody");
  const note = byId("run-metrics-note");
  const perStep = protocol ? "A protocol run: its metrics step by step are under Metrics per protocol step." : "";
  if (!metrics || metrics.unavailable) {
    const why = metrics?.unavailable ?? "No metrics yet: they are computed when the run ends.";
    body.replaceChildren(el("tr", { "data-metric": "unavailable" }, el("td", {}, why)));
    note.textContent = perStep;
    return;
  }
  const which = `this run's own threshold, ${fmt(metrics.force_threshold_n)} N`;
  const names = METRIC_ORDER.filter((n) => n in metrics);
  const rows = names.map((name) => {
    const { unit, scale } = metricDisplay(name);
    return el("tr", { "data-metric": name }, el("th", { scope: "row" }, metricLabel(name, which).replace(` (${unit})`, "")), el("td", { class: "num" }, fmt(metrics[name] * scale)), el("td", {}, unit));
  });
  if (metrics.force_threshold_n !== undefined) {
    rows.push(el("tr", { "data-metric": "force_threshold_n" }, el("th", { scope: "row" }, "Force threshold (this run's own)"), el("td", { class: "num" }, fmt(metrics.force_threshold_n)), el("td", {}, "N")));
  }
  body.replaceChildren(...rows);
  const [t0, t1] = metrics.window_s ?? [];
  note.textContent = t0 === undefined ? perStep : `Bellow averages over ${fmt(t0, { decimals: 1 })}–${fmt(t1, { decimals: 1 })} s (the first cycle discarded); `
    + `the threshold is half the peak of the bellow-averaged force in that window. A comparison uses one shared threshold instead. ${perStep}`.trim();
}

function eventsTable(events) {
  const rows = events.map((e) =>
    el("tr", { "data-kind": e.kind }, el("td", { class: "num" }, fmt(e.t_s, { decimals: 2 })), el("td", {}, e.kind), el("td", {}, e.message), el("td", {}, eventDetail(e))),
  );
  byId("run-events").querySelector("tbody").replaceChildren(...rows);
}

/**
 * The run page's charts over min/max buckets: each curve of chartSpecs becomes its bucket max and
 * min with the band between them filled, so every peak and trough of the window is drawn.
 */
function envelopeCharts(parent, bellow) {
  return chartSpecs(bellow).map((spec) => {
    const series = spec.series.flatMap((s) => [
      { ...s, label: `${s.label} max` },
      { ...s, label: `${s.label} min`, width: 1 },
    ]);
    const bands = spec.series.map((s, i) => ({ series: [1 + 2 * i, 2 + 2 * i], fill: fillOf(s.color) }));
    const chart = lineChart(parent, { title: `${spec.title}, min–max`, xLabel: "t (s)", yLabel: spec.yLabel, series, bands });
    chart.spec = spec;
    chart.bellow = bellow;
    chart.root.dataset.chart = spec.pick[0][0];
    return chart;
  });
}

/** Data of an envelope chart: x, then each curve's max and min columns. */
function envelopeData(chart, view) {
  const { spec, bellow } = chart;
  const curves = spec.single ? spec.pick.map(([field, scale]) => [field, Number(bellow), scale]) : [0, 1, 2, 3, 4].map((b) => [spec.pick[0][0], b, spec.pick[0][1]]);
  return [view.t, ...curves.flatMap(([field, b, scale]) => [view.get(field, b, scale), view.lower(field, b, scale)])];
}

function drawRunCharts() {
  for (const chart of runCharts) chart.destroy();
  runCharts = [];
  if (!runSamples) return;
  const view = windowView(runSamples);
  const bellow = byId("run-bellow").value;
  runCharts = view.kind === "envelope" ? envelopeCharts(byId("run-plots"), bellow) : buildSignalCharts(byId("run-plots"), bellow);
  for (const chart of runCharts) {
    const columns = view.kind === "envelope" ? envelopeData(chart, view) : chartData(chart, view);
    chart.setData(columns);
    if (view.kind !== "envelope") chart.setNote(spreadNote(chart, columns));
    chart.setMarks(runMarks);
    chart.root.dataset.kind = view.kind;
    onSelectX(chart, (x0, x1) => zoomRun(x0, x1));
  }
}

/** The plot toolbar: what the plots show, and a button back to the whole run. */
function windowBar() {
  let bar = document.getElementById("run-window");
  if (!bar) {
    bar = el(
      "span",
      { id: "run-window", class: "muted" },
      el("span", { id: "run-window-text" }),
      " ",
      el("button", { id: "run-zoom-out", type: "button", onclick: () => zoomRun(null, null) }, "Whole run"),
    );
    byId("run-plots").closest("section").querySelector(".plots-head").append(bar);
  }
  return bar;
}

function describeWindow(body, whole) {
  windowBar();
  const span = body.n ? `${fmt(body.t_s[0], { decimals: 2 })}–${fmt((body.t_end_s ?? body.t_s).at(-1), { decimals: 2 })} s` : "no samples";
  const detail = body.kind === "envelope" ? `min/max of ${body.bucket_steps}-step buckets` : "every sample";
  byId("run-window-text").textContent = `${whole ? "Whole run" : "Zoomed"}: ${span}, ${detail} (drag across a plot to zoom)`;
  byId("run-zoom-out").style.display = whole ? "none" : "";
}

/** The fields the plots of a bellow selection draw. */
function plottedFields(bellow) {
  return [...new Set(chartSpecs(bellow).flatMap((spec) => spec.pick.map(([field]) => field)))];
}

/** The samples API query string of a window: repeated `fields` keys, as FastAPI reads a list. */
function windowQuery(t0, t1) {
  const fields = plottedFields(byId("run-bellow").value);
  return query({ points: PLOT_POINTS, t0, t1 }) + fields.map((f) => `&fields=${encodeURIComponent(f)}`).join("");
}

/** Load and draw the run's samples in [t0, t1] (null: the whole run) at plot resolution. */
async function loadRunWindow(id, t0, t1) {
  const body = await get(`/api/runs/${id}/samples${windowQuery(t0, t1)}`);
  runSamples = body;
  runWindow = { id, t0, t1 };
  drawRunCharts();
  describeWindow(body, t0 === null && t1 === null);
}

/** Zoom the run's plots to [t0, t1] s, fetched at full resolution for that window. */
function zoomRun(t0, t1) {
  if (!runWindow) return;
  const lo = t0 === null ? null : Math.max(0, t0);
  loadRunWindow(runWindow.id, lo, t1).catch((err) => say(byId("run-page-message"), err.message, "error"));
}

/** The page of one run: summary, plots of stored samples, metrics, events, configuration. */
export async function showRun(id) {
  const message = byId("run-page-message");
  say(message, "Loading…");
  try {
    const run = await get(`/api/runs/${id}`);
    byId("run-title").textContent = `Run #${run.id}${run.name ? `: ${run.name}` : ""}`;
    byId("run-summary").replaceChildren(
      el("span", { class: `status-${run.status}`, id: "run-status" }, run.status),
      run.reason ? ` (${run.reason})` : "",
      ` · ${run.object} · ${modeText(run)} · operator ${run.operator || "–"} · ${run.n_samples} steps · created ${formatTime(run.created_at)}`,
      run.notes ? el("span", { class: "muted" }, ` · ${run.notes}`) : "",
    );
    // the server names the files (Content-Disposition: run-<id>.csv, run-<id>.parquet)
    byId("run-csv").href = `/api/runs/${run.id}/samples.csv`;
    byId("run-parquet").href = `/api/runs/${run.id}/samples.parquet`;
    byId("run-config").textContent = JSON.stringify(run.config, null, 2);
    byId("run-delete").dataset.run = String(run.id);
    metricsTable(run.metrics, run.config?.protocol);
    runMarks = [];
    const [events] = await Promise.all([get(`/api/runs/${id}/events`), loadRunWindow(run.id, null, null), stepMetrics(run)]);
    const list = Array.isArray(events) ? events : events.data ?? [];
    eventsTable(list);
    runMarks = eventMarks(list);
    for (const chart of runCharts) chart.setMarks(runMarks);
    say(message, "");
  } catch (err) {
    say(message, err.message, "error");
  }
}

async function deleteRun() {
  const button = byId("run-delete");
  const id = button.dataset.run;
  if (!id || !window.confirm(`Delete run #${id} with all its samples?`)) return;
  await withPending(button, byId("run-page-message"), async () => {
    await del(`/api/runs/${id}`);
    window.location.hash = "#/runs";
  });
}

export function initRuns() {
  byId("runs-filter").addEventListener("submit", (event) => {
    event.preventDefault();
    offset = 0;
    loadRuns();
  });
  byId("runs-prev").addEventListener("click", () => {
    offset = Math.max(0, offset - PAGE);
    loadRuns();
  });
  byId("runs-next").addEventListener("click", () => {
    offset += PAGE;
    loadRuns();
  });
  byId("runs-compare").addEventListener("click", () => {
    // in the order ticked; the server takes the run with admittance off as the baseline
    const [a, b] = [...selected];
    window.location.hash = `#/compare?a=${a}&b=${b}`;
  });
  byId("run-bellow").addEventListener("change", () => {
    if (runWindow) zoomRun(runWindow.t0, runWindow.t1); // the other layout plots other fields
  });
  byId("api-token").value = apiToken();
  byId("token-form").addEventListener("submit", (event) => {
    event.preventDefault();
    setApiToken(byId("api-token").value.trim());
    say(byId("runs-message"), "Token saved.", "ok");
  });
  byId("run-delete").addEventListener("click", deleteRun);
  subscribe("runEnded", () => {
    if (!byId("view-runs").hidden) loadRuns();
  });
}
