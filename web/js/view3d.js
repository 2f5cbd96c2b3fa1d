// The 3D view: viser's client in an iframe on another site than the page (its own process),
// hidden on request (remembered in this browser), and covered while its client starts.

import { byId } from "./dom.js";
import { state, subscribe } from "./state.js";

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
 * How long the view stays covered as it starts (ms): VIEW_START_MS from its frame's load, and
 * at least VIEW_SIGHT_MS of that in sight. viser's client shows a "Software WebGL rendering
 * detected" notice over the scene's top-left corner as it starts, and hides it when it applies
 * the view's first messages (the server sends the removal as each client connects:
 * backend/view/ring_view.py), which it does in a drawn frame; a frame out of sight draws none
 * and keeps the notice until it is scrolled to. The page cannot see inside the frame (another
 * site), so it covers the start for as long as that took here with software rendering: 0.7 to
 * 1.7 s after the frame's load on a running server, 3.7 to 5.7 s on one whose worker was
 * starting; a frame that had loaded out of sight lost it within a second in sight.
 */
export const VIEW_START_MS = 6500;
export const VIEW_SIGHT_MS = 1500;

/** The frame's state for the page and its tests: "starting" (covered), "shown" or "off". */
function setFrameState(frame, value) {
  frame.dataset.state = value;
  byId("view3d-starting").hidden = value !== "starting";
}

let inSight = false;
let uncover = null; // the start being covered: {url, loadedAt (ms, null before its load), timer}

/** (Re)count the cover's time left while the loaded frame is in sight; stop when it leaves. */
function countdown(frame) {
  const start = uncover;
  if (start === null || start.loadedAt === null) return;
  window.clearTimeout(start.timer);
  start.timer = null;
  if (!inSight) return;
  const left = Math.max(VIEW_SIGHT_MS, VIEW_START_MS - (performance.now() - start.loadedAt));
  start.timer = window.setTimeout(() => {
    if (uncover !== start || frame.getAttribute("src") !== start.url) return;
    uncover = null;
    setFrameState(frame, "shown");
  }, left);
}

const sight = new IntersectionObserver((entries) => {
  for (const entry of entries) {
    inSight = entry.isIntersecting;
    countdown(entry.target);
  }
});

/** A new address for the frame: it loads under the cover (see VIEW_START_MS). */
function loadFrame(frame, url) {
  if (uncover) window.clearTimeout(uncover.timer);
  uncover = { url, loadedAt: null, timer: null };
  setFrameState(frame, "starting");
  frame.setAttribute("src", url);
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
    if (uncover) window.clearTimeout(uncover.timer);
    uncover = null;
    setFrameState(frame, "off");
    return;
  }
  if (frame.getAttribute("src") !== url) loadFrame(frame, url);
  frame.hidden = false;
  placeholder.hidden = true;
}

export function initView3d() {
  const frame = byId("view3d");
  frame.addEventListener("load", () => {
    if (!uncover || frame.getAttribute("src") !== uncover.url) return;
    uncover.loadedAt = performance.now();
    countdown(frame);
  });
  sight.observe(frame);
  subscribe("status", updateViewer);
  byId("view3d-toggle").addEventListener("change", (event) => {
    window.localStorage.setItem(VIEW3D_KEY, event.target.checked ? "on" : "off");
    updateViewer(state.status);
  });
}
