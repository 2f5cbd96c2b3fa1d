// The Profiles view: identify a stored run as a rig profile (a job with progress per bellow),
// the stored profiles, their parameter table side by side, and delete. The run form chooses a
// profile as the controller's model or as the simulated rig (simulation.js).

import { ApiError, del, get, post } from "./api.js";
import { byId, el, formatTime, say, withPending } from "./dom.js";
import { clearRefusals, showRefusals } from "./fielderrors.js";
import { publish } from "./state.js";
import { fmt } from "./units.js";

const POLL_MS = 150;
/** How each parameter is shown: its symbol in docs/model.md and what it is, unit, factor
 * from SI. */
const PARAMETERS = {
  mass_kg: ["m, moving mass", "g", 1e3],
  damping_n_s_per_m: ["c, damping", "N·s/m", 1],
  stiffness_n_per_m: ["k₀, stiffness", "N/m", 1],
  hardening_n_per_m3: ["k₂, cubic hardening", "N/m³", 1],
  area_m2: ["A_b, effective area", "mm²", 1e6],
  pressure_lag_s: ["τ_p, pressure lag", "ms", 1e3],
  regulator_gain: ["g, regulator gain", "", 1],
  regulator_offset_pa: ["b, regulator offset", "kPa", 1e-3],
};

/** Where the server's refusals of POST /api/profiles are shown. */
const IDENTIFY_FIELDS = { run_id: { id: "identify-run", label: "Run" }, name: { id: "identify-name" } };
let profiles = [];

export async function showProfiles() {
  await Promise.all([loadProfiles(), fillRuns()]);
}

async function fillRuns() {
  const select = byId("identify-run");
  const found = await get("/api/runs?limit=200");
  const ended = found.data.filter((r) => !["pending", "running"].includes(r.status) && r.n_samples > 0);
  // identification runs first: they excite every bellow over its stroke in free space
  ended.sort((a, b) => (b.mode === "identify") - (a.mode === "identify") || b.id - a.id);
  select.replaceChildren(...ended.map((r) =>
    el("option", { value: String(r.id) }, `#${r.id} ${r.mode}${r.name ? `: ${r.name}` : ""} (${r.status})`)));
  if (!ended.length) select.append(el("option", { value: "" }, "no stored run yet: start one in mode identify"));
}

async function loadProfiles() {
  profiles = await get("/api/profiles");
  const body = byId("profiles-table").querySelector("tbody");
  body.replaceChildren(...profiles.map((p) => el("tr", { "data-profile": p.id },
    el("td", {}, el("input", { type: "checkbox", "aria-label": `select profile ${p.id}`, value: p.id, checked: true })),
    el("td", { class: "num" }, `#${p.id}`),
    el("td", {}, p.name),
    el("td", {}, p.source_run_id === null ? "–" : el("a", { href: `#/runs/${p.source_run_id}` }, `#${p.source_run_id}`)),
    el("td", { class: "num" }, `${fmt(p.rate_hz)} Hz`),
    el("td", { class: "num" }, `${fmt(p.delay_s * 1e3, 3)} ms`),
    el("td", {}, formatTime(p.created_at)),
    el("td", {}, el("button", { type: "button", class: "danger", onclick: () => remove(p.id) }, "Delete")))));
  byId("profiles-empty").hidden = profiles.length > 0;
  publish("profiles", profiles);
  await compare();
}

async function identify(event) {
  event.preventDefault();
  const message = byId("identify-message");
  const bar = byId("identify-progress");
  await withPending(byId("btn-identify"), message, async () => {
    const runId = Number(byId("identify-run").value);
    if (!runId) throw new Error("choose a stored run to identify");
    const name = byId("identify-name").value.trim();
    const form = byId("identify-form");
    clearRefusals(form);
    let job;
    try {
      job = await post("/api/profiles", { run_id: runId, name });
    } catch (err) {
      if (!(err instanceof ApiError) || err.status !== 422) throw err;
      say(message, `Not identified: ${showRefusals(form, err, IDENTIFY_FIELDS).join("; ")}`, "error");
      return;
    }
    bar.hidden = false;
    const started = performance.now();
    while (job.state !== "done" && job.state !== "failed") {
      bar.value = job.progress;
      say(message, `Identifying run #${runId}: ${job.message || job.state}…`);
      await new Promise((resolve) => window.setTimeout(resolve, POLL_MS));
      job = await get(`/api/jobs/${job.id}`);
    }
    bar.value = job.state === "done" ? 1 : 0;
    if (job.state === "failed") throw new Error(`identification failed: ${job.error}`);
    const seconds = (performance.now() - started) / 1e3;
    const notes = job.result.notes?.length ? ` Notes: ${job.result.notes.join(" ")}` : "";
    say(message, `Profile #${job.result.profile_id} identified from run #${runId} in ${fmt(seconds, 2)} s.${notes}`, "ok");
    await loadProfiles();
  });
  bar.hidden = true;
}

async function remove(id) {
  if (!window.confirm(`Delete rig profile #${id}? Runs that used it keep their copy of its models.`)) return;
  try {
    await del(`/api/profiles/${id}`);
    await loadProfiles();
  } catch (err) {
    say(byId("identify-message"), err.message, "error");
  }
}

/** A value with its 95 % interval, both rounded to the interval's second significant digit
 * ("−0.001 ± 0.031", "12300 ± 1200"; never "−0.000"); without an interval, to four. */
function withInterval(value, ci) {
  if (ci === null || ci === undefined || !Number.isFinite(ci) || ci <= 0) return fmt(value);
  const step = 10 ** (Math.floor(Math.log10(ci)) - 1);
  if (step < 1e-6 || Math.abs(value) >= 1e6) return `${fmt(value)} ± ${fmt(ci, 2)}`;
  const places = Math.max(0, -Math.round(Math.log10(step)));
  const rounded = (x) => fmt(Math.round(x / step) * step, { decimals: places });
  return `${rounded(value)} ± ${rounded(ci)}`;
}

function cell(c, scale) {
  if (!c || c.value === null || c.value === undefined) return el("td", { class: "num" }, "–");
  const ci = c.ci95 === null || c.ci95 === undefined ? null : c.ci95 * scale;
  const from = c.source === "data" ? "" : ` (${c.source})`;
  return el("td", { class: `num source-${String(c.source).split(" ")[0]}`, title: c.source },
    withInterval(c.value * scale, ci), el("small", {}, from));
}

/** The parameter table of the ticked profiles, bellow by bellow. */
async function compare() {
  const table = byId("profiles-compare");
  const ids = [...byId("profiles-table").querySelectorAll("input[type=checkbox]:checked")].map((c) => c.value);
  if (!ids.length) {
    table.replaceChildren();
    return;
  }
  const query = ids.map((id) => `ids=${id}`).join("&");
  const data = await get(`/api/profiles/compare?${query}`);
  const head = el("tr", {}, el("th", { scope: "col" }, "bellow"), el("th", { scope: "col" }, "parameter"),
    ...data.profiles.map((p) => el("th", { scope: "col", class: "num" }, `#${p.id} ${p.name}`)),
    el("th", { scope: "col", class: "num", title: "largest over smallest value across the profiles, minus 1 (– with fewer than two positive values)" }, "spread"));
  const rows = data.rows.map((r) => {
    const [label, unit, scale] = PARAMETERS[r.parameter] ?? [r.parameter, "", 1];
    return el("tr", { "data-row": `${r.bellow}-${r.parameter}` },
      el("td", {}, String(r.bellow + 1)),
      el("th", { scope: "row" }, `${label}${unit ? ` (${unit})` : ""}`),
      ...r.profiles.map((c) => cell(c, scale)),
      el("td", { class: "num" }, r.spread === null ? "–" : `${fmt(100 * r.spread, 3)} %`));
  });
  table.replaceChildren(el("thead", {}, head), el("tbody", {}, ...rows));
}

export function initProfiles() {
  byId("identify-form").addEventListener("submit", identify);
  byId("profiles-table").addEventListener("change", () => compare().catch((err) => say(byId("identify-message"), err.message, "error")));
}
