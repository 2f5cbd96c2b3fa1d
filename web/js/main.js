// Entry point: hash routing between the views, and the live event list of the dashboard.

import { initAlarms } from "./alarms.js";
import { initCalibration, showCalibration } from "./calibration.js";
import { initCompare, showCompare } from "./compare.js";
import { initControl } from "./control.js";
import { initEstop } from "./estop.js";
import { byId, el, say } from "./dom.js";
import { initLive } from "./live.js";
import { initRuns, loadRuns, showRun } from "./runs.js";
import { initStudies, showStudies } from "./studies.js";
import { publish, subscribe } from "./state.js";
import { applyStatus, initStatus } from "./status.js";
import { initTuning } from "./tuning.js";
import { initView3d } from "./view3d.js";
import { initProfiles, showProfiles } from "./profiles.js";
import { initProtocols, loadProtocols, showProtocols } from "./protocols.js";
import { initProtocolBar } from "./protocolbar.js";
import { initHoldBar } from "./holdbar.js";
import { initQueue, showQueue } from "./queue.js";
import { initTwin, showTwin } from "./twin.js";
import { get } from "./api.js";
import { eventDetail } from "./events.js";
import { fmt } from "./units.js";

const MAX_LIVE_EVENTS = 200;

/** #/, #/runs, #/runs/12, #/compare?a=1&b=2, #/calibration, #/protocols, #/queue -> [view, argument, params]. */
export function parseRoute(hash) {
  const [path, search = ""] = hash.replace(/^#/, "").split("?");
  const parts = path.split("/").filter(Boolean);
  const params = new URLSearchParams(search);
  if (parts[0] === "runs" && /^\d+$/.test(parts[1] ?? "")) return ["run", Number(parts[1]), params];
  if (parts[0] === "studies") return ["studies", /^\d+$/.test(parts[1] ?? "") ? Number(parts[1]) : null, params];
  if (["runs", "compare", "calibration", "profiles", "protocols", "queue"].includes(parts[0])) return [parts[0], null, params];
  return ["dashboard", null, params];
}

function route() {
  const [view, argument, params] = parseRoute(window.location.hash);
  for (const section of document.querySelectorAll("main > .view")) {
    section.hidden = section.dataset.view !== view;
  }
  const tab = view === "run" ? "runs" : view;
  for (const link of document.querySelectorAll(".tabs a")) {
    if (link.dataset.view === tab) link.setAttribute("aria-current", "page");
    else link.removeAttribute("aria-current");
  }
  publish("route", view);
  if (view === "runs") loadRuns();
  else if (view === "run") {
    showRun(argument);
    showTwin(argument).catch((err) => say(byId("twin-message"), err.message, "error"));
  } else if (view === "profiles") showProfiles().catch((err) => say(byId("identify-message"), err.message, "error"));
  else if (view === "compare") showCompare(params);
  else if (view === "calibration") showCalibration();
  else if (view === "studies") showStudies(argument);
  else if (view === "protocols") showProtocols();
  else if (view === "queue") showQueue();
  else if (view === "dashboard") loadProtocols().catch(() => {}); // the run form's list, anew
}

/** The newest event on top, each with its run and run time (no numbering: it is a log). */
function addLiveEvent(event) {
  const list = byId("live-events");
  const when = event.t_s === null || event.t_s === undefined ? "" : `${fmt(event.t_s, { decimals: 2 })} s`;
  const detail = eventDetail(event);
  const run = event.run_id === null || event.run_id === undefined ? "no run" : `#${event.run_id}`;
  list.prepend(
    el(
      "li",
      { "data-kind": event.kind },
      el("span", { class: "when" }, [run, when].filter(Boolean).join(" · ")),
      " ",
      el("span", { class: "kind" }, event.kind),
      `: ${event.message ?? ""}`,
      detail ? ` (${detail})` : "",
    ),
  );
  while (list.children.length > MAX_LIVE_EVENTS) list.lastElementChild.remove();
}

/** A run that ended (stream "run" message): refresh status now rather than at the next poll. */
async function onRunMessage() {
  try {
    await applyStatus(await get("/api/status"));
  } catch {
    // the poll will retry
  }
}

function init() {
  initStatus();
  initProtocolBar();
  initHoldBar();
  initAlarms();
  initEstop();
  // the run form's objects, defaults and protocols come from the service
  const formLoaded = Promise.all([initControl(), initProtocols()]);
  initTuning();
  initLive();
  initView3d();
  initRuns();
  initCompare();
  initCalibration();
  initProfiles();
  initTwin();
  initStudies();
  initQueue();
  subscribe("event", addLiveEvent);
  subscribe("runMessage", onRunMessage);
  window.addEventListener("hashchange", route);
  route();
  formLoaded.finally(() => {
    document.body.dataset.ready = "true";
  });
}

init();
