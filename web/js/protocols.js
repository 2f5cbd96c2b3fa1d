// The Protocols view: the presets and saved protocols; one opened in the editor, its steps a
// table in the page's units (min, mm, per minute); the reference it plays over its whole length
// (GET or POST /api/protocols/preview), admittance-on spans shaded and the steps marked; saved
// under a name (POST /api/protocols, a name that exists gets its next version). The run form
// picks a protocol from the same list (control.js, through the "protocols" topic).

import { ApiError, del, get, post, query } from "./api.js";
import { timeSteps } from "./axes.js";
import { byId, el, formatTime, say, withPending } from "./dom.js";
import { clearRefusals, showRefusals } from "./fielderrors.js";
import { BELLOW_COLORS, BELLOW_WIDTHS, fillOf, lineChart } from "./plots.js";
import { publish } from "./state.js";
import { durationText, fieldValue, fmt, timeUnit } from "./units.js";

/** Bins asked of the preview: about one per pixel column of the plot. */
const PREVIEW_POINTS = 1200;
const STEP_KINDS = ["wave", "irregular", "hold"];
const MIN = { name: "min", scale: 1 / 60 };
const MM = { name: "mm", scale: 1e3 };
/** A wave's frequency (Hz) shown as contractions a minute; an irregular step's rate is one. */
const PER_MIN_OF_HZ = { name: "/min", scale: 60 };
const PER_MIN = { name: "/min", scale: 1 };
const SECONDS = { name: "s", scale: 1 };
const NUMBER = String.raw`[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?`;

/** The table's columns that edit a number, per kind: column -> the step's field (SI). */
const NUMBER_FIELDS = {
  wave: { duration: "duration_s", stroke: "amplitude_m", frequency: "frequency_hz" },
  irregular: { duration: "duration_s", "stroke-min": "amplitude_min_m", "stroke-max": "amplitude_max_m", frequency: "rate_per_min" },
  hold: { duration: "duration_s" },
};
/** Each field's unit on the page (the server's refusals are put in it too). */
const UNITS = {
  duration_s: MIN, timeout_s: MIN, expected_s: MIN,
  amplitude_m: MM, end_amplitude_m: MM, amplitude_min_m: MM, amplitude_max_m: MM,
  frequency_hz: PER_MIN_OF_HZ, end_frequency_hz: PER_MIN_OF_HZ, rate_per_min: PER_MIN,
  contraction_s: SECONDS,
};
/** The column a field of the server's is shown in (its refusals are marked there). */
const COLUMN_OF = {
  name: "name", note: "note", kind: "kind",
  duration_s: "duration", timeout_s: "duration", expected_s: "duration",
  amplitude_m: "stroke", end_amplitude_m: "stroke", amplitude_scale: "stroke", asymmetric_bellow: "stroke",
  amplitude_min_m: "stroke-min", amplitude_max_m: "stroke-max",
  frequency_hz: "frequency", end_frequency_hz: "frequency", rate_per_min: "frequency", contraction_s: "frequency",
  admittance: "admittance", gains: "admittance", until_continue: "until", vent: "vent",
};
/** The server's snake_case field names, which a sentence of its may name. */
const SNAKE_FIELDS = Object.keys(COLUMN_OF).filter((f) => f.includes("_"));
const COLUMN_LABELS = {
  kind: "kind", name: "name", duration: "duration (min)", stroke: "stroke (mm)", "stroke-min": "smallest stroke (mm)",
  "stroke-max": "largest stroke (mm)", frequency: "frequency (/min)", admittance: "admittance", until: "until continue",
  vent: "vent", note: "note",
};

let listing = { presets: [], saved: [] };
let draft = newDraft(); // the protocol in the editor, as the API has it (SI)
let source = null; // {kind: "preset", name} | {kind: "saved", id, version} | null: new
let edited = false;
let chart = null;
let previewSaid = null; // what the note under the drawn preview says (null: none drawn)
let previewStale = false; // the steps were edited after the preview was drawn

function newDraft() {
  return { name: "", notes: "", compressed: false, steps: [newStep(0)] };
}

/** A step the editor adds: a wave of a minute; what it leaves blank the server's defaults set. */
function newStep(index, kind = "wave", from = {}) {
  const step = { kind, name: from.name ?? `step ${index + 1}`, note: from.note ?? "", admittance: from.admittance ?? null };
  if (kind !== "hold" || !from.until_continue) step.duration_s = from.duration_s ?? 60;
  return step;
}

/** How a protocol of the list reads in a menu: "mmc-demo · 20 min · compressed". */
export function protocolLabel(protocol) {
  const version = protocol.id === undefined ? "" : ` v${protocol.version}`;
  const waits = protocol.waits_for_operator ? " · waits for the operator" : "";
  return `${protocol.name}${version} · ${durationText(protocol.expected_s)}${protocol.compressed ? " · compressed" : ""}${waits}`;
}

/** What the run form and the preview call a protocol of the list: a preset's name, a saved id. */
export function protocolKey(protocol) {
  return protocol.id === undefined ? protocol.name : String(protocol.id);
}

let loading = null; // the GET under way: callers at the same moment share it

/** GET /api/protocols, the list shown, and told to the run form ("protocols"). */
export function loadProtocols() {
  loading ??= get("/api/protocols")
    .then((answer) => {
      listing = answer;
      publish("protocols", listing);
      renderList();
      return listing;
    })
    .finally(() => {
      loading = null;
    });
  return loading;
}

function badge(text, title) {
  return el("span", { class: "badge", title }, text);
}

function listRow(protocol) {
  const key = protocolKey(protocol);
  const saved = protocol.id !== undefined;
  const current = source && (saved ? source.id === protocol.id : source.name === protocol.name);
  const length = protocol.longest_s > protocol.expected_s + 0.5
    ? `up to ${durationText(protocol.longest_s)}, every hold at its timeout`
    : "";
  return el(
    "tr",
    { "data-protocol": key, class: current ? "current" : null, "aria-current": current ? "true" : null },
    el("td", {}, protocol.name,
      protocol.compressed ? [" ", badge("compressed", "its durations are shortened from the physiology (a demonstration)")] : null,
      protocol.waits_for_operator ? [" ", badge("operator", "a hold waits for the operator to continue")] : null),
    el("td", { title: saved ? `saved ${formatTime(protocol.created_at)}` : "from the physiology (controller.motion.protocol_presets)" },
      saved ? `saved #${protocol.id} v${protocol.version}` : "preset"),
    el("td", { class: "num" }, String(protocol.n_steps)),
    el("td", { class: "num", title: length }, durationText(protocol.expected_s)),
    el("td", { class: "row-actions" },
      el("button", { type: "button", "data-open": key, onclick: () => openProtocol(protocol) }, "Open"),
      saved ? el("button", { type: "button", class: "danger", "aria-label": `delete ${protocol.name} v${protocol.version}`, onclick: () => remove(protocol) }, "Delete") : null),
  );
}

function renderList() {
  const rows = [...listing.presets, ...listing.saved].map(listRow);
  byId("protocols-table").querySelector("tbody").replaceChildren(...rows);
}

/** Open a protocol of the list in the editor, and preview it. */
async function openProtocol(protocol) {
  if (edited && !window.confirm("Discard the edits in the editor?")) return;
  const saved = protocol.id !== undefined;
  source = saved ? { kind: "saved", id: protocol.id, version: protocol.version } : { kind: "preset", name: protocol.name };
  setDraft({ name: protocol.name, notes: protocol.notes, compressed: protocol.compressed, steps: protocol.steps, suspension: protocol.suspension });
  renderList();
  say(byId("protocol-message"), "");
  await previewSource();
}

function setDraft(protocol) {
  // its suspension policy (set through the API) is kept as it is: a save keeps it
  draft = structuredClone({ name: protocol.name, notes: protocol.notes ?? "", compressed: Boolean(protocol.compressed), steps: protocol.steps, suspension: protocol.suspension ?? null });
  edited = false;
  clearRefusals(byId("protocol-form"));
  byId("proto-name").value = draft.name;
  byId("proto-notes").value = draft.notes;
  byId("proto-compressed").checked = draft.compressed;
  renderSteps();
  renderSource();
}

function renderSource() {
  const text = !source ? "a new protocol"
    : source.kind === "preset" ? `from the preset ${source.name}`
      : `saved #${source.id}, version ${source.version}`;
  // a policy of its own (set through the API: fields of a run's suspension, as stored)
  const policy = draft.suspension && Object.keys(draft.suspension).length
    ? `; its suspension policy: ${Object.entries(draft.suspension).map(([k, v]) => `${k} ${v}`).join(", ")}`
    : "";
  byId("protocol-source").textContent = `(${text}${edited ? ", edited" : ""}${policy})`;
  byId("protocol-form").dataset.edited = String(edited);
}

function markEdited() {
  if (!edited) {
    edited = true;
    renderSource();
  }
  if (previewSaid !== null && !previewStale) {
    previewStale = true;
    renderPreviewNote();
  }
}

function renderPreviewNote() {
  const note = byId("protocol-preview-note");
  const stale = previewStale ? "Edited since this preview: Preview draws the editor's steps. " : "";
  note.textContent = `${stale}${previewSaid ?? ""}`;
  note.dataset.stale = String(previewStale);
}

// ---- the step table -------------------------------------------------------------------------

const inputId = (i, column) => `proto-step-${i}-${column}`;

/** A number input of the table: the step's SI field shown in its unit; blank leaves it out. */
function numberInput(step, i, column, field, extra = {}) {
  const unit = UNITS[field];
  const value = step[field];
  return el("input", {
    id: inputId(i, column),
    type: "number",
    step: "any",
    class: "num-input",
    "aria-label": `step ${i + 1} ${COLUMN_LABELS[column]}`,
    value: value === null || value === undefined ? "" : fieldValue(value * unit.scale),
    oninput: (event) => {
      const text = event.target.value.trim();
      if (text === "" && !event.target.validity.badInput) delete step[field];
      else step[field] = Number(text) / unit.scale; // text that is not a number: NaN, sent as null
      markEdited();
    },
    ...extra,
  });
}

function textInput(step, i, column, field, extra = {}) {
  return el("input", {
    id: inputId(i, column),
    value: step[field] ?? "",
    "aria-label": `step ${i + 1} ${COLUMN_LABELS[column]}`,
    oninput: (event) => {
      step[field] = event.target.value;
      markEdited();
    },
    ...extra,
  });
}

function check(step, i, column, field, text) {
  return el("label", { class: "check" },
    el("input", {
      type: "checkbox",
      id: inputId(i, column),
      checked: Boolean(step[field]),
      onchange: (event) => {
        step[field] = event.target.checked;
        if (field === "until_continue") {
          // one way out: until the operator continues, or after a time (the expected one)
          if (step.until_continue) delete step.duration_s;
          else step.duration_s = step.expected_s ?? 300;
          renderSteps();
        }
        markEdited();
      },
    }),
    el("span", {}, text));
}

/** "→ 14.6" after a ramped wave's stroke or frequency: where the ramp ends (kept as it is). */
function rampNote(step, field, unit) {
  const end = step[field];
  return end === null || end === undefined ? null : el("small", { class: "muted", title: "ramped linearly across the step to this" }, ` → ${fmt(end * unit.scale, 3)}`);
}

/** A number the step may leave out: blank, the server's default is taken (shown once saved). */
const BLANK = { placeholder: "default", title: "blank: the server's default" };

function strokeCell(step, i) {
  if (step.kind === "wave") return el("td", {}, numberInput(step, i, "stroke", "amplitude_m", BLANK), rampNote(step, "end_amplitude_m", MM));
  if (step.kind === "irregular") {
    return el("td", { class: "pair" },
      numberInput(step, i, "stroke-min", "amplitude_min_m", { ...BLANK, placeholder: "min" }), "–",
      numberInput(step, i, "stroke-max", "amplitude_max_m", { ...BLANK, placeholder: "max" }));
  }
  return el("td", { class: "muted" }, step.vent ? "vented" : "at rest");
}

function frequencyCell(step, i) {
  if (step.kind === "wave") return el("td", {}, numberInput(step, i, "frequency", "frequency_hz", BLANK), rampNote(step, "end_frequency_hz", PER_MIN_OF_HZ));
  if (step.kind === "irregular") return el("td", {}, numberInput(step, i, "frequency", "rate_per_min", { ...BLANK, title: "contractions a minute on average (blank: the server's default)" }));
  return el("td", { class: "muted" }, "–");
}

function durationCell(step, i) {
  const waits = step.kind === "hold" && step.until_continue;
  const expected = waits ? `the operator continues it; the preview draws it at ${durationText(step.expected_s ?? 300)}` : null;
  return el("td", {}, numberInput(step, i, "duration", "duration_s", { disabled: waits, placeholder: waits ? "operator" : null, title: expected }));
}

function admittanceCell(step, i) {
  const value = step.admittance === true ? "on" : step.admittance === false ? "off" : "";
  const select = el("select", {
    id: inputId(i, "admittance"),
    "aria-label": `step ${i + 1} admittance`,
    title: step.gains ? "the step sets its own gains too (kept as they are)" : null,
    onchange: (event) => {
      const v = event.target.value;
      step.admittance = v === "on" ? true : v === "off" ? false : null;
      markEdited();
    },
  }, ...[["", "keep"], ["on", "on"], ["off", "off"]].map(([v, text]) => el("option", { value: v, selected: v === value }, text)));
  return el("td", {}, select, step.gains ? el("small", { class: "muted" }, " gains") : null);
}

function holdCell(step, i) {
  if (step.kind !== "hold") return el("td", { class: "muted" }, "–");
  return el("td", { class: "hold-cell" }, check(step, i, "until", "until_continue", "until continue"), check(step, i, "vent", "vent", "vent"));
}

function moveButton(i, by, text, label, disabled) {
  return el("button", { type: "button", class: "icon", "aria-label": label, title: label, disabled, onclick: () => moveStep(i, by) }, text);
}

function stepRow(step, i, count) {
  const kind = el("select", {
    id: inputId(i, "kind"),
    "aria-label": `step ${i + 1} kind`,
    onchange: (event) => {
      draft.steps[i] = newStep(i, event.target.value, step);
      markEdited();
      renderSteps();
    },
  }, ...STEP_KINDS.map((k) => el("option", { value: k, selected: k === step.kind }, k)));
  return el("tr", { "data-step": i, "data-kind": step.kind },
    el("td", { class: "num" }, String(i + 1)),
    el("td", {}, kind),
    el("td", {}, textInput(step, i, "name", "name", { class: "name-input" })),
    durationCell(step, i),
    strokeCell(step, i),
    frequencyCell(step, i),
    admittanceCell(step, i),
    holdCell(step, i),
    el("td", {}, textInput(step, i, "note", "note", { class: "note-input", placeholder: step.kind === "hold" && step.until_continue ? "what the operator does" : "" })),
    el("td", { class: "row-actions" },
      moveButton(i, -1, "↑", `move step ${i + 1} up`, i === 0),
      moveButton(i, 1, "↓", `move step ${i + 1} down`, i === count - 1),
      el("button", { type: "button", class: "icon danger", "aria-label": `remove step ${i + 1}`, title: "remove", disabled: count === 1, onclick: () => removeStep(i) }, "✕")),
  );
}

function renderSteps() {
  const rows = draft.steps.map((step, i) => stepRow(step, i, draft.steps.length));
  byId("protocol-steps").querySelector("tbody").replaceChildren(...rows);
}

function moveStep(i, by) {
  const j = i + by;
  if (j < 0 || j >= draft.steps.length) return;
  [draft.steps[i], draft.steps[j]] = [draft.steps[j], draft.steps[i]];
  markEdited();
  renderSteps();
}

function removeStep(i) {
  if (draft.steps.length === 1) return;
  draft.steps.splice(i, 1);
  markEdited();
  renderSteps();
}

function addStep() {
  draft.steps.push(newStep(draft.steps.length));
  markEdited();
  renderSteps();
  byId(inputId(draft.steps.length - 1, "name")).focus();
}

/** The request body of the editor's protocol (POST /api/protocols and its preview). */
function draftBody() {
  return {
    name: byId("proto-name").value.trim(),
    notes: byId("proto-notes").value,
    compressed: byId("proto-compressed").checked,
    steps: draft.steps,
    suspension: draft.suspension ?? null,
  };
}

// ---- the server's refusals, on the cells they name --------------------------------------------

/** Where a refusal of the editor's protocol goes: its step's cell for the field it names (in
 * its path, or as the first word of its sentence: "amplitude_m must be in ..."), the name,
 * notes or the table. */
function locate(path, text) {
  if (path[0] === "name") return { id: "proto-name", label: "Name" };
  if (path[0] === "notes") return { id: "proto-notes", label: "Notes" };
  if (path[0] === "compressed") return { id: "proto-compressed", label: "Compressed" };
  if (path[0] !== "steps") return null;
  if (!/^\d+$/.test(path[1] ?? "")) return { id: "protocol-steps", label: "Steps" };
  const i = Number(path[1]);
  const rest = path.slice(2).filter((p) => !STEP_KINDS.includes(p) && !/^\d+$/.test(p));
  let field = rest[0];
  let words = text;
  const lead = /^([a-z_]+) (.*)$/s.exec(text);
  if (!field && lead && lead[1] in COLUMN_OF) {
    field = lead[1];
    words = lead[2];
  }
  if (!field) {
    const at = (f) => text.search(new RegExp(`\\b${f}\\b`));
    field = SNAKE_FIELDS.filter((f) => at(f) >= 0).sort((a, b) => at(a) - at(b))[0];
  }
  const strokes = strokeRange(words);
  if (strokes) ({ field, words } = strokes);
  const column = COLUMN_OF[field] ?? "name";
  const shown = document.getElementById(inputId(i, column)) && !document.getElementById(inputId(i, column)).disabled;
  const at = shown ? column : "name";
  for (const name of SNAKE_FIELDS) {
    words = words.replace(new RegExp(`\\b${name}\\b`, "g"), COLUMN_LABELS[COLUMN_OF[name]]); // the page's words
  }
  return { id: inputId(i, at), unit: UNITS[field], label: `Step ${i + 1} ${COLUMN_LABELS[column]}`, text: words };
}

/** An irregular step's strokes refused together ("need 0 < amplitude_min_m <= amplitude_max_m
 * <= 0.0312 m, got 0.00624, 0.04"): in mm, on the stroke that breaks the rule. */
function strokeRange(text) {
  const m = new RegExp(String.raw`^need 0 < amplitude_min_m <= amplitude_max_m <= (${NUMBER}) m, got (${NUMBER}), (${NUMBER})$`).exec(text);
  if (!m) return null;
  const [most, low, high] = m.slice(1).map(Number);
  const field = low <= 0 || (low > high && high <= most) ? "amplitude_min_m" : "amplitude_max_m";
  const mm = (v) => fmt(v * MM.scale, 4);
  return {
    field,
    words: `the smallest stroke must be above 0 mm and at most the largest, the largest at most ${mm(most)} mm (you gave ${mm(low)} and ${mm(high)} mm)`,
  };
}

/** A failed step also fails the steps' length (pydantic counts the valid ones): that one says
 * nothing more, and is left out beside the step's own. */
function withoutEcho(err) {
  const detail = err.body?.detail;
  if (!Array.isArray(detail)) return err;
  const own = detail.filter((d) => !(d.type === "too_short" && d.loc?.at(-1) === "steps"));
  return own.length ? { ...err, body: { ...err.body, detail: own } } : err;
}

/** Show a refusal of the editor's protocol on its cells; true when it was one (a 422). */
function refused(err, what) {
  if (!(err instanceof ApiError) || err.status !== 422) return false;
  const message = byId("protocol-message");
  say(message, `${what}: ${showRefusals(byId("protocol-form"), withoutEcho(err), locate).join("; ")}`, "error");
  message.title = err.message;
  return true;
}

// ---- the preview ----------------------------------------------------------------------------

/** Shading behind the traces: the admittance on (green), a hold that waits for the operator
 * (amber, over the green). */
const ADMITTANCE_FILL = "rgba(44, 160, 44, 0.13)";
const WAITS_FILL = "rgba(217, 154, 0, 0.28)";

function shadingPlugin(shading) {
  const draw = (u) => {
    const { ctx } = u;
    const { top, height } = u.bbox;
    ctx.save();
    for (const [fill, spans] of [[ADMITTANCE_FILL, shading.admittance], [WAITS_FILL, shading.waits]]) {
      ctx.fillStyle = fill;
      for (const [x0, x1] of spans) {
        const a = u.valToPos(x0, "x", true);
        const b = u.valToPos(x1, "x", true);
        if (b > a) ctx.fillRect(a, top, b - a, height);
      }
    }
    ctx.restore();
  };
  return { hooks: { drawClear: [draw] } };
}

/** [x0, x1] runs of the bins where the admittance is on (x of each bin's start). */
export function onSpans(x, on, end) {
  const spans = [];
  let from = null;
  for (let i = 0; i < x.length; i += 1) {
    if (on[i] && from === null) from = x[i];
    if (!on[i] && from !== null) {
      spans.push([from, x[i]]);
      from = null;
    }
  }
  if (from !== null) spans.push([from, end]);
  return spans;
}

function drawPreview(answer) {
  const total = answer.steps.at(-1)?.end_s ?? answer.t_s.at(-1) ?? 0;
  const { unit, perS } = timeUnit(total);
  const x = answer.t_s.map((t) => t * perS);
  const end = total * perS;
  const shading = {
    admittance: onSpans(x, answer.admittance, end),
    waits: answer.steps.filter((s) => s.waits).map((s) => [s.start_s * perS, s.end_s * perS]),
  };
  if (chart) chart.destroy();
  // thin lines for each bin's max and min, the band between filled: a long protocol's waves
  // read as their envelope; bellow 1 widest, so five on one reference all show
  const series = BELLOW_COLORS.flatMap((color, b) => [
    { label: `bellow ${b + 1}`, color, width: 0.6 + BELLOW_WIDTHS[b] / 4 },
    { label: `bellow ${b + 1} min`, color, width: 0.6 + BELLOW_WIDTHS[b] / 4 },
  ]);
  const bands = BELLOW_COLORS.map((color, b) => ({ series: [1 + 2 * b, 2 + 2 * b], fill: fillOf(color, 0.18) }));
  chart = lineChart(byId("protocol-plot"), {
    title: "Reference of every bellow, min–max",
    xLabel: `t (${unit})`,
    yLabel: "mm",
    height: 300,
    series,
    bands,
    xIncrs: timeSteps(unit),
    plugins: [shadingPlugin(shading)],
    emptyX: [0, end || 1],
  });
  chart.root.dataset.chart = "protocol-preview";
  chart.root.dataset.unit = unit;
  const waits = shading.waits.length > 0;
  chart.setNote(`green: admittance on${waits ? " · amber: waits for the operator" : ""}`);
  const columns = [x];
  for (let b = 0; b < 5; b += 1) {
    columns.push(answer.ref_max_mm.map((row) => row[b]), answer.ref_min_mm.map((row) => row[b]));
  }
  // the last bin drawn to the protocol's end
  columns[0] = [...x, end];
  for (let c = 1; c < columns.length; c += 1) columns[c] = [...columns[c], columns[c].at(-1)];
  chart.setData(columns);
  chart.setMarks(answer.steps.map((s) => ({
    t_s: s.start_s * perS,
    kind: "step",
    label: `${s.index + 1}. ${s.name}`,
  })));
  chart.root.dataset.admittanceSpans = String(shading.admittance.length);
  renderSpans(answer, unit, perS);
  const said = [
    answer.compressed ? "Compressed: the durations are shortened from the physiology (a demonstration)." : "",
    waits ? "A hold that waits for the operator is drawn at its expected length; a run waits for the Continue." : "",
  ].filter(Boolean).join(" ");
  previewSaid = said;
  previewStale = false;
  renderPreviewNote();
  byId("protocol-preview-name").textContent = `(${answer.name}${answer.compressed ? ", compressed" : ""})`;
  const steps = answer.steps.length;
  byId("protocol-summary").textContent = `${steps} step${steps === 1 ? "" : "s"} · ${durationText(total)}${waits ? " with the holds at their expected length" : ""}`;
}

/** The steps of the preview with their times, under the plot (the plot's labels may not all
 * fit). */
function renderSpans(answer, unit, perS) {
  // hours as a clock (1:21, not 1.35 h), minutes and seconds as numbers
  const hMin = (s) => {
    const minutes = Math.round(s / 60);
    return `${Math.floor(minutes / 60)}:${String(minutes % 60).padStart(2, "0")}`;
  };
  const at = unit === "h" ? hMin : (s) => fmt(s * perS, 3);
  const shown = unit === "h" ? "h:min" : unit;
  byId("protocol-spans").replaceChildren(...answer.steps.map((s) => el("li", { "data-step": s.index, title: s.note || null },
    el("strong", {}, s.name), ` ${s.kind} · ${at(s.start_s)}–${at(s.end_s)} ${shown}`,
    s.admittance ? " · admittance on" : "",
    s.waits ? " · waits for the operator" : "",
    s.vent ? " · vented" : "")));
}

async function previewSource() {
  const message = byId("protocol-message");
  try {
    const key = source.kind === "preset" ? source.name : String(source.id);
    drawPreview(await get(`/api/protocols/preview${query({ protocol: key, points: PREVIEW_POINTS })}`));
  } catch (err) {
    say(message, err.message, "error");
  }
}

async function previewDraft() {
  const message = byId("protocol-message");
  say(message, "");
  message.removeAttribute("title");
  clearRefusals(byId("protocol-form"));
  await withPending(byId("btn-protocol-preview"), message, async () => {
    try {
      drawPreview(await post(`/api/protocols/preview${query({ points: PREVIEW_POINTS })}`, draftBody()));
    } catch (err) {
      if (!refused(err, "Not previewed")) throw err;
    }
  });
}

async function save(event) {
  event.preventDefault();
  const message = byId("protocol-message");
  say(message, "");
  message.removeAttribute("title");
  clearRefusals(byId("protocol-form"));
  await withPending(byId("btn-protocol-save"), message, async () => {
    let row;
    try {
      row = await post("/api/protocols", draftBody());
    } catch (err) {
      if (!refused(err, "Not saved")) throw err;
      return;
    }
    source = { kind: "saved", id: row.id, version: row.version };
    setDraft(row); // as the server stored it, its defaults filled in
    say(message, `Saved “${row.name}” as version ${row.version} (#${row.id}).`, "ok");
    message.dataset.version = String(row.version);
    await loadProtocols();
    await previewSource();
  });
}

async function remove(protocol) {
  if (!window.confirm(`Delete ${protocol.name} version ${protocol.version}? Runs that played it keep their copy of its steps.`)) return;
  try {
    await del(`/api/protocols/${protocol.id}`);
    if (source?.kind === "saved" && source.id === protocol.id) {
      source = null;
      renderSource();
    }
    await loadProtocols();
  } catch (err) {
    say(byId("protocols-message"), err.message, "error");
  }
}

/** Choose the editor's protocol in the run form (a preset or a saved one, as it is stored). */
function useInRunForm() {
  const message = byId("protocol-message");
  if (!source || edited) {
    say(message, "Save it first: the run form plays a preset or a saved protocol as it is stored.", "error");
    return;
  }
  const select = byId("run-protocol");
  select.value = source.kind === "preset" ? source.name : String(source.id);
  select.dispatchEvent(new Event("change"));
  window.location.hash = "#/";
}

function startNew() {
  if (edited && !window.confirm("Discard the edits in the editor?")) return;
  source = null;
  setDraft(newDraft());
  renderList();
  say(byId("protocol-message"), "");
}

/** Route #/protocols: the list, read anew. */
export async function showProtocols() {
  try {
    await loadProtocols();
  } catch (err) {
    say(byId("protocols-message"), err.message, "error");
  }
  if (!chart) {
    chart = lineChart(byId("protocol-plot"), {
      title: "Reference of every bellow, min–max",
      xLabel: "t (min)",
      yLabel: "mm",
      height: 300,
      series: [],
      emptyText: "Open a protocol, or preview the steps below",
    });
  }
}

/** Wire the view; resolves once the list is read (the run form's protocols come from it). */
export function initProtocols() {
  const form = byId("protocol-form");
  form.addEventListener("submit", save);
  for (const id of ["proto-name", "proto-notes"]) byId(id).addEventListener("input", markEdited);
  byId("proto-compressed").addEventListener("change", markEdited);
  byId("btn-step-add").addEventListener("click", addStep);
  byId("btn-protocol-new").addEventListener("click", startNew);
  byId("btn-protocol-preview").addEventListener("click", previewDraft);
  byId("btn-protocol-use").addEventListener("click", useInRunForm);
  setDraft(draft);
  return loadProtocols().catch((err) => say(byId("protocols-message"), err.message, "error"));
}
