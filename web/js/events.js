// How an event (stream message or GET /api/runs/{id}/events row) reads for a person.

import { fmt } from "./units.js";

const GAIN_PARTS = [
  ["mass_kg", "M", "kg"],
  ["damping_n_s_per_m", "D", "N·s/m"],
  ["stiffness_n_per_m", "K", "N/m"],
  ["force_setpoint_n", "F_d", "N"],
];

/** A short summary of an event's data: the gains of a gain change, the mode of a mode change. */
export function eventDetail(event) {
  const data = event.data;
  if (!data || typeof data !== "object") return "";
  if (event.kind === "gains") {
    const parts = GAIN_PARTS.filter(([key]) => key in data).map(([key, sym, unit]) => `${sym} ${fmt(data[key])} ${unit}`);
    if (typeof data.enabled === "boolean") parts.push(data.enabled ? "on" : "off");
    return parts.join(", ");
  }
  if (event.kind === "mode" && data.mode) {
    return `${data.mode}, admittance ${data.admittance_enabled ? "on" : "off"}`;
  }
  return "";
}
