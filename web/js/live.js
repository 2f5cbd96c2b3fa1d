// Live view: WebSocket /api/stream -> ring buffers -> uPlot charts redrawn once per frame.

import { apiToken, get } from "./api.js";
import { byId } from "./dom.js";
import { eventMarks } from "./plots.js";
import { SampleRing } from "./ring.js";
import { publish, state, subscribe } from "./state.js";
import { buildSignalCharts, chartData } from "./signals.js";

const WINDOW_S = 30;
const CAPACITY = 32768; // the 30 s window up to a 1 kHz stream (7.9 MB of Float64Array)
const FIELDS = ["ref_m", "admit_ref_m", "disp_m", "force_n", "pressure_pa", "pressure_cmd_pa"];
const ring = new SampleRing(CAPACITY, FIELDS);
let ringRunId = null;
let charts = [];
let dirty = false;
let retryMs = 500;
/** Gain and mode changes of the live run, marked on its plots: {runId, events}. */
let changes = { runId: null, events: [] };

function buildCharts() {
  for (const chart of charts) chart.destroy();
  charts = buildSignalCharts(byId("live-plots"), byId("live-bellow").value);
  drawMarks();
  dirty = true;
}

function drawMarks() {
  const marks = eventMarks(changes.events);
  for (const chart of charts) chart.setMarks(marks);
}

/** A new live run: the changes it already had (a page opened mid-run), then the stream's. */
async function onLiveRun(run) {
  changes = { runId: run ? Number(run.id) : null, events: [] };
  drawMarks();
  if (!run) return;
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
  if (event.kind !== "gains" && event.kind !== "mode") return;
  if (changes.runId === null || Number(event.run_id) !== changes.runId) return;
  changes.events.push(event);
  drawMarks();
}

function redraw() {
  window.requestAnimationFrame(redraw);
  if (!dirty || byId("view-dashboard").hidden) return;
  dirty = false;
  const view = ring.window(ring.lastT() - WINDOW_S);
  for (const chart of charts) chart.setData(chartData(chart, view));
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

const VIEW3D_KEY = "antrum.view3d";
/**
 * The view's pixel ratio when WebGL renders in software: 0.75, a little over half the pixels of
 * full resolution to fill. Measured with the responsiveness test on the shared 2-core machine
 * (tests/e2e/test_e2e_layout.py, two runs each, load ~10): at 1 the page's lag p95 was 58 and
 * 85 ms (over the 50 ms limit), at 0.75 25 and 29 ms, at 0.5 (blurry) 23 and 37 ms.
 */
const SOFTWARE_DPR = 0.75;

/** Whether this browser's WebGL renders on the CPU (SwiftShader, llvmpipe, ...). */
export function softwareWebgl() {
  const gl = document.createElement("canvas").getContext("webgl");
  if (!gl) return true;
  const info = gl.getExtension("WEBGL_debug_renderer_info");
  const renderer = String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
  gl.getExtension("WEBGL_lose_context")?.loseContext();
  return /swiftshader|llvmpipe|softpipe|software|basic render/i.test(renderer);
}

let software = null;

/**
 * The viser URL as the browser reaches it (a bind-all address means "this host"), on another
 * site than the page where it can be (otherSite); in software rendering with viser's own
 * fixedDpr parameter, so each frame costs about half the pixels (the view also sends at most
 * two frames a second: backend/view/ring_view.py).
 */
function viserUrl(status) {
  const url = status?.viser_url ?? null;
  if (!url) return null;
  const parsed = new URL(url, window.location.href);
  if (["0.0.0.0", "::", "[::]"].includes(parsed.hostname)) parsed.hostname = window.location.hostname;
  if (software === null) software = softwareWebgl();
  if (software) parsed.searchParams.set("fixedDpr", String(SOFTWARE_DPR));
  parsed.hostname = otherSite(parsed.hostname, window.location.hostname);
  return parsed.toString();
}

/**
 * The view's host name as another site than the page's when both are this machine's loopback
 * (127.0.0.1 and localhost are two sites; ports do not count): the browser then runs the view
 * in a process of its own (site isolation), so its rendering never holds up the page's main
 * thread, the e-stop button's included. Any other host stays as it is (same process; the view
 * still limits its frame rate).
 */
export function otherSite(viewHost, pageHost) {
  const loopback = ["127.0.0.1", "localhost"];
  if (!loopback.includes(viewHost) || !loopback.includes(pageHost)) return viewHost;
  return pageHost === "localhost" ? "127.0.0.1" : "localhost";
}

/**
 * The viser view in an iframe, from GET /api/status's viser_url; a placeholder without it, or
 * when the operator hid it (remembered in this browser; a hidden view stops rendering).
 */
function updateViewer(status) {
  const frame = byId("view3d");
  const placeholder = byId("view3d-placeholder");
  const url = viserUrl(status);
  const shown = window.localStorage.getItem(VIEW3D_KEY) !== "off";
  byId("view3d-toggle").checked = shown;
  if (!url || !shown) {
    frame.hidden = true;
    placeholder.hidden = false;
    placeholder.textContent = url ? "3D view hidden." : "3D view not available (the server runs without viser).";
    if (frame.getAttribute("src")) frame.removeAttribute("src");
    return;
  }
  if (frame.getAttribute("src") !== url) frame.setAttribute("src", url);
  frame.hidden = false;
  placeholder.hidden = true;
}

export function initLive() {
  byId("window-s").textContent = String(WINDOW_S);
  byId("live-bellow").addEventListener("change", buildCharts);
  subscribe("status", updateViewer);
  byId("view3d-toggle").addEventListener("change", (event) => {
    window.localStorage.setItem(VIEW3D_KEY, event.target.checked ? "on" : "off");
    updateViewer(state.status);
  });
  subscribe("route", (view) => {
    if (view === "dashboard") dirty = true;
  });
  subscribe("liveRun", onLiveRun);
  subscribe("event", onEvent);
  buildCharts();
  connect();
  window.requestAnimationFrame(redraw);
}
