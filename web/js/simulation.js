// The run form's defaults and its Simulation panel, read from the service (GET /api/config/defaults
// and /api/objects) rather than written here: the objects, the custom wave's amplitude and
// frequency, and the simulated rig's seed, noise, delay, valves and friction with their limits.
// A field left at its default is not sent, so the run gets exactly the service's default.

import { get } from "./api.js";
import { byId, el } from "./dom.js";
import { publish, subscribe } from "./state.js";
import { fieldValue, fmt } from "./units.js";

/** What the mode list says of each mode the service offers. */
const MODE_LABELS = {
  fasting: "fasting",
  postprandial: "postprandial",
  custom: "custom",
  identify: "identify (excite each bellow in free space, for a rig profile)",
};

/**
 * The panel's fields: input id, path in the request's `simulation`, the page's unit and the
 * factor from SI to it (the API speaks SI; the page shows µm, mN and ms).
 */
const FIELDS = [
  { id: "sim-seed", path: ["seed"], unit: "", scale: 1, integer: true },
  { id: "sim-disp-noise", path: ["options", "disp_noise_m"], unit: "µm", scale: 1e6 },
  { id: "sim-force-noise", path: ["options", "force_noise_n"], unit: "mN", scale: 1e3 },
  { id: "sim-delay", path: ["options", "delay_steps"], unit: "periods", scale: 1, integer: true },
  { id: "sim-latency", path: ["options", "command_latency_s"], unit: "ms", scale: 1e3 },
  { id: "sim-coulomb", path: ["options", "coulomb_n"], unit: "N", scale: 1 },
  { id: "sim-stiction", path: ["options", "stiction_n"], unit: "N", scale: 1 },
  { id: "sim-perturbation", path: ["options", "perturbation"], unit: "%", scale: 100 },
];

let defaults = null;

/** Where the server's refusals of these fields are shown (web/js/fielderrors.js), by path. */
export const SIMULATION_REFUSALS = {
  ...Object.fromEntries(FIELDS.map((f) => [`simulation.${f.path.join(".")}`, { id: f.id, unit: { name: f.unit, scale: f.scale } }])),
  "simulation.options.valve": { id: "sim-valve" },
  "simulation.profile_id": { id: "sim-profile" },
  "controller.profile_id": { id: "run-controller-profile" },
};

const at = (object, path) => path.reduce((o, key) => (o == null ? undefined : o[key]), object);

/** Bounds of a field from the service's limits, in the page's unit. */
function bounds(field) {
  const limits = defaults.limits;
  const name = field.path[field.path.length - 1];
  const found = name === "seed" ? limits.seed : limits.simulation_options[name];
  if (!found) return {};
  const low = found.minimum ?? found.exclusiveMinimum;
  const high = found.maximum ?? found.exclusiveMaximum;
  return { min: low * field.scale, max: high * field.scale };
}

/** The custom mode's simulation section, the panel's starting point. */
const baseline = () => defaults.modes.custom.simulation;

function fillPanel() {
  const sim = baseline();
  for (const field of FIELDS) {
    const input = byId(field.id);
    const value = at(sim, field.path) * field.scale;
    input.value = field.integer ? String(value) : fieldValue(value, 6);
    input.dataset.default = input.value;
    const { min, max } = bounds(field);
    if (min !== undefined) input.min = String(min);
    if (max !== undefined) input.max = String(max);
    input.step = field.integer ? "1" : "any";
    const hint = document.getElementById(`${field.id}-range`); // optional
    if (hint && min !== undefined) hint.textContent = `${fmt(min)}–${fmt(max)} ${field.unit}`.trim();
  }
  const valve = byId("sim-valve");
  valve.replaceChildren(...defaults.limits.valve_models.map((m) => el("option", { value: m }, m)));
  valve.value = sim.options.valve.model;
  valve.dataset.default = valve.value;
  // The panel applies to the simulated rig only: on the real rig it says so and sends nothing.
  const simulated = defaults.service.rig === "sim";
  byId("sim-panel").dataset.rig = defaults.service.rig;
  byId("sim-serial-note").hidden = simulated;
  for (const node of byId("sim-panel").querySelectorAll("input, select")) node.disabled = !simulated;
}

function fillTrajectory() {
  const wave = defaults.modes.custom.trajectory;
  byId("traj-amplitude").placeholder = fieldValue(wave.amplitude_m * 1e3);
  byId("traj-frequency").placeholder = String(wave.frequency_hz);
  byId("run-duration").max = String(defaults.limits.duration_s.maximum);
  byId("run-rate").placeholder = String(defaults.modes.custom.rate_hz);
  byId("run-rate").max = String(defaults.limits.rate_hz.maximum);
}

/**
 * The request's `simulation` section: only the fields changed from their default (in SI), or
 * undefined when none is. Throws an Error naming the field for a value outside its limits.
 */
export function simulationBody() {
  if (!defaults || defaults.service.rig !== "sim") return undefined;
  const body = {};
  for (const field of FIELDS) {
    const input = byId(field.id);
    const text = input.value.trim();
    if (text === "" || text === input.dataset.default) continue;
    const value = Number(text);
    const label = input.closest("label")?.firstChild?.textContent?.trim() ?? field.id;
    const { min, max } = bounds(field);
    if (!Number.isFinite(value) || (field.integer && !Number.isInteger(value))) {
      throw new Error(`${label}: expected ${field.integer ? "a whole number" : "a number"}`);
    }
    if ((min !== undefined && value < min) || (max !== undefined && value > max)) {
      throw new Error(`${label}: must be between ${fmt(min)} and ${fmt(max)} ${field.unit}`.trim());
    }
    let node = body;
    for (const key of field.path.slice(0, -1)) node = node[key] ??= {};
    node[field.path[field.path.length - 1]] = value / field.scale;
  }
  const valve = byId("sim-valve");
  if (valve.value !== valve.dataset.default) {
    body.options ??= {};
    body.options.valve = { model: valve.value };
  }
  const profile = byId("sim-profile").value;
  if (profile) body.profile_id = Number(profile);
  return Object.keys(body).length ? body : undefined;
}

/** The request's `controller` section: the rig profile it takes as its model, if chosen. */
export function controllerBody() {
  const profile = byId("run-controller-profile").value;
  return profile ? { profile_id: Number(profile) } : undefined;
}

/** The profile lists of the form: the controller's model and the simulated rig's bellows. */
function fillProfiles(profiles) {
  const lists = [
    ["run-controller-profile", "the design model (model.md)"],
    ["sim-profile", "the design, perturbed by the seed"],
  ];
  for (const [id, first] of lists) {
    const select = byId(id);
    const keep = select.value;
    select.replaceChildren(el("option", { value: "" }, first),
      ...profiles.map((p) => el("option", { value: String(p.id) }, `profile #${p.id}: ${p.name}`)));
    if ([...select.options].some((o) => o.value === keep)) select.value = keep;
  }
}

function fillModes() {
  const select = byId("run-mode");
  const keep = select.value || "custom";
  select.replaceChildren(...Object.keys(defaults.modes).map((m) =>
    el("option", { value: m }, MODE_LABELS[m] ?? m)));
  select.value = keep in defaults.modes ? keep : "custom";
}

/** The object list: the presets, then the stored calibrations that have a fit. */
export async function loadObjects() {
  const select = byId("run-object");
  const response = await get("/api/objects");
  const keep = select.value || "gelatin-round";
  const options = response.data
    .filter((o) => o.usable)
    .map((o) => el("option", { value: o.name, title: o.description }, label(o)));
  select.replaceChildren(...options);
  select.value = [...select.options].some((o) => o.value === keep) ? keep : select.options[0]?.value;
  byId("object-list").replaceChildren(...response.data.map((o) => el("option", { value: o.name })));
}

function label(object) {
  if (object.kind === "calibration") {
    const r2 = object.r2 === null || object.r2 === undefined ? "" : ` (R² ${fmt(object.r2, 3)})`;
    return `${object.description}${r2}`;
  }
  return object.name === "none" ? "none (empty lumen)" : object.name;
}

export async function initSimulation() {
  subscribe("profiles", fillProfiles);
  defaults = await get("/api/config/defaults");
  publish("defaults", defaults); // the Studies form's rate and duration defaults are in it too
  fillModes();
  fillPanel();
  fillTrajectory();
  byId("sim-reset").addEventListener("click", () => fillPanel());
  fillProfiles(await get("/api/profiles"));
}
