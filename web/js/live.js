// Live view: WebSocket /api/stream -> ring buffers -> uPlot charts redrawn once per frame.

import { apiToken } from "./api.js";
import { byId } from "./dom.js";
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

function buildCharts() {
  for (const chart of charts) chart.destroy();
  charts = buildSignalCharts(byId("live-plots"), byId("live-bellow").value);
  dirty = true;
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
  });
  socket.addEventListener("close", () => {
    state.streamConnected = false;
    setStreamState("reconnecting", "state-warn");
    window.setTimeout(connect, retryMs);
    retryMs = Math.min(retryMs * 2, 8000);
  });
}

const VIEW3D_KEY = "antrum.view3d";

/** The viser URL as the browser reaches it (a bind-all address means "this host"). */
function viserUrl(status) {
  const url = status?.viser_url ?? null;
  if (!url) return null;
  const parsed = new URL(url, window.location.href);
  if (["0.0.0.0", "::", "[::]"].includes(parsed.hostname)) parsed.hostname = window.location.hostname;
  return parsed.toString();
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
  buildCharts();
  connect();
  window.requestAnimationFrame(redraw);
}
