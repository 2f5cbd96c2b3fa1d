// Tuning: admittance M, D, K and F_d as sliders with numeric fields, ω and ζ shown, applied
// to the live run; the fasting/postprandial switch. The server validates; its message is shown.

import { put } from "./api.js";
import { byId, say, withPending } from "./dom.js";
import { liveRunId, subscribe } from "./state.js";
import { findKey } from "./status.js";
import { fmt } from "./units.js";

const PAIRS = ["tune-mass", "tune-damping", "tune-stiffness", "tune-setpoint"];
let userEdited = false;

function value(id) {
  return Number(byId(`${id}-num`).value);
}

/** ω = √(K/M) (rad/s) and ζ = D/(2√(KM)); undefined outside their domain (M, K <= 0). */
export function omegaZeta(massKg, dampingNsPerM, stiffnessNPerM) {
  if (!(massKg > 0) || !(stiffnessNPerM > 0)) return { omega: Number.NaN, zeta: Number.NaN };
  return {
    omega: Math.sqrt(stiffnessNPerM / massKg),
    zeta: dampingNsPerM / (2 * Math.sqrt(stiffnessNPerM * massKg)),
  };
}

function renderDerived() {
  const { omega, zeta } = omegaZeta(value("tune-mass"), value("tune-damping"), value("tune-stiffness"));
  byId("tune-omega").textContent = Number.isNaN(omega) ? "undefined" : fmt(omega, 4);
  byId("tune-zeta").textContent = Number.isNaN(zeta) ? "undefined" : fmt(zeta, 3);
}

/** Keep each slider and its numeric field in step; the field may go beyond the slider range. */
function bindPair(id) {
  const slider = byId(id);
  const number = byId(`${id}-num`);
  slider.addEventListener("input", () => {
    number.value = slider.value;
    userEdited = true;
    renderDerived();
  });
  number.addEventListener("input", () => {
    if (number.value !== "" && Number.isFinite(Number(number.value))) slider.value = number.value;
    userEdited = true;
    renderDerived();
  });
}

function setGains(gains) {
  const values = {
    "tune-mass": gains.mass_kg,
    "tune-damping": gains.damping_n_s_per_m,
    "tune-stiffness": gains.stiffness_n_per_m,
    "tune-setpoint": gains.force_setpoint_n,
  };
  for (const [id, v] of Object.entries(values)) {
    if (v === undefined || v === null) continue;
    byId(id).value = String(v);
    byId(`${id}-num`).value = String(v);
  }
  renderDerived();
}

async function apply(event) {
  event.preventDefault();
  const message = byId("tune-message");
  say(message, "");
  const id = liveRunId();
  if (id === null) {
    say(message, "No run is live: start a run first.", "error");
    return;
  }
  await withPending(byId("btn-apply"), message, async () => {
    const body = {
      mass_kg: value("tune-mass"),
      damping_n_s_per_m: value("tune-damping"),
      stiffness_n_per_m: value("tune-stiffness"),
      force_setpoint_n: value("tune-setpoint"),
      enabled: byId("tune-enabled").checked,
    };
    await put(`/api/runs/${id}/admittance`, body);
    userEdited = false;
    say(message, `Gains sent to run #${id} (ramped in).`, "ok");
  });
}

async function switchMode(button) {
  const message = byId("tune-message");
  say(message, "");
  const id = liveRunId();
  if (id === null) {
    say(message, "No run is live: start a run first.", "error");
    return;
  }
  await withPending(button, message, async () => {
    await put(`/api/runs/${id}/mode`, { mode: button.dataset.mode });
    markMode(button.dataset.mode);
    say(message, `Run #${id} switched to ${button.dataset.mode}.`, "ok");
  });
}

function markMode(mode) {
  for (const button of document.querySelectorAll(".mode-switch button")) {
    button.setAttribute("aria-pressed", String(button.dataset.mode === mode));
  }
}

/** A new live run: show its gains and mode (unless the operator is mid-edit). */
function onLiveRun(run) {
  if (!run) return;
  markMode(run.mode);
  const gains = findKey(run.config, "admittance");
  if (gains && typeof gains === "object" && !userEdited) setGains(gains);
  const enabled = findKey(run.config, "admittance_enabled");
  if (typeof enabled === "boolean") byId("tune-enabled").checked = enabled;
}

export function initTuning() {
  for (const id of PAIRS) bindPair(id);
  byId("tuning-form").addEventListener("submit", apply);
  for (const button of document.querySelectorAll(".mode-switch button")) {
    button.setAttribute("aria-pressed", "false");
    button.addEventListener("click", () => switchMode(button));
  }
  subscribe("liveRun", onLiveRun);
  renderDerived();
}
