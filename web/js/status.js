// Status bar: the rig (kind, port, firmware), connection, loop, rate, and the live run with its
// progress. Everything shown comes from the server: GET /api/status, the worker's own status
// messages on the stream, and the live run (GET /api/runs/{id}).

import { get } from "./api.js";
import { byId, epochMs } from "./dom.js";
import { liveRunId, publish, state, subscribe } from "./state.js";
import { fmt } from "./units.js";

const POLL_MS = 1000;

function setText(id, text, cls = "", title = "") {
  const node = byId(id);
  node.textContent = text;
  node.className = cls;
  if (title) node.title = title;
  else node.removeAttribute("title");
}

/**
 * The rig as "kind · port · fw version": `rig` (the connected RigInfo) while a run is live, else
 * the settings. A simulated rig has no port (its RigInfo.port names the object it simulates).
 */
export function rigText(rig, settings) {
  const kind = rig?.kind ?? (settings?.rig === "sim" ? "simulated" : settings?.rig) ?? "unknown";
  const parts = [kind];
  const port = kind === "simulated" ? "" : rig?.port || settings?.serial_port;
  if (port) parts.push(port);
  if (rig?.firmware_version) parts.push(`fw ${rig.firmware_version}`);
  return parts.join(" · ");
}

function renderRig(status) {
  setText("st-rig", rigText(status.rig ?? null, status.settings ?? {}));
  if (status.worker_alive === false || status.state === "worker-down") {
    setText("st-conn", "worker down", "state-bad");
  } else if (status.rig) {
    setText("st-conn", "connected", "state-ok");
  } else {
    setText("st-conn", "ready", "", "the worker connects to the rig when a run starts");
  }
}

/**
 * The rate as measured: a real-time loop's achieved rate with its p99 jitter and missed
 * deadlines; a run simulated as fast as possible, how many times real time it ran
 * (achieved steps per second over the control rate).
 */
export function rateText(loop, targetHz, realtime) {
  const rate = loop.achieved_rate_hz;
  if (loop.state !== "running" || rate === undefined || rate === null) return "–";
  if (realtime === false && targetHz) return `${fmt(rate / targetHz, 3)}× real time`;
  let text = `${fmt(rate, 3)} Hz`;
  if (loop.jitter_p99_ms !== undefined && loop.jitter_p99_ms !== null) text += ` · p99 ${fmt(loop.jitter_p99_ms, 2)} ms`;
  if (loop.missed_deadlines) text += ` · ${loop.missed_deadlines} missed`;
  return text;
}

function renderLoop(status) {
  const loop = status.loop ?? status;
  const loopState = loop.state ?? status.state ?? "unknown";
  setText("st-loop", loopState, loopState === "running" ? "state-ok" : "");
  const config = state.liveRun?.config;
  const target = config?.rate_hz ?? loop.rate_hz ?? state.status?.settings?.rate_hz;
  const title = target ? `control rate ${fmt(target, 4)} Hz` : "";
  const realtime = config?.realtime ?? loop.realtime;
  setText("st-rate", rateText({ ...loop, state: loopState }, target, realtime), "", title);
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
  // a protocol whose holds wait for the operator has no length known ahead (its duration_s is
  // the most it may take): the clock only, the step beside it (protocolbar.js)
  const waits = run?.config?.protocol?.steps?.some((s) => s.kind === "hold" && s.until_continue);
  const duration = waits ? Number.NaN : Number(run?.config?.duration_s);
  const tS = state.streamT ?? state.status?.loop?.t_s;
  const wallS = run?.started_at ? (Date.now() - epochMs(run.started_at)) / 1e3 : Number.NaN;
  const elapsed = Number.isFinite(tS) ? tS : wallS;
  const clock = Number.isFinite(elapsed) ? `${fmt(elapsed, { decimals: 1 })}${Number.isFinite(duration) ? ` / ${fmt(duration)} s` : " s"}` : "";
  setText("st-run", `#${id} · ${clock}`, "", run?.name ? `run #${id}: ${run.name}` : "");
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
  const now = liveRunId();
  if (now !== before || (now !== null && (!state.liveRun || Number(state.liveRun.id) !== now))) {
    await refreshLiveRun(now, before);
  }
  renderRig(status);
  renderLoop(status);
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

/** A run that just ended (the server freed it: its end is stored): tell the views. */
async function noteEnded(id) {
  try {
    publish("runEnded", await get(`/api/runs/${id}`));
  } catch {
    // the run may have been deleted meanwhile; nothing to report
  }
}

async function poll() {
  try {
    await applyStatus(await get("/api/status"));
  } catch {
    setText("st-conn", "server unreachable", "state-bad");
  } finally {
    window.setTimeout(poll, POLL_MS);
  }
}

export function initStatus() {
  subscribe("streamT", renderRun);
  // the worker's own status (pushed about twice a second) refreshes the loop figures between polls
  subscribe("streamStatus", (worker) => {
    if (state.status && worker.state === "running") renderLoop(worker);
  });
  poll();
}
