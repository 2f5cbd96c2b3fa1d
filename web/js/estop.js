// The emergency stop (in the status bar, on every view) and its banner: the answer to this
// browser's press, kept until the alarms of the e-stops it reports are acknowledged. Alarms are
// the server's (alarms.js publishes each listing it reads), so an acknowledgement made here or
// in any other browser clears the banner here.

import { post } from "./api.js";
import { byId, el, epochMs } from "./dom.js";
import { subscribe } from "./state.js";

/** Server time (ms) of the first press the banner reports; null while no answer is shown. */
let sinceMs = null;

function show(text, { failed = false } = {}) {
  const banner = byId("estop-message");
  const parts = [el("span", { class: "estop-text" }, text)];
  if (failed) {
    // no alarm stands for a press that did not reach the server: the operator dismisses it
    parts.push(" ", el("button", { type: "button", id: "estop-dismiss", onclick: hide }, "Dismiss"));
  } else if (sinceMs !== null) {
    parts.push(" ", el("span", { class: "muted" }, "Acknowledge its alarm below to clear this."));
  }
  banner.replaceChildren(...parts);
  banner.dataset.state = failed ? "failed" : sinceMs === null ? "sent" : "answered";
  banner.hidden = false;
}

function hide() {
  const banner = byId("estop-message");
  banner.hidden = true;
  banner.replaceChildren();
  delete banner.dataset.state;
  sinceMs = null;
}

/**
 * The banner goes once every e-stop alarm raised since its first press is acknowledged; until
 * the server has stored one (its writer stores the event just after the e-stop answers) the
 * banner stays. `since` is the server's receipt of that press (ms, with a fraction); an alarm's
 * time parses to whole ms, and an idle e-stop's event can be stored within the same ms.
 */
export function estopsAcknowledged(alarms, since) {
  const raised = alarms.filter((a) => a.kind === "estop" && epochMs(a.at) >= Math.floor(since));
  return raised.length > 0 && raised.every((a) => a.acked_at);
}

function onAlarms(listing) {
  if (sinceMs !== null && estopsAcknowledged(listing.data ?? [], sinceMs)) hide();
}

async function press(event) {
  // when the click happened, on the clock the server's received_unix_s is on (this machine's)
  const clickedUnixMs = performance.timeOrigin + event.timeStamp;
  const button = byId("estop");
  show("Emergency stop sent…");
  // no withPending here: a second press must always go out, even while the first is in flight
  button.classList.add("pending");
  try {
    const result = await post("/api/estop");
    const receivedMs = typeof result?.received_unix_s === "number" ? result.received_unix_s * 1e3 : null;
    if (receivedMs !== null) button.dataset.reachedServerMs = String(receivedMs - clickedUnixMs);
    sinceMs ??= receivedMs ?? clickedUnixMs;
    const run = result?.aborted_run_id ? `; run #${result.aborted_run_id} aborted` : "; no run was live";
    show(`Emergency stop: ${result?.message ?? "sent"}${run}.`);
  } catch (err) {
    sinceMs = null; // a failure stays until dismissed, whatever is acknowledged meanwhile
    show(`Emergency stop FAILED: ${err.message}`, { failed: true });
  } finally {
    button.classList.remove("pending");
  }
}

export function initEstop() {
  byId("estop").addEventListener("click", press);
  subscribe("alarms", onAlarms);
}
