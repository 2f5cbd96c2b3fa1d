// Status bar (rig, loop, rate, run progress) and alarms that stay until acknowledged.

import { get } from "./api.js";
import { byId, el, epochMs } from "./dom.js";
import { liveRunId, publish, state, subscribe } from "./state.js";
import { fmt } from "./units.js";

const POLL_MS = 1000;
/** Event kinds that raise an alarm (hardware safety trips, faults, e-stops, worker errors). */
const ALARM_KINDS = new Set(["safety", "fault", "estop", "error", "abort", "aborted", "failed"]);
const ALARM_STATUSES = new Set(["aborted", "failed", "interrupted"]);
const alarms = new Map(); // key -> {text, when}
const seenEnded = new Set();
/** Alarms from before the page was opened: the last day's events of these kinds. */
const RECOVER_KINDS = ["safety", "fault", "estop", "error"];
const RECOVER_MS = 24 * 3600 * 1000;
const ACKED_STORE = "antrum.ackedAlarms";

function ackedKeys() {
  try {
    return new Set(JSON.parse(window.localStorage.getItem(ACKED_STORE) ?? "[]"));
  } catch {
    return new Set();
  }
}

function rememberAcked(keys) {
  const all = [...ackedKeys(), ...keys].slice(-500); // bounded: only recent alarms matter
  window.localStorage.setItem(ACKED_STORE, JSON.stringify(all));
}

/** First value of `key` anywhere in a nested object (configs nest loop settings differently). */
export function findKey(obj, key) {
  if (!obj || typeof obj !== "object") return undefined;
  if (key in obj) return obj[key];
  for (const value of Object.values(obj)) {
    const found = findKey(value, key);
    if (found !== undefined) return found;
  }
  return undefined;
}

function setText(id, text, cls = "") {
  const node = byId(id);
  node.textContent = text;
  node.className = cls;
}

/** Rig and connection from GET /api/status: `rig` (RigInfo) while a run is live, else settings. */
function renderRig(status) {
  const rig = status.rig ?? null;
  const settings = status.settings ?? {};
  const kind = rig?.kind ?? (settings.rig === "sim" ? "simulated" : settings.rig) ?? "unknown";
  const parts = [kind];
  const port = rig?.port || settings.serial_port;
  if (port) parts.push(port);
  if (rig?.firmware_version) parts.push(`fw ${rig.firmware_version}`);
  setText("st-rig", parts.join(" · "));
  if (status.worker_alive === false || status.state === "worker-down") {
    setText("st-conn", "worker down", "state-bad");
  } else if (rig) {
    setText("st-conn", "connected", "state-ok");
  } else {
    // the worker connects to the rig when a run starts
    setText("st-conn", "ready (idle)", "");
  }
}

/** Loop state and timing: GET /api/status's `loop`, or the worker's own status message. */
function renderLoop(status) {
  const loop = status.loop ?? status;
  const loopState = loop.state ?? status.state ?? "unknown";
  setText("st-loop", loopState, loopState === "running" ? "state-ok" : "");
  const rate = loop.achieved_rate_hz;
  const target = loop.rate_hz ?? state.status?.settings?.rate_hz;
  const jitter = loop.jitter_p99_ms;
  const missed = loop.missed_deadlines;
  const running = loopState === "running";
  let text = running && rate !== undefined && rate !== null ? `${fmt(rate, 3)} Hz` : "–";
  if (target) text += ` / ${fmt(target, 3)} Hz`;
  if (running && jitter !== undefined && jitter !== null) text += ` · p99 ${fmt(jitter, 2)} ms`;
  if (running && missed) text += ` · ${missed} missed`;
  setText("st-rate", text);
}

function renderRun() {
  const run = state.liveRun;
  const progress = byId("st-progress");
  const id = liveRunId();
  if (id === null) {
    setText("st-run", "none");
    progress.hidden = true;
    return;
  }
  const duration = Number(findKey(run?.config, "duration_s"));
  const tS = state.streamT ?? state.status?.t_s ?? state.status?.loop?.t_s;
  const wallS = run?.started_at ? (Date.now() - epochMs(run.started_at)) / 1e3 : Number.NaN;
  const elapsed = Number.isFinite(tS) ? tS : wallS;
  const label = run?.name ? `#${id} ${run.name}` : `#${id}`;
  const clock = Number.isFinite(elapsed) ? `${elapsed.toFixed(1)} s` : "";
  setText("st-run", `${label} · ${clock}${Number.isFinite(duration) ? ` / ${duration} s` : ""}`);
  progress.hidden = !Number.isFinite(duration);
  if (Number.isFinite(duration) && Number.isFinite(elapsed)) {
    progress.max = duration;
    progress.value = Math.min(duration, Math.max(0, elapsed));
  }
}

/** Apply one status object (poll or stream) to the bar, and follow the live run. */
export async function applyStatus(status) {
  const before = liveRunId();
  state.status = status;
  renderRig(status);
  renderLoop(status);
  const now = liveRunId();
  if (now !== before || (now !== null && (!state.liveRun || Number(state.liveRun.id) !== now))) {
    await refreshLiveRun(now, before);
  }
  renderRun();
  publish("status", status);
}

async function refreshLiveRun(id, previous) {
  if (previous !== null && previous !== id) await noteEnded(previous);
  state.streamT = null; // the run clock restarts with the next samples
  if (id === null) {
    state.liveRun = null;
  } else {
    try {
      state.liveRun = await get(`/api/runs/${id}`);
    } catch {
      state.liveRun = { id };
    }
  }
  publish("liveRun", state.liveRun);
}

/** A run that just ended: raise an alarm when it did not end normally. */
async function noteEnded(id) {
  if (seenEnded.has(id)) return;
  seenEnded.add(id);
  try {
    const run = await get(`/api/runs/${id}`);
    if (ALARM_STATUSES.has(run.status)) {
      raiseAlarm(`run-${id}`, `Run #${id} ${run.status}${run.reason ? `: ${run.reason}` : ""}`);
    }
    publish("runEnded", run);
  } catch {
    // the run may have been deleted meanwhile; nothing to report
  }
}

export function raiseAlarm(key, text, when = new Date()) {
  if (alarms.has(key) || ackedKeys().has(key)) return;
  alarms.set(key, { text, when });
  renderAlarms();
}

/** Events from the stream or the server's log: alarms for safety trips and faults. The key is
 * the same for both (run, run time, kind), so a reload does not raise an alarm twice. */
export function alarmForEvent(event, when = new Date()) {
  if (!ALARM_KINDS.has(String(event.kind))) return;
  const key = `event-${event.run_id}-${event.t_s}-${event.kind}`;
  const where = event.run_id !== undefined && event.run_id !== null ? `run #${event.run_id}: ` : "";
  raiseAlarm(key, `${event.kind}: ${where}${event.message ?? ""}`, when);
}

/** Alarms raised while no page was open (GET /api/events), unless acknowledged here before. */
async function recoverAlarms() {
  const since = new Date(Date.now() - RECOVER_MS).toISOString();
  const params = new URLSearchParams({ since });
  for (const kind of RECOVER_KINDS) params.append("kind", kind);
  try {
    const found = await get(`/api/events?${params}`);
    for (const event of [...found].reverse()) alarmForEvent(event, new Date(epochMs(event.wall_time)));
  } catch {
    // an older server without the route: alarms from now on still work
  }
}

function renderAlarms() {
  const list = byId("alarm-list");
  list.replaceChildren(
    ...[...alarms.entries()].map(([key, alarm]) =>
      el(
        "li",
        { "data-alarm": key },
        el("span", {}, `${alarm.when.toLocaleTimeString()} — ${alarm.text}`),
        el("button", { type: "button", onclick: () => acknowledge(key) }, "Acknowledge"),
      ),
    ),
  );
  byId("alarms").hidden = alarms.size === 0;
}

function acknowledge(key) {
  alarms.delete(key);
  rememberAcked([key]);
  renderAlarms();
}

async function poll() {
  try {
    await applyStatus(await get("/api/status"));
  } catch (err) {
    setText("st-conn", `server unreachable`, "state-bad");
  } finally {
    window.setTimeout(poll, POLL_MS);
  }
}

export function initStatus() {
  byId("alarms-ack-all").addEventListener("click", () => {
    rememberAcked([...alarms.keys()]);
    alarms.clear();
    renderAlarms();
  });
  subscribe("streamT", renderRun);
  // the worker's own status (pushed about twice a second) refreshes the loop figures between polls
  subscribe("streamStatus", (worker) => {
    if (state.status && worker.state === "running") renderLoop(worker);
  });
  subscribe("event", (event) => alarmForEvent(event));
  recoverAlarms();
  poll();
}
