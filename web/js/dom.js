// Small DOM helpers shared by every view (no framework: plain elements and events).

/** The element with that id; throws so a typo in an id fails loudly instead of silently. */
export function byId(id) {
  const node = document.getElementById(id);
  if (!node) throw new Error(`no element #${id}`);
  return node;
}

/** Create an element: el("td", {class: "num"}, "1.23"). Attributes starting with "on" are listeners. */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (value === undefined || value === null || value === false) continue;
    if (key.startsWith("on") && typeof value === "function") {
      node.addEventListener(key.slice(2), value);
    } else if (key === "class") {
      node.className = value;
    } else {
      node.setAttribute(key, value === true ? "" : String(value));
    }
  }
  for (const child of children.flat()) {
    if (child === undefined || child === null) continue;
    node.append(child instanceof Node ? child : String(child));
  }
  return node;
}

/** Show a message in a status element; kind is "ok", "error" or "" (neutral). */
export function say(node, text, kind = "") {
  node.textContent = text;
  node.classList.toggle("error", kind === "error");
  node.classList.toggle("ok", kind === "ok");
}

/**
 * Run an async action for a button: disabled and marked pending while it runs, re-enabled after,
 * the error (if any) shown in `messageNode`. The page never blocks: this awaits, it never spins.
 */
export async function withPending(button, messageNode, action) {
  if (button.disabled) return undefined;
  button.disabled = true;
  button.classList.add("pending");
  button.setAttribute("aria-busy", "true");
  try {
    return await action();
  } catch (err) {
    if (messageNode) say(messageNode, err.message || String(err), "error");
    return undefined;
  } finally {
    button.disabled = false;
    button.classList.remove("pending");
    button.removeAttribute("aria-busy");
  }
}

/** A local date-time string for an ISO timestamp from the API (assumed UTC when unzoned). */
export function formatTime(iso) {
  if (!iso) return "";
  const zoned = /[zZ]|[+-]\d\d:?\d\d$/.test(iso) ? iso : `${iso}Z`;
  const date = new Date(zoned);
  return Number.isNaN(date.getTime()) ? iso : date.toLocaleString();
}

/** Parse an ISO timestamp from the API to epoch milliseconds (NaN when absent). */
export function epochMs(iso) {
  if (!iso) return Number.NaN;
  const zoned = /[zZ]|[+-]\d\d:?\d\d$/.test(iso) ? iso : `${iso}Z`;
  return new Date(zoned).getTime();
}
