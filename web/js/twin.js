// The run page's twin card: replay the run (POST /api/runs/{id}/replay), say how a replay
// compares with its source (GET .../difference), and lay the run's simulation on a rig profile
// over its measurement (GET /api/runs/{id}/twin): displacement, force and pressure of one bellow,
// their NRMSE per bellow, and, with an admittance-off/on partner run of the same object, the
// paper's four force curves (Fig. 5c: simulated and measured, off and on).

import { get, post } from "./api.js";
import { byId, el, say, withPending } from "./dom.js";
import { lineChart, mergeCurves } from "./plots.js";
import { fmt } from "./units.js";

/** What each signal is drawn in: label, unit, factor from SI. */
const SIGNALS = {
  disp_m: ["Displacement", "mm", 1e3],
  force_n: ["Contact force", "N", 1],
  pressure_pa: ["Pressure", "kPa", 1e-3],
};
const MEASURED = "#1f77b4";
const SIMULATED = "#d62728";

let run = null;
let charts = [];
let shown = null; // {twin, partner, partnerTwin}

function clearCharts() {
  for (const chart of charts) chart.destroy();
  charts = [];
}

/** Called when the run page shows run `runId` (after its record is read). */
export async function showTwin(runId) {
  clearCharts();
  shown = null;
  byId("twin-nrmse").replaceChildren();
  say(byId("twin-message"), "");
  say(byId("twin-summary"), "");
  say(byId("replay-message"), "");
  run = await get(`/api/runs/${runId}`);
  await Promise.all([fillProfiles(), fillPartners(), describeReplay()]);
}

async function fillProfiles() {
  const select = byId("twin-profile");
  const profiles = await get("/api/profiles");
  const own = el("option", { value: "" }, "the run's own rig (or the design)");
  select.replaceChildren(
    own,
    ...profiles.map((p) => el("option", { value: String(p.id) }, `profile #${p.id}: ${p.name}`)),
  );
}

const admittanceOn = (r) => Boolean(r?.config?.admittance?.enabled);

/** Ended runs of the same object with the other admittance setting: Fig. 5c's partner. */
async function fillPartners() {
  const select = byId("twin-partner");
  const query = new URLSearchParams({ object: run.object, limit: "200" });
  const found = await get(`/api/runs?${query}`);
  const partners = found.data.filter(
    (r) => r.id !== run.id && r.n_samples > 0 && admittanceOn(r) !== admittanceOn(run)
      && !["pending", "running"].includes(r.status),
  );
  select.replaceChildren(
    el("option", { value: "" }, partners.length ? "none" : "no run of this object with admittance " + (admittanceOn(run) ? "off" : "on")),
    ...partners.map((r) => el("option", { value: String(r.id) },
      `#${r.id} ${r.name || ""} (admittance ${admittanceOn(r) ? "on" : "off"})`.replace("  ", " "))),
  );
}

async function describeReplay() {
  const node = byId("replay-source");
  if (run.source_run_id === null || run.source_run_id === undefined) {
    node.hidden = true;
    return;
  }
  node.hidden = false;
  const source = () => el("a", { href: `#/runs/${run.source_run_id}` }, `#${run.source_run_id}`);
  if (["pending", "running"].includes(run.status)) {
    node.replaceChildren("This run replays run ", source(), ": it is still running (reload the page when it has ended).");
    return;
  }
  node.replaceChildren("This run replays run ", source(), ": comparing…");
  try {
    const diff = await get(`/api/runs/${run.id}/difference`);
    const verdict = diff.identical
      ? `identical, every signal bit for bit over ${diff.steps_compared} steps.`
      : `differs from step ${diff.first_different_step} (largest |Δx| ${fmt(diff.max_abs_difference.disp_m * 1e3)} mm, |ΔF| ${fmt(diff.max_abs_difference.force_n)} N).`;
    node.replaceChildren("This run replays run ", source(), `: ${verdict}`);
  } catch (err) {
    node.append(` (${err.message})`);
  }
}

async function replay() {
  const message = byId("replay-message");
  await withPending(byId("btn-replay"), message, async () => {
    const again = await post(`/api/runs/${run.id}/replay`, {});
    message.replaceChildren(
      "Replay started as ",
      el("a", { href: `#/runs/${again.id}` }, `run #${again.id}`),
      " (simulated, as fast as it goes).",
    );
    message.className = "message ok";
  });
}

async function drawTwin() {
  const message = byId("twin-message");
  await withPending(byId("btn-twin"), message, async () => {
    say(message, "Simulating…");
    const profile = byId("twin-profile").value;
    const query = profile ? `?profile=${profile}` : "";
    const started = performance.now();
    const partnerId = byId("twin-partner").value;
    const [twin, partnerTwin] = await Promise.all([
      get(`/api/runs/${run.id}/twin${query}`),
      partnerId ? get(`/api/runs/${partnerId}/twin${query}`) : Promise.resolve(null),
    ]);
    const seconds = (performance.now() - started) / 1e3;
    shown = { twin, partnerTwin, partnerId };
    say(message, "");
    say(byId("twin-summary"),
      `Simulated on ${twin.plays} with ideal sensors: ${twin.n_steps} steps in ${fmt(twin.simulated_s, 2)} s of simulation (${fmt(seconds, 2)} s in all). Plotted: every ${twin.stride === 1 ? "" : `${twin.stride}th `}step.`);
    nrmseTable(twin);
    plot();
  });
}

function nrmseTable(twin) {
  const head = el("tr", {}, el("th", { scope: "col" }, "NRMSE"),
    ...[1, 2, 3, 4, 5].map((b) => el("th", { scope: "col", class: "num" }, `bellow ${b}`)),
    el("th", { scope: "col", class: "num" }, "worst"));
  const rows = Object.entries(twin.signals).map(([name, s]) =>
    el("tr", { "data-signal": name }, el("th", { scope: "row" }, SIGNALS[name][0]),
      ...s.nrmse.map((v) => el("td", { class: "num" }, v === null ? "–" : `${fmt(100 * v, 3)} %`)),
      el("td", { class: "num", "data-worst": s.worst ?? "" }, s.worst === null ? "–" : `${fmt(100 * s.worst, 3)} %`)));
  const notes = Object.values(twin.signals).filter((s) => s.note).map((s) => el("li", {}, s.note));
  byId("twin-nrmse").replaceChildren(
    el("table", { class: "table" }, el("thead", {}, head), el("tbody", {}, ...rows)),
    notes.length ? el("ul", { class: "hint" }, ...notes) : "",
  );
}

function plot() {
  clearCharts();
  if (!shown) return;
  const bellow = Number(byId("twin-bellow").value);
  const parent = byId("twin-plots");
  const { twin, partnerTwin, partnerId } = shown;
  for (const [name, [label, unit, scale]] of Object.entries(SIGNALS)) {
    const s = twin.signals[name];
    const chart = lineChart(parent, {
      title: `${label}, bellow ${bellow + 1}: measured and simulated`,
      xLabel: "t (s)",
      yLabel: unit,
      series: [
        { label: "measured", color: MEASURED },
        { label: "simulated", color: SIMULATED, dash: [6, 3] },
      ],
    });
    chart.root.dataset.signal = name;
    chart.setData([twin.t_s, s.measured.map((r) => r[bellow] * scale), s.simulated.map((r) => r[bellow] * scale)]);
    charts.push(chart);
  }
  if (partnerTwin) charts.push(fourCurves(parent, bellow, twin, partnerTwin, partnerId));
}

/** Fig. 5c: force of one bellow, simulated and measured, admittance off and on. */
function fourCurves(parent, bellow, twin, partnerTwin, partnerId) {
  const [off, on] = admittanceOn(run) ? [partnerTwin, twin] : [twin, partnerTwin];
  const [offId, onId] = admittanceOn(run) ? [partnerId, run.id] : [run.id, partnerId];
  const curve = (t, key) => ({ x: t.t_s, y: t.signals.force_n[key].map((r) => r[bellow]) });
  const chart = lineChart(parent, {
    title: `Force, bellow ${bellow + 1}: admittance off (run #${offId}) and on (run #${onId}), simulated and measured`,
    xLabel: "t (s)",
    yLabel: "N",
    height: 240,
    series: [
      { label: "simulated, off", color: "#7f7f7f", dash: [6, 3], spanGaps: true },
      { label: "simulated, on", color: "#2ca02c", dash: [6, 3], spanGaps: true },
      { label: "measured, off", color: "#000000", spanGaps: true },
      { label: "measured, on", color: "#9467bd", spanGaps: true },
    ],
  });
  chart.root.dataset.signal = "fig5c";
  // each run on its own time axis (both start at t = 0), merged onto one x
  chart.setData(mergeCurves([curve(off, "simulated"), curve(on, "simulated"), curve(off, "measured"), curve(on, "measured")]));
  return chart;
}

export function initTwin() {
  byId("btn-twin").addEventListener("click", drawTwin);
  byId("btn-replay").addEventListener("click", replay);
  byId("twin-bellow").addEventListener("change", plot);
}
