// The page's shared state and a tiny publish/subscribe bus between the views.

const listeners = new Map();

export const state = {
  status: null, // last GET /api/status (or stream status message)
  liveRun: null, // the run being executed (GET /api/runs/{id}), null when idle
  streamConnected: false,
  streamT: null, // run time (s) of the newest streamed sample
};

/** Call `handler(payload)` on every `publish(topic, payload)`. */
export function subscribe(topic, handler) {
  if (!listeners.has(topic)) listeners.set(topic, new Set());
  listeners.get(topic).add(handler);
}

export function publish(topic, payload) {
  for (const handler of listeners.get(topic) ?? []) {
    try {
      handler(payload);
    } catch (err) {
      // one broken view must not stop the others; report it where a developer will look
      console.warn(`handler for ${topic} failed:`, err);
    }
  }
}

/** The id of the live run from GET /api/status's live_run_id (null when idle or unknown). */
export function liveRunId() {
  const id = state.status?.live_run_id;
  return id === undefined || id === null ? null : Number(id);
}
