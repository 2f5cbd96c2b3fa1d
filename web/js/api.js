// The REST client: same origin, JSON in and out, errors carry the server's own message.

const TOKEN_KEY = "antrum.apiToken";

export class ApiError extends Error {
  constructor(status, message, body) {
    super(message);
    this.name = "ApiError";
    this.status = status;
    this.body = body;
  }
}

/** The bearer token for a server started with ANTRUM_API_TOKEN (kept in this browser only). */
export function apiToken() {
  return window.localStorage.getItem(TOKEN_KEY) || "";
}

export function setApiToken(token) {
  if (token) window.localStorage.setItem(TOKEN_KEY, token);
  else window.localStorage.removeItem(TOKEN_KEY);
}

/**
 * The human message of an error body: {"detail": "text"} for 4xx and 5xx other than 422, and for
 * every 422 (backend.api.errors) {"detail": [{"loc": ["body", "field"], "msg": "...", "type"}]}.
 */
const WHERE = new Set(["body", "query", "path"]);

export function errorText(status, body) {
  const detail = body && typeof body === "object" ? body.detail : body;
  if (typeof detail === "string" && detail) return `${status}: ${detail}`;
  if (Array.isArray(detail)) {
    const parts = detail.map((item) => {
      const loc = Array.isArray(item.loc) ? item.loc.filter((p) => !WHERE.has(p)).join(".") : "";
      return loc ? `${loc}: ${item.msg}` : String(item.msg ?? JSON.stringify(item));
    });
    return `${status}: ${parts.join("; ")}`;
  }
  if (detail && typeof detail === "object") return `${status}: ${JSON.stringify(detail)}`;
  return `${status}: request failed`;
}

/** One request. `body` is JSON unless it is FormData (multipart upload). */
export async function request(method, path, body) {
  const headers = { Accept: "application/json" };
  const token = apiToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  const init = { method, headers };
  if (body instanceof FormData) {
    init.body = body;
  } else if (body !== undefined) {
    headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(path, init);
  } catch (err) {
    throw new ApiError(0, `server unreachable (${err.message})`, null);
  }
  const text = await response.text();
  let parsed = null;
  if (text) {
    try {
      parsed = JSON.parse(text);
    } catch {
      parsed = text;
    }
  }
  if (!response.ok) {
    const message = response.status === 401
      ? `${errorText(401, parsed)} (set the API token under the Runs tab)`
      : errorText(response.status, parsed);
    throw new ApiError(response.status, message, parsed);
  }
  return parsed;
}

export const get = (path) => request("GET", path);
export const post = (path, body) => request("POST", path, body ?? {});
export const put = (path, body) => request("PUT", path, body);
export const del = (path) => request("DELETE", path);

/** A query string from an object, skipping empty values. */
export function query(params) {
  const search = new URLSearchParams();
  for (const [key, value] of Object.entries(params)) {
    if (value !== undefined && value !== null && value !== "") search.set(key, String(value));
  }
  const text = search.toString();
  return text ? `?${text}` : "";
}
