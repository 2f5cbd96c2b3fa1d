// Live view: WebSocket /api/stream -> ring buffers -> uPlot charts redrawn once per frame. A
// page opened during or after a run first reads that run's stored last 30 s, so a reload does
// not empty the plots; before any run they show their axes and say so.

import { apiToken, get, query } from "./api.js";
import { byId } from "./dom.js";
import { eventMarks, MARKED_EVENTS } from "./plots.js";
import { SampleRing } from "./ring.js";
import { publish, state, subscribe } from "./state.js";
import { buildSignalCharts, chartData, spreadNote } from "./signals.js";

const WINDOW_S = 30;
const CAPACITY = 32768; // the 30 s window up to a 1 kHz stream (7.9 MB of Float64Array)
const FIELDS = ["ref_m", "admit_ref_m", "disp_m", "force_n", "pressure_pa", "pressure_cmd_pa"];
/** The most samples one answer of GET /api/runs/{id}/samples holds (its MAX_POINTS). */
const MAX_STORED = 10_000;
const LIVE_STATUSES = new Set(["pending", "running"]);
export const NO_RUN_TEXT = "No run yet — start one under Run";
const ring = new SampleRing(CAPACITY, FIELDS);
let ringRunId = null;
let seededRunId = null; // the run whose stored tail the ring was given
let charts = [];
let dirty = false;
let retryMs = 500;
/** Gain and mode changes and protocol steps of the live run, marked on its plots: {runId, events}. */
let changes = { runId: null, events: [] };

function buildCharts() {
  for (const chart of charts) chart.destroy();
  const empty = { emptyText: emptyText(), emptyX: [0, WINDOW_S] };
  charts = buildSignalCharts(byId("live-plots"), byId("live-bellow").value, empty);
  drawMarks();
  dirty = true;
}

function drawMarks() {
  const marks = eventMarks(changes.events);
  for (const chart of charts) chart.setMarks(marks);
}

/** What the plots say while they have no sample to draw. */
function emptyText() {
  return ringRunId === null ? NO_RUN_TEXT : `Run #${ringRunId}: no samples yet`;
}

/** The line under the plots' title: which run they show when none is live. */
function setNote(text) {
  byId("live-note").textContent = text;
}

/** The run's stored samples of its last WINDOW_S seconds (at most one answer's worth). */
async function storedTail(run) {
  const ends = await get(`/api/runs/${run.id}/samples${query({ points: 1 })}&fields=force_n`);
  const tEnd = ends.t_end_s?.at(-1) ?? ends.t_s?.at(-1);
  if (tEnd === undefined) return null;
  const rateHz = Number(run.config?.rate_hz) || 1000;
  const t0 = Math.max(0, tEnd - Math.min(WINDOW_S, MAX_STORED / rateHz));
  const fields = FIELDS.map((f) => `&fields=${f}`).join("");
  return get(`/api/runs/${run.id}/samples${query({ t0, raw: true, points: MAX_STORED })}${fields}`);
}

/** The plots follow `run`: its stored tail once, before what the stream brings of it. */
async function follow(run) {
  const id = Number(run.id);
  if (ringRunId !== id) {
    ring.clear();
    ringRunId = id;
    dirty = true;
  }
  if (seededRunId === id) return;
  seededRunId = id;
  try {
    const body = await storedTail(run);
    if (!body || ringRunId !== id) return;
    ring.prepend(body.t_s ?? [], (i) => Object.fromEntries(FIELDS.map((f) => [f, body[f]?.[i]])));
    dirty = true;
  } catch {
    // the stream's samples of a live run still come; an ended run stays unplotted
  }
}

function endedNote(run) {
  return `Run #${run.id} (${run.status}): its last ${WINDOW_S} s. No run is live.`;
}

/** A page opened with no run live: the plots show the newest run, or say there is none. */
async function showLatest() {
  try {
    const latest = (await get(`/api/runs${query({ limit: 1 })}`)).data?.[0];
    if (!latest || LIVE_STATUSES.has(latest.status) || state.liveRun) return;
    if (ringRunId !== null && ringRunId !== Number(latest.id)) return; // a newer run came
    setNote(endedNote(latest));
    await follow(latest);
  } catch {
    // the plots stay empty with their axes and say so
  }
}

/** A new live run: the changes it already had (a page opened mid-run), then the stream's. */
async function onLiveRun(run) {
  changes = { runId: run ? Number(run.id) : null, events: [] };
  drawMarks();
  if (!run) return;
  setNote("");
  follow(run);
  try {
    const stored = await get(`/api/runs/${run.id}/events`);
    if (changes.runId !== Number(run.id)) return;
    const seen = new Set(changes.events.map((e) => `${e.kind}@${e.t_s}`));
    changes.events = [...stored.filter((e) => !seen.has(`${e.kind}@${e.t_s}`)), ...changes.events];
    drawMarks();
  } catch {
    // the marks of changes from now on still come with the stream
  }
}

function onEvent(event) {
  if (!MARKED_EVENTS.has(event.kind)) return;
  if (changes.runId === null || Number(event.run_id) !== changes.runId) return;
  changes.events.push(event);
  drawMarks();
}

function redraw() {
  window.requestAnimationFrame(redraw);
  if (!dirty || byId("view-dashboard").hidden) return;
  dirty = false;
  const view = ring.window(ring.lastT() - WINDOW_S);
  const text = emptyText();
  for (const chart of charts) {
    const columns = chartData(chart, view);
    chart.setData(columns);
    chart.setNote(spreadNote(chart, columns));
    chart.setEmptyText(text);
  }
  const plots = byId("live-plots");
  plots.dataset.received = String(ring.total);
  plots.dataset.tFirst = view.n ? String(view.t[0]) : "";
  plots.dataset.tLast = view.n ? String(view.t[view.n - 1]) : "";
}

/** One stream "samples" message: t_s [k] and per field [k][5]. */
function onSamples(message) {
  const runId = message.run_id ?? null;
  if (runId !== ringRunId) {
    ring.clear();
    ringRunId = runId;
    setNote(""); // a new run's samples: not the ended run the note named
  }
  const times = message.t_s ?? [];
  for (let i = 0; i < times.length; i += 1) {
    const values = {};
    for (const field of FIELDS) values[field] = message[field]?.[i];
    ring.push(times[i], values);
  }
  if (times.length) {
    state.streamT = times[times.length - 1];
    publish("streamT", state.streamT);
    dirty = true;
  }
}

function streamUrl() {
  const scheme = window.location.protocol === "https:" ? "wss" : "ws";
  return `${scheme}://${window.location.host}/api/stream${apiToken() ? `?token=${encodeURIComponent(apiToken())}` : ""}`;
}

function setStreamState(text, cls) {
  const node = byId("st-stream");
  node.textContent = text;
  node.className = cls;
}

function connect() {
  const socket = new WebSocket(streamUrl());
  socket.addEventListener("open", () => {
    retryMs = 500;
    state.streamConnected = true;
    setStreamState("live", "state-ok");
  });
  socket.addEventListener("message", (msg) => {
    let message;
    try {
      message = JSON.parse(msg.data);
    } catch {
      return;
    }
    if (message.type === "samples") onSamples(message);
    else if (message.type === "event") publish("event", message);
    else if (message.type === "status") publish("streamStatus", message);
    else if (message.type === "run") publish("runMessage", message);
    else if (message.type === "alarms") publish("alarmsChanged", message);
  });
  socket.addEventListener("close", () => {
    state.streamConnected = false;
    setStreamState("reconnecting", "state-warn");
    window.setTimeout(connect, retryMs);
    retryMs = Math.min(retryMs * 2, 8000);
  });
}

export function initLive() {
  byId("window-s").textContent = String(WINDOW_S);
  byId("live-bellow").addEventListener("change", buildCharts);
  subscribe("route", (view) => {
    if (view === "dashboard") dirty = true;
  });
  subscribe("liveRun", onLiveRun);
  subscribe("runEnded", (run) => {
    if (Number(run.id) === ringRunId) setNote(endedNote(run));
  });
  subscribe("event", onEvent);
  buildCharts();
  connect();
  showLatest();
  window.requestAnimationFrame(redraw);
}
