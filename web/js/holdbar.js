// A suspended run in the status bar: a row of its own at the bar's foot, red, while the worker
// holds the live run safe ("suspended: the link was lost (...) · held 0:04 · vented"), from the
// worker's status (GET /api/status's loop.suspension, and its status on the stream). The run
// form's Pause asks the worker to hold the run (POST /api/runs/{id}/pause: relaxed under
// control); while paused, the row's Resume lets it go on (POST /api/runs/{id}/resume). A hold
// of any other condition resumes by itself once the condition has cleared for resume_after_s.

import { post } from "./api.js";
import { byId, say, withPending } from "./dom.js";
import { liveRunId, state, subscribe } from "./state.js";
import { clockText } from "./units.js";

/** "suspended: the link was lost (...) · held 0:04 · vented". */
export function holdText(suspension) {
  const how = suspension.vent ? "vented" : "relaxed under control";
  return `suspended: ${suspension.why} · held ${clockText(suspension.held_s)} · ${how}`;
}

function render(loop) {
  const live = loop && loop.state === "running";
  const held = live && loop.suspension ? loop.suspension : null; // as the worker last said
  const item = byId("st-hold-item");
  item.hidden = held === null;
  byId("st-resume").hidden = held?.condition !== "paused";
  byId("btn-pause").disabled = !live || held !== null;
  if (held === null) return;
  const text = byId("st-hold");
  text.textContent = holdText(held);
  text.dataset.condition = held.condition;
  byId("st-hold-note").textContent = held.condition === "paused"
    ? "Paused by the operator: Resume goes on at the start of the cycle."
    : "It resumes by itself at the start of the cycle once the condition has cleared (or is aborted past max_hold_s).";
}

async function ask(what, button, message) {
  const runId = liveRunId();
  if (runId === null) {
    say(message, "No run is live.", "error");
    return;
  }
  await withPending(button, message, async () => {
    await post(`/api/runs/${runId}/${what}`);
    say(message, what === "pause" ? `Pause asked of run #${runId}: it holds at rest.` : `Resume asked of run #${runId}.`, "ok");
  });
}

export function initHoldBar() {
  byId("btn-pause").addEventListener("click", (event) => ask("pause", event.currentTarget, byId("run-message")));
  byId("st-resume").addEventListener("click", (event) => ask("resume", event.currentTarget, byId("st-hold-message")));
  subscribe("status", (status) => render(status.loop ?? null));
  subscribe("streamStatus", (worker) => {
    if (state.status) render(worker);
  });
}
