// Comparison of two runs: the paper's table (each metric for both runs and the change in %),
// with the force traces of both overlaid; of two protocol runs, of one protocol step of each
// (GET /api/compare?step=K, each run over its own span of the step).

import { get, query } from "./api.js";
import { byId, el, say, withPending } from "./dom.js";
import { lineChart, mergeCurves, windowView } from "./plots.js";
import { CHANGE_PCT, fmt, METRIC_ORDER, metricDisplay, metricLabel } from "./units.js";

// Entries asked of the samples API per run: about one min/max bucket per pixel column.
const PLOT_POINTS = 1000;
let chart = null;
let traces = null;
let offered = []; // the ended runs the lists offer (GET /api/runs), with their configuration

async function fillRunSelects(a, b) {
  const response = await get(`/api/runs${query({ limit: 200 })}`);
  const runs = (response.data ?? response).filter((r) => !["pending", "running"].includes(r.status));
  offered = runs;
  const options = (chosen) =>
    runs.map((r) =>
      el("option", { value: r.id, selected: String(r.id) === String(chosen) }, `#${r.id} ${r.name || ""} (${r.object}, ${r.status})`),
    );
  byId("compare-a").replaceChildren(...options(a ?? runs[1]?.id));
  byId("compare-b").replaceChildren(...options(b ?? runs[0]?.id));
}

/** The protocol of a run the lists offer, or null (a run of a mode). */
function protocolOf(id) {
  return offered.find((r) => String(r.id) === String(id))?.config?.protocol ?? null;
}

/** The steps of the two chosen runs' protocols, index by index ("2. phase II", or both names
 * where they differ); none unless both runs played a protocol. */
export function sharedSteps(pa, pb) {
  if (!pa || !pb) return [];
  const n = Math.min(pa.steps.length, pb.steps.length);
  return Array.from({ length: n }, (_, i) => {
    const [x, y] = [pa.steps[i].name, pb.steps[i].name];
    return { index: i, label: `${i + 1}. ${x === y ? x : `${x} / ${y}`}` };
  });
}

/** The step list: shown when both chosen runs are protocol runs. */
function fillSteps(chosen) {
  const steps = sharedSteps(protocolOf(byId("compare-a").value), protocolOf(byId("compare-b").value));
  byId("compare-step-label").hidden = steps.length === 0;
  const keep = chosen ?? byId("compare-step").value;
  byId("compare-step").replaceChildren(el("option", { value: "" }, "whole runs"),
    ...steps.map((s) => el("option", { value: String(s.index), selected: String(s.index) === String(keep) }, s.label)));
}

/** The step chosen (its index as text), or "" for the whole runs. */
function chosenStep() {
  return byId("compare-step-label").hidden ? "" : byId("compare-step").value;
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

const WHOLE_TITLE = "Metrics (bellow average), change from the baseline";

function renderTable(result) {
  const { baseline, other } = result.runs;
  const step = result.step ?? null;
  const name = step === null ? "" : byId("compare-step").selectedOptions[0]?.textContent ?? `${step + 1}`;
  byId("compare-table-title").textContent = step === null ? WHOLE_TITLE
    : `Metrics of protocol step ${name} (bellow average), change from the baseline`;
  byId("compare-table").dataset.step = step === null ? "" : String(step);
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
function forceCurve(samples, bellow, from = 0) {
  const view = windowView(samples);
  const x = from ? view.t.map((t) => t - from) : view.t; // a step's: from its start
  if (bellow !== "mean") return { x, y: view.get("force_n", Number(bellow)) };
  const columns = [0, 1, 2, 3, 4].map((b) => view.get("force_n", b));
  const y = view.t.map((_, i) => columns.reduce((sum, c) => sum + c[i], 0) / columns.length);
  return { x, y };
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
  const step = a.span !== null;
  chart = lineChart(byId("compare-plot"), {
    title: `${traceTitle(bellow, traces)}${step ? ", over the step (each run from its start)" : ""}`,
    xLabel: step ? "t from the step's start (s)" : "t (s)",
    yLabel: "N",
    height: 260,
    series: [
      { label: `${a.label} (run #${a.id})`, color: "#1f77b4", width: 3.5, spanGaps: true },
      { label: `${b.label} (run #${b.id})`, color: "#d62728", spanGaps: true },
    ],
  });
  const from = (trace) => trace.span?.t0 ?? 0;
  chart.setData(mergeCurves([forceCurve(a.samples, bellow, from(a)), forceCurve(b.samples, bellow, from(b))]));
}

/** A run's span of protocol step `index` from its step events ({t0, t1}, t1 null: to its end). */
async function stepSpan(runId, index) {
  const steps = (await get(`/api/runs/${runId}/events`)).filter((e) => e.kind === "step");
  const at = steps.findIndex((e) => e.data?.index === index);
  if (at < 0) return null;
  return { t0: steps[at].t_s, t1: steps[at + 1]?.t_s ?? null };
}

async function samplesOf(run, step) {
  const span = step === null ? null : await stepSpan(run.id, step);
  const window = span ? { t0: span.t0, t1: span.t1 } : {};
  const samples = await get(`/api/runs/${run.id}/samples${query({ points: PLOT_POINTS, fields: "force_n", ...window })}`);
  return { id: run.id, label: run.label, samples, span };
}

async function compare(a, b, baseline, step = null) {
  const message = byId("compare-message");
  say(message, "");
  await withPending(byId("btn-compare"), message, async () => {
    const result = await get(`/api/compare${query({ a, b, baseline, step })}`);
    renderTable(result);
    const index = result.step ?? null;
    traces = await Promise.all([samplesOf(result.runs.baseline, index), samplesOf(result.runs.other, index)]);
    drawTraces();
    const { baseline: base, other } = result.runs;
    const which = index === null ? "" : `, protocol step ${index + 1} of each`;
    say(message, `${other.label} (run #${other.id}) against the baseline, ${base.label} (run #${base.id})${which}.`, "ok");
  });
}

/** The URL of a comparison: #/compare?a=&b= and, when the user marked one, &baseline=, and of
 * one protocol step, &step=. */
export function compareHash(a, b, baseline, step = "") {
  return `#/compare?a=${a}&b=${b}${baseline ? `&baseline=${baseline}` : ""}${step !== "" && step !== null ? `&step=${step}` : ""}`;
}

/** Route #/compare?a=&b=[&baseline=][&step=]: fill the run lists and compare when both are
 * given. */
export async function showCompare(params) {
  const a = params.get("a");
  const b = params.get("b");
  const baseline = params.get("baseline");
  const step = params.get("step");
  try {
    await fillRunSelects(a, b);
  } catch (err) {
    say(byId("compare-message"), err.message, "error");
    return;
  }
  fillSteps(step ?? "");
  byId("compare-baseline").value = baseline === a && a ? "a" : baseline === b && b ? "b" : "";
  const index = /^\d+$/.test(step ?? "") && !byId("compare-step-label").hidden ? step : null;
  if (a && b) await compare(a, b, baseline, index);
}

export function initCompare() {
  byId("compare-form").addEventListener("submit", (event) => {
    event.preventDefault();
    const a = byId("compare-a").value;
    const b = byId("compare-b").value;
    if (!a || !b) return;
    const mark = byId("compare-baseline").value;
    const baseline = mark === "a" ? a : mark === "b" ? b : null;
    const step = chosenStep();
    // keep the URL shareable; the hashchange handler runs the comparison
    const hash = compareHash(a, b, baseline, step);
    if (window.location.hash === hash) compare(a, b, baseline, step === "" ? null : step);
    else window.location.hash = hash;
  });
  byId("compare-bellow").addEventListener("change", drawTraces);
  for (const id of ["compare-a", "compare-b"]) byId(id).addEventListener("change", () => fillSteps());
}
