// The experimenters' pages talk to the JSON API with the session cookie; every
// state-changing request echoes the CSRF token (the readable gw_csrf cookie).

export class ApiError extends Error {
  constructor(status, detail) {
    super(typeof detail === "object" && detail && detail.message ? detail.message : JSON.stringify(detail));
    this.status = status;
    this.detail = detail;
  }
}

function csrfToken() {
  const found = document.cookie.split("; ").find((part) => part.startsWith("gw_csrf="));
  return found ? decodeURIComponent(found.slice("gw_csrf=".length)) : "";
}

export async function api(method, path, body) {
  const headers = { Accept: "application/json" };
  if (method !== "GET") headers["X-CSRF-Token"] = csrfToken();
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const response = await fetch(path, {
    method,
    headers,
    credentials: "same-origin",
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  if (response.status === 401 && !path.startsWith("/api/auth/login")) {
    window.location.href = "/login?next=" + encodeURIComponent(window.location.hash);
    throw new ApiError(401, "not signed in");
  }
  const text = await response.text();
  const data = text ? JSON.parse(text) : null;
  if (!response.ok) throw new ApiError(response.status, data && data.detail !== undefined ? data.detail : data);
  return data;
}

export const get = (path) => api("GET", path);
export const post = (path, body) => api("POST", path, body);
export const put = (path, body) => api("PUT", path, body);
export const patch = (path, body) => api("PATCH", path, body);
export const del = (path) => api("DELETE", path);

/** A DOM element: h("td", {class: "num"}, "3"); strings become text nodes (no HTML). */
export function h(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === undefined || value === null || value === false) continue;
    if (key.startsWith("on")) node.addEventListener(key.slice(2), value);
    else if (key === "class") node.className = value;
    else if (key === "style") node.style.cssText = value; // CSSOM: allowed by the CSP, an attribute is not
    else node.setAttribute(key, value === true ? "" : value);
  }
  for (const child of children.flat()) {
    if (child === null || child === undefined || child === false) continue;
    node.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return node;
}

export function table(headers, rows) {
  return h("table", {},
    h("thead", {}, h("tr", {}, headers.map((name) => h("th", {}, name)))),
    h("tbody", {}, rows.map((cells) => h("tr", {}, cells.map((c) => (c instanceof Node && c.tagName === "TD" ? c : h("td", {}, c)))))));
}

export const num = (value, digits = 3) =>
  value === null || value === undefined ? "–" : typeof value === "number" ? Number(value.toFixed(digits)).toString() : String(value);

export function pill(text) {
  return h("span", { class: `pill ${String(text).replace(/\s+/g, "-")}` }, text);
}

export function meter(fraction) {
  const bar = h("div", { style: `width: ${Math.round(100 * Math.max(0, Math.min(1, fraction || 0)))}%` });
  return h("span", { class: "meter", role: "progressbar", "aria-valuenow": String(fraction || 0) }, bar);
}

export function errorText(error) {
  return error instanceof ApiError ? `${error.status}: ${error.message}` : String(error);
}
