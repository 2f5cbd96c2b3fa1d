// Alarms as the server keeps them (GET /api/alarms): the same list, times and acknowledgements
// in every browser. An acknowledgement is stored on the server with the operator's name; the
// stream tells every page ({"type": "alarms"}), which then reads the list again.

import { ApiError, get, post } from "./api.js";
import { byId, el, formatTime, say } from "./dom.js";
import { clearRefusals, showRefusals } from "./fielderrors.js";
import { publish, subscribe } from "./state.js";
import { fmt } from "./units.js";

/** Event kinds the server raises alarms for (backend.runs.alarms.ALARM_KINDS). */
const ALARM_KINDS = new Set(["safety", "fault", "estop", "error"]);
const OPERATOR_KEY = "antrum.operator";
const POLL_MS = 5000;
const ACKED_SHOWN = 50;
let pending = null;

function where(alarm) {
  if (alarm.run_id === null || alarm.run_id === undefined) return "no run live: ";
  const at = alarm.t_s === null || alarm.t_s === undefined ? "" : ` at ${fmt(alarm.t_s, { decimals: 1 })} s`;
  return `run #${alarm.run_id}${at}: `;
}

function alarmItem(alarm) {
  const text = `${formatTime(alarm.at)} — ${alarm.kind}: ${where(alarm)}${alarm.message}`;
  return el(
    "li",
    { "data-alarm": alarm.key, "data-kind": alarm.kind },
    el("span", {}, text),
    el("button", { type: "button", onclick: () => acknowledge([alarm.key]) }, "Acknowledge"),
  );
}

function ackedItem(alarm) {
  const text = `${formatTime(alarm.at)} — ${alarm.kind}: ${where(alarm)}${alarm.message}`;
  return el(
    "li",
    { "data-alarm": alarm.key, "data-acked-by": alarm.acked_by },
    el("span", {}, text),
    el("span", { class: "acked" }, `acknowledged by ${alarm.acked_by}, ${formatTime(alarm.acked_at)}`),
  );
}

function render(listing) {
  const alarms = listing.data ?? [];
  const active = alarms.filter((a) => !a.acked_at);
  const acked = alarms.filter((a) => a.acked_at).slice(0, ACKED_SHOWN);
  byId("alarm-list").replaceChildren(...active.map(alarmItem));
  byId("alarms-acked-list").replaceChildren(...acked.map(ackedItem));
  byId("alarms-acked-count").textContent = String(acked.length);
  // the banner is there while something needs acknowledging; the acknowledged ones are listed
  // under Runs, with who acknowledged them and when
  byId("alarms").hidden = active.length === 0;
  byId("alarms").dataset.active = String(active.length);
  byId("alarms-count").textContent = `(${active.length} to acknowledge)`;
  publish("alarms", listing); // the e-stop banner goes with its alarms (estop.js)
}

/** Read the server's list again (several triggers at once are one request). */
export function refreshAlarms() {
  if (!pending) {
    pending = get("/api/alarms")
      .then(render)
      .catch(() => {}) // the next trigger or poll retries
      .finally(() => {
        pending = null;
      });
  }
  return pending;
}

async function acknowledge(keys) {
  const form = byId("alarms-form");
  const message = byId("alarms-message");
  say(message, "");
  const operator = byId("alarms-operator").value.trim();
  try {
    render(await post("/api/alarms/ack", { keys, operator }));
    window.localStorage.setItem(OPERATOR_KEY, operator);
    clearRefusals(form);
  } catch (err) {
    const fields = { operator: { id: "alarms-operator", label: "Acknowledge as" } };
    const sentences = err instanceof ApiError ? showRefusals(form, err, fields) : [err.message];
    say(message, `Not acknowledged: ${sentences.join("; ")}`, "error");
  }
}

function activeKeys() {
  return [...byId("alarm-list").querySelectorAll("li[data-alarm]")].map((li) => li.dataset.alarm);
}

function poll() {
  refreshAlarms().finally(() => window.setTimeout(poll, POLL_MS));
}

export function initAlarms() {
  byId("alarms-operator").value = window.localStorage.getItem(OPERATOR_KEY) ?? "";
  byId("alarms-form").addEventListener("submit", (event) => {
    event.preventDefault();
    const keys = activeKeys();
    if (keys.length) acknowledge(keys);
  });
  // an alarm event is stored by the server's writer just after it is streamed: read twice
  subscribe("event", (event) => {
    if (!ALARM_KINDS.has(String(event.kind))) return;
    window.setTimeout(refreshAlarms, 300);
    window.setTimeout(refreshAlarms, 1500);
  });
  subscribe("runEnded", refreshAlarms);
  subscribe("alarmsChanged", refreshAlarms);
  poll();
}
