// Tuning: admittance M, D, K and F_d as sliders with numeric fields, ω and ζ shown, applied
// to the live run; the fasting/postprandial switch. What the controls show is the live run's
// real state: its stored configuration, then every gains and mode event (the worker's word on
// what the run now does), whether the change came from this page, another one or a script.

import { ApiError, get, put } from "./api.js";
import { byId, say, withPending } from "./dom.js";
import { clearRefusals, showRefusals } from "./fielderrors.js";
import { liveRunId, subscribe } from "./state.js";
import { fieldValue, fmt } from "./units.js";

const PAIRS = {
  "tune-mass": "mass_kg",
  "tune-damping": "damping_n_s_per_m",
  "tune-stiffness": "stiffness_n_per_m",
  "tune-setpoint": "force_setpoint_n",
};
/** Where the server's refusals of a gain change are shown (PUT /api/runs/{id}/admittance). */
const FIELDS = {
  mass_kg: { id: "tune-mass-num", label: "Mass M" },
  damping_n_s_per_m: { id: "tune-damping-num", label: "Damping D" },
  stiffness_n_per_m: { id: "tune-stiffness-num", label: "Stiffness K" },
  force_setpoint_n: { id: "tune-setpoint-num", label: "Set-point F_d" },
  enabled: { id: "tune-enabled", label: "Admittance" },
};
/** The live run's state as the server reported it: {runId, enabled, mode, gains}. */
let live = null;

/** A field's value: what was typed, or, unless edited since, the exact value the server sent
 * (shown rounded, like every other field's). */
function value(id) {
  const number = byId(`${id}-num`);
  if (number.dataset.exact !== undefined && number.value === number.dataset.shown) return Number(number.dataset.exact);
  return Number(number.value);
}

/** Show gains (SI, e.g. a study candidate's K of 493.2424…) in the fields, rounded to four
 * significant figures for display; the exact values are what Apply sends. */
export function showGains(gains) {
  for (const [id, key] of Object.entries(PAIRS)) {
    const v = gains[key];
    if (v === undefined || v === null) continue;
    const number = byId(`${id}-num`);
    const shown = fieldValue(v, 4);
    byId(id).value = String(v);
    number.value = shown;
    number.dataset.shown = shown;
    number.dataset.exact = String(v);
  }
  renderDerived();
}

/** ω = √(K/M) (rad/s) and ζ = D/(2√(KM)); undefined outside their domain (M, K <= 0). */
export function omegaZeta(massKg, dampingNsPerM, stiffnessNPerM) {
  if (!(massKg > 0) || !(stiffnessNPerM > 0)) return { omega: Number.NaN, zeta: Number.NaN };
  return {
    omega: Math.sqrt(stiffnessNPerM / massKg),
    zeta: dampingNsPerM / (2 * Math.sqrt(stiffnessNPerM * massKg)),
  };
}

/** What ω and ζ need when they are not defined: "needs M > 0", "needs M > 0 and K > 0". */
function needs(massKg, stiffnessNPerM) {
  const missing = [!(massKg > 0) && "M > 0", !(stiffnessNPerM > 0) && "K > 0"].filter(Boolean);
  return `needs ${missing.join(" and ")}`;
}

function renderDerived() {
  const [m, d, k] = [value("tune-mass"), value("tune-damping"), value("tune-stiffness")];
  const { omega, zeta } = omegaZeta(m, d, k);
  // outside their domain they are no number: say what they need instead of "undefined" (the
  // unit goes with the number only)
  byId("tune-omega").textContent = Number.isNaN(omega) ? needs(m, k) : `${fmt(omega, 4)} rad/s`;
  byId("tune-zeta").textContent = Number.isNaN(zeta) ? needs(m, k) : fmt(zeta, 3);
}

function markEdited() {
  byId("tuning-form").dataset.edited = "true";
  renderDerived();
}

/** Keep each slider and its numeric field in step; the field may go beyond the slider range. */
function bindPair(id) {
  const slider = byId(id);
  const number = byId(`${id}-num`);
  slider.addEventListener("input", () => {
    number.value = slider.value;
    markEdited();
  });
  number.addEventListener("input", () => {
    if (number.value !== "" && Number.isFinite(Number(number.value))) slider.value = number.value;
    markEdited();
  });
}

/** The controls show `live` (after every change of the live run, and for a new one). */
function showLive() {
  const form = byId("tuning-form");
  const text = byId("tune-live");
  if (!live) {
    text.textContent = "No run is live.";
    form.dataset.live = "";
    for (const button of document.querySelectorAll(".mode-switch button")) {
      button.setAttribute("aria-pressed", "false");
      button.disabled = false;
      button.title = "";
    }
    return;
  }
  showGains(live.gains);
  byId("tune-enabled").checked = live.enabled;
  // a protocol run's steps switch the wave (the server refuses a mode switch with 409)
  const protocol = live.mode === "protocol";
  for (const button of document.querySelectorAll(".mode-switch button")) {
    button.setAttribute("aria-pressed", String(button.dataset.mode === live.mode));
    button.disabled = protocol;
    button.title = protocol ? "this run plays a protocol: its steps switch the wave" : "";
  }
  const g = live.gains;
  text.textContent = `Run #${live.runId} now: admittance ${live.enabled ? "on" : "off"} · ${live.mode} mode · `
    + `M ${fmt(g.mass_kg)} kg, D ${fmt(g.damping_n_s_per_m)} N·s/m, K ${fmt(g.stiffness_n_per_m)} N/m, F_d ${fmt(g.force_setpoint_n)} N`;
  form.dataset.live = String(live.runId);
  form.dataset.edited = "false";
  form.dataset.enabled = String(live.enabled);
  form.dataset.mode = live.mode;
  renderDerived();
}

/** Apply a gains or mode event (its data is the resulting state) to `live`. */
export function applyEvent(state, event) {
  const data = event.data ?? {};
  if (event.kind === "gains") {
    const gains = { ...state.gains };
    for (const key of Object.values(PAIRS)) if (typeof data[key] === "number") gains[key] = data[key];
    return { ...state, gains, enabled: typeof data.enabled === "boolean" ? data.enabled : state.enabled };
  }
  if (event.kind === "mode") {
    const enabled = typeof data.admittance_enabled === "boolean" ? data.admittance_enabled : state.enabled;
    return { ...state, mode: data.mode ?? state.mode, enabled };
  }
  return state;
}

/** A new live run: its stored configuration, then the changes it has had so far. */
async function onLiveRun(run) {
  if (Number(run?.id ?? -1) !== (live?.runId ?? -1)) {
    // "Sent to run #3", a refusal, "No run is live": about a run that is no longer the live one
    say(byId("tune-message"), "");
    clearRefusals(byId("tuning-form"));
  }
  if (!run || !run.config) {
    live = null;
    showLive();
    return;
  }
  const admittance = run.config.admittance ?? {};
  let next = { runId: Number(run.id), enabled: admittance.enabled !== false, mode: run.config.mode, gains: { ...admittance.gains } };
  live = next;
  showLive();
  try {
    const events = await get(`/api/runs/${run.id}/events`);
    if (!live || live.runId !== next.runId) return;
    for (const event of events) next = applyEvent(next, event);
    live = changedSince(next);
    showLive();
  } catch {
    // the stream's events still follow the run from now on
  }
}

let streamed = [];
/** Events of the live run that came on the stream while its stored events were being read. */
function changedSince(state) {
  let result = state;
  for (const event of streamed) if (Number(event.run_id) === state.runId) result = applyEvent(result, event);
  streamed = [];
  return result;
}

function onEvent(event) {
  if (event.kind !== "gains" && event.kind !== "mode") return;
  if (!live || Number(event.run_id) !== live.runId) {
    streamed = [...streamed.slice(-50), event]; // a run the page has not read yet
    return;
  }
  live = applyEvent(live, event);
  showLive();
}

async function apply(event) {
  event.preventDefault();
  const form = byId("tuning-form");
  const message = byId("tune-message");
  say(message, "");
  clearRefusals(form);
  const id = liveRunId();
  if (id === null) {
    say(message, "No run is live: start a run first.", "error");
    return;
  }
  await withPending(byId("btn-apply"), null, async () => {
    const body = { enabled: byId("tune-enabled").checked };
    for (const [pair, key] of Object.entries(PAIRS)) body[key] = value(pair);
    try {
      await put(`/api/runs/${id}/admittance`, body);
      say(message, `Sent to run #${id} (ramped in); the state above is the run's confirmation.`, "ok");
    } catch (err) {
      refused(form, message, err, "Not applied");
    }
  });
}

function refused(form, message, err, what) {
  const sentences = err instanceof ApiError && err.status === 422 ? showRefusals(form, err, FIELDS) : [err.message];
  say(message, `${what}: ${sentences.join("; ")}`, "error");
  message.title = err.message;
}

async function switchMode(button) {
  const form = byId("tuning-form");
  const message = byId("tune-message");
  say(message, "");
  clearRefusals(form);
  const id = liveRunId();
  if (id === null) {
    say(message, "No run is live: start a run first.", "error");
    return;
  }
  await withPending(button, null, async () => {
    try {
      await put(`/api/runs/${id}/mode`, { mode: button.dataset.mode });
      say(message, `Switch to ${button.dataset.mode} sent to run #${id}; the state above is the run's confirmation.`, "ok");
    } catch (err) {
      refused(form, message, err, "Not switched");
    }
  });
}

export function initTuning() {
  for (const id of Object.keys(PAIRS)) bindPair(id);
  byId("tune-enabled").addEventListener("change", markEdited);
  byId("tuning-form").addEventListener("submit", apply);
  for (const button of document.querySelectorAll(".mode-switch button")) {
    button.setAttribute("aria-pressed", "false");
    button.addEventListener("click", () => switchMode(button));
  }
  subscribe("liveRun", onLiveRun);
  subscribe("event", onEvent);
  showLive();
  renderDerived();
}
