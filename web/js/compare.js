// Comparison of two runs: the paper's table (each metric for both runs and the change in %),
// with the force traces of both overlaid.

import { get, query } from "./api.js";
import { byId, el, say, withPending } from "./dom.js";
import { lineChart, mergeCurves, windowView } from "./plots.js";
import { fmt, METRIC_ORDER, metricDisplay } from "./units.js";

// Entries asked of the samples API per run: about one min/max bucket per pixel column.
const PLOT_POINTS = 1000;
let chart = null;
let traces = null;

async function fillRunSelects(a, b) {
  const response = await get(`/api/runs${query({ limit: 200 })}`);
  const runs = response.data ?? response;
  const options = (chosen) =>
    runs.map((r) =>
      el("option", { value: r.id, selected: String(r.id) === String(chosen) }, `#${r.id} ${r.name || ""} (${r.object}, ${r.status})`),
    );
  byId("compare-a").replaceChildren(...options(a ?? runs[1]?.id));
  byId("compare-b").replaceChildren(...options(b ?? runs[0]?.id));
}

function changeCell(pct) {
  if (pct === null || pct === undefined) return el("td", { class: "num" }, "–");
  const text = `${pct > 0 ? "+" : ""}${pct.toFixed(2)} %`;
  const direction = pct < 0 ? "change-down" : pct > 0 ? "change-up" : "";
  return el("td", { class: `num ${direction}`, "data-change": pct }, text);
}

function renderTable(result) {
  byId("compare-col-a").textContent = `Run #${result.a}`;
  byId("compare-col-b").textContent = `Run #${result.b}`;
  const names = [...METRIC_ORDER.filter((n) => n in result.metrics), ...Object.keys(result.metrics).filter((n) => !METRIC_ORDER.includes(n))];
  const rows = names.map((name) => {
    const m = result.metrics[name];
    const { label, unit, scale } = metricDisplay(name);
    const value = (v) => (v === null || v === undefined ? "–" : fmt(v * scale));
    return el(
      "tr",
      { "data-metric": name },
      el("th", { scope: "row" }, unit ? `${label} (${unit})` : label),
      el("td", { class: "num" }, value(m.a)),
      el("td", { class: "num" }, value(m.b)),
      changeCell(m.change_pct),
    );
  });
  byId("compare-table").querySelector("tbody").replaceChildren(...rows);
  byId("compare-threshold").textContent =
    `One shared force threshold ${fmt(result.force_threshold_n)} N (from run #${result.baseline}); change = (B − A) / A.`;
}

/**
 * Force of one bellow, or the mean of the five, against time. For a long run (min/max buckets)
 * the curve is each bucket's max: every force peak is drawn; "mean" is then the mean of the five
 * bellows' maxima per bucket (said in the title: the peaks of the mean itself are not stored).
 */
function forceCurve(samples, bellow) {
  const view = windowView(samples);
  if (bellow !== "mean") return { x: view.t, y: view.get("force_n", Number(bellow)) };
  const columns = [0, 1, 2, 3, 4].map((b) => view.get("force_n", b));
  const y = view.t.map((_, i) => columns.reduce((sum, c) => sum + c[i], 0) / columns.length);
  return { x: view.t, y };
}

function traceTitle(bellow, [a, b]) {
  const buckets = a.samples.kind === "envelope" || b.samples.kind === "envelope";
  if (bellow !== "mean") return `Force, bellow ${Number(bellow) + 1}${buckets ? " (max per bucket)" : ""}`;
  return buckets ? "Force, mean of the five bellows' maxima per bucket" : "Force, mean of the five bellows";
}

function drawTraces() {
  if (chart) chart.destroy();
  chart = null;
  if (!traces) return;
  const bellow = byId("compare-bellow").value;
  const [a, b] = traces;
  chart = lineChart(byId("compare-plot"), {
    title: traceTitle(bellow, traces),
    xLabel: "t (s)",
    yLabel: "N",
    height: 260,
    series: [
      { label: `run #${a.id}`, color: "#1f77b4", width: 3.5, spanGaps: true },
      { label: `run #${b.id}`, color: "#d62728", spanGaps: true },
    ],
  });
  chart.setData(mergeCurves([forceCurve(a.samples, bellow), forceCurve(b.samples, bellow)]));
}

async function samplesOf(id) {
  return { id, samples: await get(`/api/runs/${id}/samples${query({ points: PLOT_POINTS, fields: "force_n" })}`) };
}

async function compare(a, b) {
  const message = byId("compare-message");
  say(message, "");
  await withPending(byId("btn-compare"), message, async () => {
    const result = await get(`/api/compare${query({ a, b })}`);
    renderTable(result);
    traces = await Promise.all([samplesOf(a), samplesOf(b)]);
    drawTraces();
    say(message, `Run #${a} against run #${b}.`, "ok");
  });
}

/** Route #/compare?a=&b=: fill the run lists and compare when both are given. */
export async function showCompare(params) {
  const a = params.get("a");
  const b = params.get("b");
  try {
    await fillRunSelects(a, b);
  } catch (err) {
    say(byId("compare-message"), err.message, "error");
    return;
  }
  if (a && b) await compare(a, b);
}

export function initCompare() {
  byId("compare-form").addEventListener("submit", (event) => {
    event.preventDefault();
    const a = byId("compare-a").value;
    const b = byId("compare-b").value;
    if (!a || !b) return;
    // keep the URL shareable; the hashchange handler runs the comparison
    const hash = `#/compare?a=${a}&b=${b}`;
    if (window.location.hash === hash) compare(a, b);
    else window.location.hash = hash;
  });
  byId("compare-bellow").addEventListener("change", drawTraces);
}
