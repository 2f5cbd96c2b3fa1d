// Run control: start a run from the form, or add it to the queue (queue.js), and stop it (the
// emergency stop is estop.js).
// The run message follows the run to its end: started, running, then how it ended and why.

import { ApiError, get, post } from "./api.js";
import { byId, el, say, withPending } from "./dom.js";
import { clearRefusals, showRefusals } from "./fielderrors.js";
import { controllerBody, initSimulation, loadObjects, SIMULATION_REFUSALS, simulationBody } from "./simulation.js";
import { liveRunId, subscribe } from "./state.js";
import { durationText, toM } from "./units.js";
import { protocolKey, protocolLabel } from "./protocols.js";
import { applyStatus } from "./status.js";
import { clearNextRunGains, nextRunGains } from "./studies.js";

const OPERATOR_KEY = "antrum.operator";
const MM = { name: "mm", scale: 1e3 };
/** Where the server's refusals of a run request are shown (POST /api/runs), in which unit. */
const RUN_FIELDS = {
  name: { id: "run-name" },
  operator: { id: "run-operator" },
  notes: { id: "run-notes" },
  object: { id: "run-object" },
  mode: { id: "run-mode" },
  protocol: { id: "run-protocol" },
  duration_s: { id: "run-duration", unit: { name: "s", scale: 1 } },
  rate_hz: { id: "run-rate", unit: { name: "Hz", scale: 1 } },
  admittance: { id: "run-admittance" },
  realtime: { id: "run-realtime", label: "Real time" },
  "trajectory.amplitude_m": { id: "traj-amplitude", unit: MM },
  "trajectory.frequency_hz": { id: "traj-frequency", unit: { name: "Hz", scale: 1 } },
  "trajectory.amplitude_scale": { id: "traj-scale" },
  "trajectory.phase_rad": { id: "traj-phase" },
  "trajectory.asymmetric_bellow": { id: "traj-asym" },
  "trajectory.asymmetric_amplitude_m": { id: "traj-amplitude", unit: MM },
  ...SIMULATION_REFUSALS,
};
/** The run this page reports on: the one it started, or the live one it found. */
let followed = null;
/** The protocols the run form offers (GET /api/protocols, from protocols.js). */
let protocols = { presets: [], saved: [] };
const ENDED_OK = new Set(["completed", "stopped"]);

/** A list of five numbers from "1, 1, 0.5, 1, 1" (undefined when blank). */
function fiveNumbers(text, name) {
  if (!text.trim()) return undefined;
  const values = text.split(/[,\s]+/).filter(Boolean).map(Number);
  if (values.length !== 5 || values.some((v) => !Number.isFinite(v))) {
    throw new Error(`${name}: expected five numbers separated by commas`);
  }
  return values;
}

/** The POST /api/runs body from the form, in SI units (mm converted to m here, at the edge). */
export function runBody(form) {
  const data = new FormData(form);
  const protocol = chosenProtocol();
  const body = {
    name: String(data.get("name") ?? "").trim(),
    operator: String(data.get("operator") ?? "").trim(),
    notes: String(data.get("notes") ?? ""),
    object: String(data.get("object")),
    realtime: byId("run-realtime").checked,
  };
  if (protocol) {
    // its steps set the motion and the duration: a preset by name, a saved one by its id
    body.protocol = protocol.id === undefined ? protocol.name : protocol.id;
  } else {
    body.mode = String(data.get("mode"));
    body.duration_s = Number(data.get("duration_s"));
  }
  if (byId("run-rate").validity.badInput) throw new Error("Control rate (Hz): expected a number");
  const rate = String(data.get("rate_hz") ?? "").trim();
  if (rate) body.rate_hz = Number(rate); // blank: the service's rate
  const admittance = String(data.get("admittance"));
  if (admittance !== "default") body.admittance = { enabled: admittance === "on" };
  const studyGains = nextRunGains(); // a study's gains applied while no run was live
  if (studyGains) body.admittance = { ...(body.admittance ?? {}), ...studyGains };
  if (protocol) return withSections(body); // a protocol's steps are its waves
  const trajectory = {};
  const amplitude = String(data.get("amplitude_mm") ?? "").trim();
  if (amplitude) trajectory.amplitude_m = toM(Number(amplitude));
  const frequency = String(data.get("frequency_hz") ?? "").trim();
  if (frequency) trajectory.frequency_hz = Number(frequency);
  const scale = fiveNumbers(String(data.get("amplitude_scale") ?? ""), "amplitude scale");
  if (scale) trajectory.amplitude_scale = scale;
  const phase = fiveNumbers(String(data.get("phase_rad") ?? ""), "phase");
  if (phase) trajectory.phase_rad = phase;
  const asym = String(data.get("asymmetric_bellow") ?? "");
  if (asym !== "") trajectory.asymmetric_bellow = Number(asym);
  if (Object.keys(trajectory).length) body.trajectory = trajectory;
  return withSections(body);
}

/** The request's simulation and controller sections, where the form sets them. */
function withSections(body) {
  const simulation = simulationBody();
  if (simulation) body.simulation = simulation;
  const controller = controllerBody();
  if (controller) body.controller = controller;
  return body;
}

/** The protocol chosen in the run form (an entry of GET /api/protocols), or null: a mode. */
function chosenProtocol() {
  const value = byId("run-protocol").value;
  if (!value) return null;
  return [...protocols.presets, ...protocols.saved].find((p) => protocolKey(p) === value) ?? null;
}

/** The run form's protocol list: none (a mode), the presets, the saved versions. */
function fillProtocols(listing) {
  protocols = listing;
  const select = byId("run-protocol");
  const keep = select.value;
  const option = (p) => el("option", { value: protocolKey(p), title: p.notes || null }, protocolLabel(p));
  select.replaceChildren(
    el("option", { value: "" }, "none: a mode"),
    el("optgroup", { label: "Presets" }, ...listing.presets.map(option)),
    listing.saved.length ? el("optgroup", { label: "Saved" }, ...listing.saved.map(option)) : null,
  );
  select.value = [...select.options].some((o) => o.value === keep) ? keep : "";
  reflectProtocol();
}

/** With a protocol chosen, the fields its steps set (mode, duration, the wave) are off. */
function reflectProtocol() {
  const protocol = chosenProtocol();
  const chosen = protocol !== null;
  byId("run-mode").disabled = chosen;
  byId("run-duration").disabled = chosen;
  byId("traj-panel").hidden = chosen;
  const note = byId("run-protocol-note");
  note.hidden = !chosen;
  byId("run-form").dataset.protocol = chosen ? protocolKey(protocol) : "";
  if (!chosen) return;
  const steps = `${protocol.n_steps} step${protocol.n_steps === 1 ? "" : "s"}`;
  const waits = protocol.waits_for_operator ? ", holds that wait for the operator to continue (at most " + durationText(protocol.longest_s) + " in all)" : "";
  note.textContent = `${protocol.name}: ${steps}, ${durationText(protocol.expected_s)}${protocol.compressed ? " (compressed)" : ""}${waits}. `
    + "Its steps set the motion, the duration and each step's admittance.";
}

/**
 * The run form's request sent by `send(body)` from `button` (a start, or an add to the queue),
 * then `sent(body, answer)`: the message cleared, the operator remembered, a 422 marked on its
 * fields and said after `refused` ("Not started") with the server's words in its title.
 */
async function sendForm(button, refused, send, sent) {
  const form = byId("run-form");
  const message = byId("run-message");
  say(message, "");
  message.removeAttribute("title");
  clearRefusals(form);
  await withPending(button, message, async () => {
    const body = runBody(form);
    if (body.operator) window.localStorage.setItem(OPERATOR_KEY, body.operator);
    let answer;
    try {
      answer = await send(body);
    } catch (err) {
      if (!(err instanceof ApiError) || err.status !== 422) throw err;
      say(message, `${refused}: ${showRefusals(form, err, RUN_FIELDS).join("; ")}`, "error");
      message.title = err.message; // the server's own words
      return;
    }
    await sent(body, answer);
  });
}

async function start(event) {
  event.preventDefault();
  await sendForm(byId("btn-start"), "Not started", (body) => post("/api/runs", body), async (body, run) => {
    const message = byId("run-message");
    followed = run.id;
    if (body.admittance?.stiffness_n_per_m !== undefined) clearNextRunGains();
    say(message, `Run #${run.id} started.`, "ok");
    message.dataset.run = String(run.id);
    message.dataset.status = "started";
    await applyStatus(await get("/api/status"));
  });
}

/** The form's request added to the end of the queue (POST /api/queue/items), checked by the
 * server as a start is: a refusal is marked on its field ("items.0.request.duration_s"). */
async function addToQueue() {
  const queue = (body) => post("/api/queue/items", { items: [{ request: body, name: body.name ?? "" }] });
  await sendForm(byId("btn-queue-add"), "Not queued", queue, (_body, answer) => {
    const message = byId("run-message");
    const position = answer.items.findIndex((item) => item.uid === answer.added[0].uid) + 1;
    const state = answer.state === "running" ? "the queue is running: see the" : "the queue is stopped: start it in the";
    say(message, "", "ok");
    message.append(`Queued at position ${position} of ${answer.items.length}; ${state} `, el("a", { href: "#/queue" }, "Queue"), " view.");
    message.dataset.queued = answer.added[0].uid;
  });
}

/** How a run ended, in one line: "Run #4 completed.", "Run #4 aborted: emergency stop ...". */
export function endText(run) {
  const reason = run.reason ? `: ${run.reason}` : "";
  return `Run #${run.id ?? run.run_id} ${run.status}${reason}${reason.endsWith(".") ? "" : "."}`;
}

function reportEnd(run) {
  const id = Number(run.id ?? run.run_id);
  if (followed !== id) return;
  const message = byId("run-message");
  say(message, endText({ ...run, id }), ENDED_OK.has(run.status) ? "ok" : "error");
  message.dataset.run = String(id);
  message.dataset.status = run.status;
}

function reportLive(run) {
  if (!run) return;
  const message = byId("run-message");
  if (followed !== Number(run.id)) {
    followed = Number(run.id);
    clearRefusals(byId("run-form")); // a refusal of an earlier request no longer applies
    say(message, `Run #${run.id} is running${run.name ? ` (${run.name})` : ""}.`, "ok");
    message.dataset.run = String(run.id);
    message.dataset.status = "running";
  }
}

async function stop() {
  const message = byId("run-message");
  const id = liveRunId();
  if (id === null) {
    say(message, "No run is live.", "error");
    return;
  }
  followed = id;
  await withPending(byId("btn-stop"), message, async () => {
    // who stops it goes into the run's stop event (the run form's operator, if given)
    const run = await post(`/api/runs/${id}/stop`, { operator: byId("run-operator").value.trim() });
    // The server answers once the worker has ended the run (or after 2 s with it still live).
    const live = run.status === "running" || run.status === "pending";
    if (live) say(message, `Stop requested for run #${id}.`, "ok");
    else reportEnd(run);
  });
}

function reflectLive() {
  const live = liveRunId() !== null;
  byId("btn-stop").disabled = !live;
}

/** Mode identify fits the bellows in free space (README, "The lab's own twin"): choosing it
 * empties the lumen, and says so; the object can still be chosen again. */
function identifyInFreeSpace() {
  const object = byId("run-object");
  if (byId("run-mode").value !== "identify" || object.value === "none") return;
  if (![...object.options].some((o) => o.value === "none")) return;
  const was = object.value;
  object.value = "none";
  say(byId("run-message"), `Object set to none (was ${was}): an identification run excites the bellows in free space.`);
}

/** A stream "run" message: the worker's word on how the live run ended. */
function onRunMessage(message) {
  if (message.status) reportEnd(message);
}

/** Wire the form; resolves once its objects and defaults are read from the service. */
export function initControl() {
  byId("run-form").addEventListener("submit", start);
  byId("run-mode").addEventListener("change", identifyInFreeSpace);
  byId("run-protocol").addEventListener("change", () => {
    clearRefusals(byId("run-form"));
    reflectProtocol();
  });
  subscribe("protocols", fillProtocols);
  byId("btn-stop").addEventListener("click", stop);
  byId("btn-queue-add").addEventListener("click", addToQueue);
  byId("run-operator").value = window.localStorage.getItem(OPERATOR_KEY) ?? "";
  subscribe("status", reflectLive);
  subscribe("liveRun", reportLive);
  subscribe("runMessage", onRunMessage);
  subscribe("runEnded", reportEnd);
  subscribe("calibrations", () => loadObjects().catch(() => {}));
  reflectLive();
  const failed = (what) => (err) =>
    say(byId("run-message"), `Could not read the service's ${what}: ${err.message}`, "error");
  return Promise.all([
    initSimulation().catch(failed("defaults")),
    loadObjects().catch(failed("objects")),
  ]);
}
