// A value the server refused, shown next to its field in plain words. Every 422 of the API has
// one shape (backend.api.errors): {"detail": [{loc: ["body", "trajectory", "amplitude_m"], msg,
// type}]}, loc naming the field and msg the plain words about it. Each form maps paths to its
// inputs and their units.

import { el } from "./dom.js";
import { fmt } from "./units.js";

const NUMBER = String.raw`[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?`;
const WHERE = new Set(["body", "query", "path"]);

/**
 * {path: ["trajectory", "amplitude_m"], text, raw} for every refusal in a 422 body's detail. A
 * detail that is one sentence (a refusal raised as text, e.g. "steps.0.duration_s: 0.001 s is
 * shorter than ...") is one refusal, its leading dotted path (if any) taken as the field's.
 * `raw` is what to say when no field of the form is named.
 */
export function refusals(body) {
  const detail = body && typeof body === "object" ? body.detail : null;
  if (typeof detail === "string" && detail) {
    const named = /^([a-z_][a-z0-9_]*(?:\.[a-z0-9_]+)*): (.+)$/s.exec(detail);
    return [{ path: named ? named[1].split(".") : [], text: named ? named[2] : detail, raw: detail }];
  }
  if (!Array.isArray(detail)) return [];
  return detail.map((item) => {
    const text = String(item.msg ?? "");
    return { path: (Array.isArray(item.loc) ? item.loc : []).filter((p) => !WHERE.has(p)).map(String), text, raw: text };
  });
}

/** A number of the server's (SI) in the field's unit: "0.0312" in mm is "31.2 mm". */
function inUnit(number, unit) {
  const value = Number(number) * (unit?.scale ?? 1);
  return `${fmt(value, 4)}${unit?.name ? ` ${unit.name}` : ""}`;
}

const PYDANTIC = [
  [/^Input should be greater than or equal to (.+)$/, (m, u) => `must be at least ${inUnit(m[1], u)}`],
  [/^Input should be greater than (.+)$/, (m, u) => `must be greater than ${inUnit(m[1], u)}`],
  [/^Input should be less than or equal to (.+)$/, (m, u) => `must be at most ${inUnit(m[1], u)}`],
  [/^Input should be less than (.+)$/, (m, u) => `must be less than ${inUnit(m[1], u)}`],
  [/^String should have at least 1 character/, () => "must not be empty"],
  [/^String should have at least (\d+) characters/, (m) => `needs at least ${m[1]} characters`],
  [/^String should have at most (\d+) characters/, (m) => `is too long: at most ${m[1]} characters`],
  [/^Field required$|^required$/, () => "is required"],
  [/^Input should be a valid (number|integer|float)/, () => "must be a number"],
  [/^Input should be a finite number/, () => "must be a finite number"],
  [/^Extra inputs are not permitted/, () => "is not a setting the server knows"],
  [/^Value error, (.*)$/s, (m) => m[1]],
  [new RegExp(String.raw`^must be a number of seconds > 0, got (${NUMBER})$`), (m, u) => `must be more than 0${u?.name ? ` ${u.name}` : " s"} (you gave ${inUnit(m[1], u)})`],
];

/** The server's words about one field, made plain and put in the field's unit. */
export function plainWords(text, unit) {
  for (const [pattern, say] of PYDANTIC) {
    const m = pattern.exec(text);
    if (m) return say(m, unit);
  }
  const range = new RegExp(String.raw`^must be in \((${NUMBER}), (${NUMBER})\], got (${NUMBER})$`).exec(text);
  if (range) {
    return `must be above ${inUnit(range[1], unit)} and at most ${inUnit(range[2], unit)} (you gave ${inUnit(range[3], unit)})`;
  }
  const bound = new RegExp(String.raw`^must be a finite number (>=|>|<=|<) (${NUMBER}), got (.+)$`).exec(text);
  if (bound) {
    const words = { ">=": "at least", ">": "above", "<=": "at most", "<": "below" }[bound[1]];
    return `must be a number ${words} ${inUnit(bound[2], unit)} (you gave ${bound[3]})`;
  }
  return text;
}

/**
 * Show every refusal of an ApiError next to its field (fields: {path: {id, unit?}}, the path
 * dotted without list indices, e.g. "trajectory.amplitude_m"; a field may be a fieldset or a
 * table, the note then goes after it); returns the plain sentences
 * ("Amplitude (mm): must be ...") for the form's message line. A refusal of no known field is
 * returned as it is.
 *
 * `fields` may instead be a function (path, text) -> {id, unit?, label?, text?} | null, for a
 * form whose fields are rows of a table (the list index then names the row): `text`, if it
 * returns one, replaces the server's words (without the field name they began with).
 */
export function showRefusals(form, err, fields) {
  clearRefusals(form);
  const sentences = [];
  for (const refusal of refusals(err.body)) {
    const field = typeof fields === "function" ? fields(refusal.path, refusal.text) : fieldOf(refusal, fields);
    if (!field) {
      sentences.push(refusal.raw);
      continue;
    }
    const plain = plainWords(field.text ?? refusal.text, field.unit);
    const words = typeof fields === "function" ? plain : withLabels(plain, fields);
    mark(form, field.id, words);
    sentences.push(`${field.label ?? labelOf(field.id)}: ${words}`);
  }
  return sentences;
}

/** The field of a map ({path: field}) a refusal names, by its path or in its words. */
function fieldOf(refusal, fields) {
  // list indices ("seeds.0", "scale[2]") name the list's field
  const key = refusal.path.filter((p) => !/^\d+$/.test(p)).join(".").replace(/\[\d+\]/g, "");
  const match = Object.keys(fields)
    .filter((k) => key === k || key.endsWith(`.${k}`) || k.endsWith(`.${key}`))
    .sort((p, q) => q.length - p.length)[0];
  return match ? fields[match] : mentioned(refusal.text, fields);
}

/** The server's names of the form's fields in a sentence, as the form labels them
 * ("√(stiffness_n_per_m/mass_kg)" -> "√(Stiffness K/Mass M)"). */
function withLabels(text, fields) {
  let out = text;
  for (const [path, field] of Object.entries(fields)) {
    const name = path.split(".").at(-1);
    if (!/_/.test(name)) continue; // only snake_case names: "name" or "mode" are plain words
    out = out.replaceAll(name, field.label ?? labelOf(field.id));
  }
  return out;
}

/** A field named anywhere in a sentence ("... lower stiffness_n_per_m or raise mass_kg"). */
function mentioned(text, fields) {
  const hits = Object.keys(fields)
    .filter((k) => /_/.test(k.split(".").at(-1))) // "low" or "name" are also plain words
    .map((k) => [text.indexOf(k.split(".").at(-1)), k])
    .filter(([at]) => at >= 0)
    .sort((p, q) => p[0] - q[0]);
  return hits.length ? fields[hits[0][1]] : null;
}

function labelOf(id) {
  const input = document.getElementById(id);
  const label = input?.labels?.[0];
  const text = label ? [...label.childNodes].filter((n) => n.nodeType === Node.TEXT_NODE).map((n) => n.textContent).join("") : "";
  return text.trim() || id;
}

function mark(form, id, words) {
  const input = document.getElementById(id);
  if (!input) return;
  input.setAttribute("aria-invalid", "true");
  const note = el("span", { class: "field-error", id: `${id}-error`, "data-field": id, role: "alert" }, words);
  input.setAttribute("aria-describedby", note.id);
  const row = input.closest(".slider-row");
  const label = input.closest("label");
  if (row) row.after(note); // under the slider row, across its width
  else if (label) label.append(note); // under the input, inside its own label
  else input.after(note);
  // the note is about the value refused: once the field changes it no longer describes it
  const unmark = () => {
    note.remove();
    input.removeAttribute("aria-invalid");
    input.removeAttribute("aria-describedby");
  };
  input.addEventListener("input", unmark, { once: true });
  input.addEventListener("change", unmark, { once: true });
}

/** Remove the marks of a previous refusal (before a new request, or when the field changes). */
export function clearRefusals(form) {
  for (const note of form.querySelectorAll(".field-error")) note.remove();
  for (const input of form.querySelectorAll("[aria-invalid='true']")) {
    input.removeAttribute("aria-invalid");
    input.removeAttribute("aria-describedby");
  }
}
