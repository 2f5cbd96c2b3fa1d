// A protocol run's step in the status bar ("step 3/7 · phase III · 4:12 left"), a row of its own
// at the bar's foot, from the worker's status (GET /api/status's loop.protocol, and the worker's
// own status on the stream); while a hold waits for the operator, the row turns amber with the
// Continue button and the hold's note ("load the meal, then continue"). Continue POSTs
// /api/runs/{id}/continue with the operator's name the page knows; the server's answer, or its
// refusal (409: the run waits in no hold), is shown beside it.

import { post } from "./api.js";
import { byId, say } from "./dom.js";
import { liveRunId, state, subscribe } from "./state.js";
import { clockText } from "./units.js";

const OPERATOR_KEY = "antrum.operator";
/** How long the answer to a Continue stays under the bar once the hold is over (ms). */
const ANSWER_MS = 8000;
let shown = null; // {runId, index, waiting, note, ...} of the step shown
let continued = null; // "run:index" of the hold continued: its button stays hidden meanwhile
let answerTimer = null;

/** "step 3/7 · phase III · 4:12 left", "step 2/9 · load the meal · vented · waiting for the
 * operator". */
export function stepText(step) {
  const parts = [`step ${step.index + 1}/${step.count}`, step.step_name];
  if (step.vented) parts.push("vented");
  if (step.waiting) parts.push("waiting for the operator");
  else if (typeof step.left_s === "number") parts.push(`${clockText(step.left_s)} left`);
  return parts.join(" · ");
}

/** The name of whoever continues: the run form's operator, else the one this browser kept. */
function operatorName() {
  const typed = byId("run-operator").value.trim();
  return typed || window.localStorage.getItem(OPERATOR_KEY) || byId("alarms-operator").value.trim();
}

const keyOf = (step) => `${step.runId}:${step.index}`;

function render(loop) {
  const step = loop && loop.state === "running" && loop.protocol ? { runId: Number(loop.run_id ?? liveRunId()), ...loop.protocol } : null;
  shown = step;
  const item = byId("st-step-item");
  const button = byId("st-continue");
  item.hidden = step === null;
  if (step === null) {
    button.hidden = true;
    item.classList.remove("waiting");
    return;
  }
  const text = byId("st-step");
  text.textContent = stepText(step);
  text.title = [`run #${step.runId}, protocol ${step.name}${step.compressed ? " (compressed)" : ""}`, step.kind, step.note].filter(Boolean).join(": ");
  text.dataset.index = String(step.index);
  text.dataset.waiting = String(step.waiting);
  const waits = step.waiting && continued !== keyOf(step);
  button.hidden = !waits;
  item.classList.toggle("waiting", waits);
  // what the operator is to do before the Continue (the hold's note), while it waits
  byId("wait-note").textContent = waits ? step.note || "The run waits for the operator: Continue starts the next step." : "";
}

/** The server's answer to a Continue (or its refusal), beside the step for a few seconds. */
function tell(text, kind) {
  const message = byId("continue-message");
  say(message, text, kind);
  window.clearTimeout(answerTimer);
  answerTimer = window.setTimeout(() => say(message, ""), ANSWER_MS);
}

async function continueHold() {
  const button = byId("st-continue");
  const runId = shown?.runId ?? liveRunId();
  if (runId === null || button.disabled) return;
  const operator = operatorName();
  button.disabled = true;
  button.classList.add("pending");
  try {
    const answer = await post(`/api/runs/${runId}/continue`, { operator });
    continued = `${runId}:${answer.index}`;
    button.hidden = true;
    const who = operator ? ` as ${operator}` : "";
    tell(`Continued “${answer.continued}” (step ${answer.index + 1}) of run #${answer.run_id}${who}: the next step starts.`, "ok");
  } catch (err) {
    tell(`Not continued: ${err.message}`, "error"); // a 409: the run waits in no hold (any more)
  } finally {
    button.disabled = false;
    button.classList.remove("pending");
  }
  byId("continue-message").dataset.answered = String(Date.now());
}

export function initProtocolBar() {
  byId("st-continue").addEventListener("click", continueHold);
  subscribe("status", (status) => render(status.loop ?? null));
  subscribe("streamStatus", (worker) => {
    if (state.status) render(worker);
  });
}
