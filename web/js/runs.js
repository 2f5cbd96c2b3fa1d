// Run history (filters, paging, selection for comparison) and the page of one run.

import { apiToken, del, get, query, setApiToken } from "./api.js";
import { byId, el, formatTime, say, withPending } from "./dom.js";
import { eventDetail } from "./events.js";
import { buildSignalCharts, chartData, viewFromSamples } from "./signals.js";
import { subscribe } from "./state.js";
import { fmt, METRIC_ORDER, metricDisplay } from "./units.js";

const PAGE = 25;
const MAX_PLOT_POINTS = 3000;
let offset = 0;
let total = 0;
const selected = new Set();
let runCharts = [];
let runSamples = null;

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
    el("td", {}, run.mode),
    el("td", {}, run.operator),
    el("td", {}, formatTime(run.created_at)),
    el("td", { class: "num" }, String(run.n_samples ?? "")),
    el("td", { class: "num", "data-metric": "mean_force_n" }, fmt(run.metrics?.mean_force_n)),
    el("td", {}, box),
  );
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

function metricsTable(metrics) {
  const body = byId("run-metrics").querySelector("tbody");
  if (!metrics) {
    body.replaceChildren(el("tr", {}, el("td", {}, "No metrics (the run has not ended, or was too short).")));
    return;
  }
  const names = METRIC_ORDER.filter((n) => n in metrics);
  const rows = names.map((name) => {
    const { label, unit, scale } = metricDisplay(name);
    return el("tr", { "data-metric": name }, el("th", { scope: "row" }, label), el("td", { class: "num" }, fmt(metrics[name] * scale)), el("td", {}, unit));
  });
  if (metrics.force_threshold_n !== undefined) {
    rows.push(el("tr", { "data-metric": "force_threshold_n" }, el("th", { scope: "row" }, "Force threshold"), el("td", { class: "num" }, fmt(metrics.force_threshold_n)), el("td", {}, "N")));
  }
  body.replaceChildren(...rows);
}

function eventsTable(events) {
  const rows = events.map((e) =>
    el("tr", { "data-kind": e.kind }, el("td", { class: "num" }, e.t_s === null || e.t_s === undefined ? "–" : e.t_s.toFixed(2)), el("td", {}, e.kind), el("td", {}, e.message), el("td", {}, eventDetail(e))),
  );
  byId("run-events").querySelector("tbody").replaceChildren(...rows);
}

function drawRunCharts() {
  for (const chart of runCharts) chart.destroy();
  runCharts = [];
  if (!runSamples) return;
  runCharts = buildSignalCharts(byId("run-plots"), byId("run-bellow").value);
  const view = viewFromSamples(runSamples);
  for (const chart of runCharts) chart.setData(chartData(chart, view));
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
      ` · ${run.object} · ${run.mode} · operator ${run.operator || "–"} · ${run.n_samples} steps · created ${formatTime(run.created_at)}`,
      run.notes ? el("span", { class: "muted" }, ` · ${run.notes}`) : "",
    );
    byId("run-csv").href = `/api/runs/${run.id}/samples.csv`;
    byId("run-csv").setAttribute("download", `antrum-run-${run.id}.csv`);
    byId("run-config").textContent = JSON.stringify(run.config, null, 2);
    byId("run-delete").dataset.run = String(run.id);
    metricsTable(run.metrics);
    const [events, samples] = await Promise.all([
      get(`/api/runs/${id}/events`),
      get(`/api/runs/${id}/samples${query({ every: Math.max(1, Math.ceil((run.n_samples || 1) / MAX_PLOT_POINTS)) })}`),
    ]);
    eventsTable(Array.isArray(events) ? events : events.data ?? []);
    runSamples = samples;
    drawRunCharts();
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
    const [a, b] = [...selected].sort((x, y) => x - y);
    window.location.hash = `#/compare?a=${a}&b=${b}`;
  });
  byId("run-bellow").addEventListener("change", drawRunCharts);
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
