// The Queue view: the runs the service will play one after another (GET /api/queue), in order,
// each movable up or down and removable; start the queue (stopping or going on when an item
// fails), stop it after the current run (a pending stop, cancellable), clear it; the history of
// ended items, each with its run and why it ended, re-queued in one click. The run form adds
// its request with "Add to queue" (control.js). What the view shows is the server's answer: it
// is read again every POLL_MS while the view is open and after each change.

import { ApiError, del, get, post } from "./api.js";
import { byId, el, formatTime, say, withPending } from "./dom.js";
import { subscribe } from "./state.js";
import { durationText } from "./units.js";

const POLL_MS = 2000;
const HISTORY_ROWS = 50;

let shown = false;
let timer = null;
let queue = null; // the last GET /api/queue

/** What an item's request runs: "gelatin-round · fasting · 1 min, real time",
 * "none · protocol mmc-demo, real time". */
export function requestText(request) {
  if (!request) return "";
  const protocol = request.protocol; // a stored id, a preset's name, or the steps inline
  const named = typeof protocol === "number" ? `#${protocol}` : typeof protocol === "string" ? protocol : `${protocol?.name} (inline)`;
  // what the request leaves out is the service's default, said as such (not guessed here)
  const what = protocol === undefined || protocol === null ? (request.mode ?? "the default mode") : `protocol ${named}`;
  const given = request.duration_s === undefined ? "the default length" : durationText(request.duration_s);
  const length = protocol === undefined || protocol === null ? ` · ${given}` : "";
  const pace = request.realtime === false ? ", as fast as possible" : ", real time";
  return `${request.object ?? "the default object"} · ${what}${length}${pace}`;
}

function stateText(q) {
  if (q.state === "running") {
    const current = q.current ? `: ${q.current.name || "item"} is run #${q.current.run_id ?? "(starting)"}` : "";
    const stop = q.stop_pending ? "; it stops after the current run" : "";
    return `Running${current}${stop}. ${q.items.length} queued; an item that fails ${q.on_failure === "continue" ? "does not stop it" : "stops it"}.`;
  }
  const why = q.reason ? ` (${q.reason})` : "";
  return `Stopped${why}. ${q.items.length} queued.`;
}

function moveButton(item, index, step, label) {
  const target = index + step;
  return el(
    "button",
    {
      type: "button",
      "aria-label": `move ${item.name || "item"} ${label}`,
      title: `move ${label}`,
      disabled: target < 0 || target >= queue.items.length,
      onclick: (event) => change(event.currentTarget, () => post(`/api/queue/items/${item.uid}/move`, { position: target, token: queue.token })),
    },
    step < 0 ? "↑" : "↓",
  );
}

function itemRow(item, index) {
  const remove = el(
    "button",
    {
      type: "button",
      "aria-label": `remove ${item.name || "item"}`,
      onclick: (event) => change(event.currentTarget, () => del(`/api/queue/items/${item.uid}`)),
    },
    "Remove",
  );
  return el(
    "tr",
    { "data-uid": item.uid, "data-status": item.status },
    el("td", { class: "num" }, String(index + 1)),
    el("td", {}, item.name || "(unnamed)"),
    el("td", {}, requestText(item.request)),
    el("td", {}, item.key ?? ""),
    el("td", {}, formatTime(item.created_at)),
    el("td", { class: "row-actions" }, moveButton(item, index, -1, "up"), moveButton(item, index, 1, "down"), remove),
  );
}

function currentRow(item) {
  const run = item.run_id === null ? "starting" : el("a", { href: `#/runs/${item.run_id}` }, `run #${item.run_id}`);
  return el(
    "tr",
    { "data-uid": item.uid, "data-status": "running", class: "current" },
    el("td", { class: "num" }, "now"),
    el("td", {}, item.name || "(unnamed)"),
    el("td", {}, requestText(item.request)),
    el("td", {}, item.key ?? ""),
    el("td", {}, formatTime(item.started_at)),
    el("td", {}, run),
  );
}

function historyRow(item) {
  const requeue = el(
    "button",
    {
      type: "button",
      "aria-label": `queue ${item.name || "item"} again`,
      onclick: (event) => change(event.currentTarget, () => post(`/api/queue/history/${item.uid}/requeue`)),
    },
    "Queue again",
  );
  const run = item.run_id === null ? "no run" : el("a", { href: `#/runs/${item.run_id}` }, `#${item.run_id}`);
  return el(
    "tr",
    { "data-uid": item.uid, "data-status": item.status },
    el("td", {}, item.name || "(unnamed)"),
    el("td", {}, run),
    el("td", { class: `status-${item.status}` }, item.status),
    el("td", {}, item.reason ?? ""),
    el("td", {}, formatTime(item.started_at)),
    el("td", {}, formatTime(item.ended_at)),
    el("td", {}, requeue),
  );
}

function render(q, history) {
  queue = q;
  const state = byId("queue-state");
  state.textContent = stateText(q);
  state.dataset.state = q.state;
  state.dataset.stopPending = String(q.stop_pending);
  byId("queue-on-failure").value = q.on_failure;
  byId("btn-queue-start").disabled = q.state === "running" && !q.stop_pending;
  byId("btn-queue-start").textContent = q.stop_pending ? "Keep running" : "Start queue";
  byId("btn-queue-stop").disabled = q.state !== "running" || q.stop_pending;
  byId("btn-queue-clear").disabled = q.items.length === 0;
  const rows = [...(q.current ? [currentRow(q.current)] : []), ...q.items.map(itemRow)];
  byId("queue-table").tBodies[0].replaceChildren(...rows);
  byId("queue-empty").hidden = rows.length > 0;
  if (history) {
    byId("queue-history").tBodies[0].replaceChildren(...history.items.map(historyRow));
    const more = history.count > history.items.length ? ` (the last ${history.items.length} shown)` : "";
    byId("queue-history-count").textContent = `${history.count} ended${more}`;
  }
}

async function refresh() {
  const [q, history] = await Promise.all([get("/api/queue"), get(`/api/queue/history?limit=${HISTORY_ROWS}`)]);
  render(q, history);
}

/** A change of the queue from a button: the server's refusal said in the view's line. */
async function change(button, action) {
  const message = byId("queue-message");
  say(message, "");
  await withPending(button, message, async () => {
    try {
      await action();
    } catch (err) {
      // a 409 (the queue changed since it was read, an item that already ran): read it again
      if (err instanceof ApiError && err.status === 409) say(message, `${err.message} The queue was read again.`, "error");
      else throw err;
    } finally {
      await refresh();
    }
  });
  // withPending re-enabled the button: the buttons say what the queue's state allows
  if (queue) render(queue, null);
}

function poll() {
  clearTimeout(timer);
  if (!shown) return;
  refresh()
    .catch((err) => say(byId("queue-message"), `Could not read the queue: ${err.message}`, "error"))
    .finally(() => {
      if (shown) timer = setTimeout(poll, POLL_MS);
    });
}

export function showQueue() {
  shown = true;
  poll();
}

export function initQueue() {
  subscribe("route", (view) => {
    shown = view === "queue";
    if (!shown) clearTimeout(timer);
  });
  subscribe("runEnded", () => shown && poll());
  byId("btn-queue-start").addEventListener("click", (event) =>
    change(event.currentTarget, () => post("/api/queue/start", { on_failure: byId("queue-on-failure").value })),
  );
  byId("btn-queue-stop").addEventListener("click", (event) => change(event.currentTarget, () => post("/api/queue/stop")));
  byId("btn-queue-clear").addEventListener("click", (event) => change(event.currentTarget, () => del("/api/queue/items")));
}
