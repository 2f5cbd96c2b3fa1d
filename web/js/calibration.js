// Calibration: fit the three-phase contact model to an uploaded CSV or to a run's samples,
// then draw the data with the fitted model and the three baselines and list their R².

import { ApiError, get, post } from "./api.js";
import { byId, el, formatTime, say, withPending } from "./dom.js";
import { clearRefusals, showRefusals } from "./fielderrors.js";
import { lineChart, mergeCurves } from "./plots.js";
import { publish } from "./state.js";
import { fmt, mm, toM } from "./units.js";

export const MODELS = [
  ["three_phase", "three-phase (Hertz → GW → power law)", "#d62728"],
  ["piecewise_linear", "piecewise-linear", "#2ca02c"],
  ["power_law", "power law aδ^b", "#9467bd"],
  ["linear", "linear aδ + b", "#ff7f0e"],
];
const PARAM_UNITS = {
  k_h: "N/m^1.5", delta1_m: "mm", c_gw_n: "N", sigma_s_m: "mm", delta2_m: "mm",
  k_p: "N/m^n", n: "", w1_m: "mm", w2_m: "mm",
};
let chart = null;
/** Where the server's refusals of a fit are shown (POST /api/calibrations). */
const FIELDS = {
  name: { id: "calib-name", label: "Name" },
  run_id: { id: "calib-run", label: "Run" },
  contact_m: { id: "calib-contact", label: "Contact point x_c", unit: { name: "mm", scale: 1e3 } },
  file: { id: "calib-file", label: "CSV file" },
};

/**
 * The data points and the model curves of a stored fit, in mm and N. The API's curve is
 * {delta_m: grid, force_n: {three_phase, linear, power_law, piecewise_linear}, data: {delta_m,
 * force_n}} (SI).
 */
export function curvesOf(curve) {
  const data = curve.data ?? { delta_m: [], force_n: [] };
  const grid = curve.delta_m ?? [];
  const predictions = curve.force_n ?? {};
  const models = MODELS.filter(([name]) => Array.isArray(predictions[name])).map(([name, label, color]) => ({
    name, label, color, x: grid.map(mm), y: predictions[name],
  }));
  return { data: { x: data.delta_m.map(mm), y: data.force_n }, models };
}

/** "<name>: N samples fitted" (and how many of them are drawn, when fewer). */
function fitTitle(calibration, drawn) {
  const fitted = calibration.curve?.n_fitted ?? calibration.n_points;
  const shown = drawn < fitted ? ` (${drawn} of them drawn)` : "";
  return `${calibration.name}: ${fitted} samples fitted${shown}`;
}

function drawFit(calibration) {
  if (chart) chart.destroy();
  chart = null;
  if (!calibration.curve) return;
  const { data, models } = curvesOf(calibration.curve);
  chart = lineChart(byId("calib-plot"), {
    title: fitTitle(calibration, data.x.length),
    xLabel: "compression δ (mm)",
    yLabel: "force (N)",
    height: 320,
    series: [
      { label: "data", color: "#1f77b4", dotsOnly: true, spanGaps: false },
      ...models.map((m) => ({ label: m.label, color: m.color, width: m.name === "three_phase" ? 2.5 : 1.5, spanGaps: true })),
    ],
  });
  chart.setData(mergeCurves([data, ...models]));
}

function renderResult(calibration) {
  const r2 = calibration.r2 ?? {};
  byId("calib-r2").querySelector("tbody").replaceChildren(
    ...MODELS.filter(([name]) => name in r2).map(([name, label]) =>
      el("tr", { "data-model": name }, el("th", { scope: "row" }, label), el("td", { class: "num" }, fmt(r2[name], 5))),
    ),
  );
  const params = calibration.params ?? {};
  const rows = Object.entries(params).map(([name, value]) => {
    const unit = PARAM_UNITS[name] ?? "";
    const shown = unit === "mm" ? mm(value) : value;
    return el("tr", {}, el("th", { scope: "row" }, name.replace(/_m$|_n$/, "")), el("td", { class: "num" }, fmt(shown)), el("td", {}, unit));
  });
  // x_c is measured only in a fit from a run; an uploaded δ–F curve has none of its own, and
  // its x_c only says where a simulated run places the object
  const contact = calibration.contact_m;
  if (Array.isArray(contact) && String(calibration.source).startsWith("run:")) {
    rows.push(el("tr", { "data-param": "x_c" }, el("th", { scope: "row" }, "x_c (contact point)"), el("td", { class: "num" }, contact.map((c) => fmt(mm(c))).join(", ")), el("td", {}, "mm")));
  } else if (Array.isArray(contact)) {
    rows.push(el("tr", { "data-param": "placement" }, el("th", { scope: "row" }, "placed at (simulated runs)"), el("td", { class: "num" }, contact.map((c) => fmt(mm(c))).join(", ")), el("td", {}, "mm")));
  }
  byId("calib-params").querySelector("tbody").replaceChildren(...rows);
  drawFit(calibration);
}

async function loadList() {
  const response = await get("/api/calibrations");
  const list = Array.isArray(response) ? response : response.data ?? [];
  byId("calib-list").querySelector("tbody").replaceChildren(
    ...list.map((c) =>
      el(
        "tr",
        { "data-calibration": c.id },
        el("td", {}, `#${c.id}`),
        el("td", {}, c.name),
        el("td", {}, c.source),
        el("td", {}, formatTime(c.created_at)),
        el("td", { class: "num" }, fmt(c.n_points)),
        el("td", { class: "num" }, fmt(c.r2?.three_phase, 5)),
        el("td", {}, el("button", { type: "button", onclick: () => renderResult(c) }, "Show")),
      ),
    ),
  );
}

async function loadRunsForFit() {
  const response = await get("/api/runs?limit=200");
  const runs = (response.data ?? response).filter((r) => !["pending", "running"].includes(r.status));
  byId("calib-run").replaceChildren(
    ...runs.map((r) => el("option", { value: r.id }, `#${r.id} ${r.name || ""} (${r.object})`)),
  );
}

/** POST /api/calibrations from the form: the uploaded CSV, or the run's samples. */
async function request(name) {
  if (byId("calib-src-file").checked) {
    const file = byId("calib-file").files[0];
    if (!file) {
      const detail = [{ loc: ["body", "file"], msg: "choose a CSV file first", type: "missing" }];
      throw new ApiError(422, "choose a CSV file first", { detail });
    }
    const form = new FormData();
    form.append("name", name);
    form.append("file", file, file.name);
    return post("/api/calibrations", form);
  }
  const body = { name, run_id: Number(byId("calib-run").value) };
  const contact = byId("calib-contact").value.trim();
  if (contact) body.contact_m = toM(Number(contact));
  return post("/api/calibrations", body);
}

async function fit(event) {
  event.preventDefault();
  const form = byId("calib-form");
  const message = byId("calib-message");
  say(message, "");
  clearRefusals(form);
  await withPending(byId("btn-fit"), message, async () => {
    let calibration;
    try {
      calibration = await request(byId("calib-name").value.trim());
    } catch (err) {
      if (!(err instanceof ApiError) || err.status !== 422) throw err;
      say(message, `Not fitted: ${showRefusals(form, err, FIELDS).join("; ")}`, "error");
      message.title = err.message;
      return;
    }
    renderResult(calibration);
    say(message, `Stored as calibration #${calibration.id}; use it as the object "calibration:${calibration.id}".`, "ok");
    publish("calibrations", null);
    await loadList();
  });
}

export async function showCalibration() {
  try {
    await Promise.all([loadList(), loadRunsForFit()]);
  } catch (err) {
    say(byId("calib-message"), err.message, "error");
  }
}

/** Choosing a file, a run or a contact point chooses that source. */
function followSource(event) {
  const source = event.target.closest(".calib-source")?.dataset.source;
  if (source) byId(`calib-src-${source}`).checked = true;
}

export function initCalibration() {
  byId("calib-form").addEventListener("submit", fit);
  byId("calib-form").addEventListener("change", followSource);
  byId("calib-contact").addEventListener("input", followSource);
}
