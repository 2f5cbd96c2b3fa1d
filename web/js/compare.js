// Comparison of two runs: the paper's table (each metric for both runs and the change in %),
// with the force traces of both overlaid.

import { get, query } from "./api.js";
import { byId, el, say, withPending } from "./dom.js";
import { lineChart, mergeCurves, windowView } from "./plots.js";
import { CHANGE_PCT, fmt, METRIC_ORDER, metricDisplay, metricLabel } from "./units.js";

// Entries asked of the samples API per run: about one min/max bucket per pixel column.
const PLOT_POINTS = 1000;
let chart = null;
let traces = null;

async function fillRunSelects(a, b) {
  const response = await get(`/api/runs${query({ limit: 200 })}`);
  const runs = (response.data ?? response).filter((r) => !["pending", "running"].includes(r.status));
  const options = (chosen) =>
    runs.map((r) =>
      el("option", { value: r.id, selected: String(r.id) === String(chosen) }, `#${r.id} ${r.name || ""} (${r.object}, ${r.status})`),
    );
  byId("compare-a").replaceChildren(...options(a ?? runs[1]?.id));
  byId("compare-b").replaceChildren(...options(b ?? runs[0]?.id));
}

function changeCell(pct) {
  if (pct === null || pct === undefined) return el("td", { class: "num" }, "–");
  const text = `${fmt(pct, CHANGE_PCT)} %`;
  const direction = pct < 0 ? "change-down" : pct > 0 ? "change-up" : "";
  return el("td", { class: `num ${direction}`, "data-change": pct }, text);
}

const pct = (v) => `${fmt(v, CHANGE_PCT)} %`;
/** The paper's tables print forces to four decimals: shown as printed, no digit added. */
const PAPER_FORCE = { decimals: 4 };

/** The paper's figure for one metric, as its tables print it (or "–" where it has none). */
export function paperText(figure) {
  if (!figure) return "–";
  if (figure.not_reported) return "not reported";
  if (figure.change_pct_range) {
    const [lo, hi] = figure.change_pct_range;
    return `${pct(lo)} to ${pct(hi)}`;
  }
  const change = figure.change_pct === undefined ? "" : pct(figure.change_pct);
  if (figure.baseline !== undefined) return `${fmt(figure.baseline, PAPER_FORCE)} → ${fmt(figure.other, PAPER_FORCE)} N (${change})`;
  return change;
}

function columnHead(id, run, role) {
  const head = byId(id);
  head.replaceChildren(
    el("span", { class: "col-label" }, run.label),
    el("br"),
    el("small", {}, `${role} · run #${run.id}${run.name ? ` ${run.name}` : ""}`),
  );
  head.dataset.run = String(run.id);
}

function thresholdText(result) {
  const base = result.runs.baseline;
  if (result.force_threshold_n === null) {
    return `No shared force threshold: the metrics of the baseline, run #${base.id}, cannot be computed.`;
  }
  const [t0, t1] = result.threshold_window_s;
  return `One shared force threshold, ${fmt(result.force_threshold_n)} N (hysteresis ${fmt(result.hysteresis_n)} N): `
    + `half the peak of the bellow-averaged force of the baseline, run #${base.id}, over its kept window `
    + `${fmt(t0, { decimals: 1 })}–${fmt(t1, { decimals: 1 })} s (the first cycle discarded). Change = (other − baseline) / baseline.`;
}

function renderTable(result) {
  const { baseline, other } = result.runs;
  columnHead("compare-col-base", baseline, "baseline");
  columnHead("compare-col-other", other, "compared");
  const paper = result.paper?.applies ? result.paper : null;
  byId("compare-col-paper").hidden = !paper;
  const which = result.force_threshold_n === null ? "" : `the shared threshold, ${fmt(result.force_threshold_n)} N`;
  const names = [...METRIC_ORDER.filter((n) => n in result.metrics), ...Object.keys(result.metrics).filter((n) => !METRIC_ORDER.includes(n))];
  const rows = names.map((name) => {
    const m = result.metrics[name];
    const { scale } = metricDisplay(name);
    const value = (v) => (v === null || v === undefined ? "–" : fmt(v * scale));
    const cells = [
      el("th", { scope: "row" }, metricLabel(name, which)),
      el("td", { class: "num", "data-role": "baseline" }, value(m.baseline)),
      el("td", { class: "num", "data-role": "other" }, value(m.other)),
      changeCell(m.change_pct),
    ];
    if (paper) cells.push(el("td", { class: "num", "data-role": "paper" }, paperText(paper.metrics[name])));
    return el("tr", { "data-metric": name }, ...cells);
  });
  byId("compare-table").querySelector("tbody").replaceChildren(...rows);
  byId("compare-threshold").textContent = thresholdText(result);
  byId("compare-warnings").replaceChildren(...result.warnings.map((w) => el("li", {}, w)));
  const note = paper
    ? `Paper: the ${paper.object} of the paper's Tables 3 and 4 (admittance off → on); it reports the time above threshold as one range for all objects.`
    : result.paper?.note ? `Paper figures not shown: ${result.paper.note}.` : "";
  byId("compare-paper-note").textContent = note;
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
  const [a, b] = traces; // baseline, then the other
  chart = lineChart(byId("compare-plot"), {
    title: traceTitle(bellow, traces),
    xLabel: "t (s)",
    yLabel: "N",
    height: 260,
    series: [
      { label: `${a.label} (run #${a.id})`, color: "#1f77b4", width: 3.5, spanGaps: true },
      { label: `${b.label} (run #${b.id})`, color: "#d62728", spanGaps: true },
    ],
  });
  chart.setData(mergeCurves([forceCurve(a.samples, bellow), forceCurve(b.samples, bellow)]));
}

async function samplesOf(run) {
  const samples = await get(`/api/runs/${run.id}/samples${query({ points: PLOT_POINTS, fields: "force_n" })}`);
  return { id: run.id, label: run.label, samples };
}

async function compare(a, b, baseline) {
  const message = byId("compare-message");
  say(message, "");
  await withPending(byId("btn-compare"), message, async () => {
    const result = await get(`/api/compare${query({ a, b, baseline })}`);
    renderTable(result);
    traces = await Promise.all([samplesOf(result.runs.baseline), samplesOf(result.runs.other)]);
    drawTraces();
    const { baseline: base, other } = result.runs;
    say(message, `${other.label} (run #${other.id}) against the baseline, ${base.label} (run #${base.id}).`, "ok");
  });
}

/** The URL of a comparison: #/compare?a=&b= and, when the user marked one, &baseline=. */
export function compareHash(a, b, baseline) {
  return `#/compare?a=${a}&b=${b}${baseline ? `&baseline=${baseline}` : ""}`;
}

/** Route #/compare?a=&b=[&baseline=]: fill the run lists and compare when both are given. */
export async function showCompare(params) {
  const a = params.get("a");
  const b = params.get("b");
  const baseline = params.get("baseline");
  try {
    await fillRunSelects(a, b);
  } catch (err) {
    say(byId("compare-message"), err.message, "error");
    return;
  }
  byId("compare-baseline").value = baseline === a && a ? "a" : baseline === b && b ? "b" : "";
  if (a && b) await compare(a, b, baseline);
}

export function initCompare() {
  byId("compare-form").addEventListener("submit", (event) => {
    event.preventDefault();
    const a = byId("compare-a").value;
    const b = byId("compare-b").value;
    if (!a || !b) return;
    const mark = byId("compare-baseline").value;
    const baseline = mark === "a" ? a : mark === "b" ? b : null;
    // keep the URL shareable; the hashchange handler runs the comparison
    const hash = compareHash(a, b, baseline);
    if (window.location.hash === hash) compare(a, b, baseline);
    else window.location.hash = hash;
  });
  byId("compare-bellow").addEventListener("change", drawTraces);
}
