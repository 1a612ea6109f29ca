// @ts-check
// JSON requests to the server with the session's CSRF token (from <meta name="csrf-token">),
// and the pages' small DOM helpers.

/**
 * A refused request: the server's message, with the HTTP status and the JSON body.
 * @typedef {Error & {status?: number, body?: any}} HttpError
 */

function csrfToken() {
  const m = document.querySelector('meta[name="csrf-token"]');
  return m instanceof HTMLMetaElement ? m.content : "";
}

/** @param {Response} resp @returns {Promise<any>} the JSON body (null if none) */
async function handle(resp) {
  let body = null;
  const type = resp.headers.get("content-type") || "";
  if (type.includes("application/json")) body = await resp.json();
  if (resp.status === 401) {
    location.href = `/login?next=${encodeURIComponent(location.pathname)}`;
    throw new Error("logged out");
  }
  if (!resp.ok) {
    const detail = body && (body.detail || body.message);
    const text = Array.isArray(detail)
      ? detail.map((/** @type {{loc?: unknown[], msg: string}} */ d) => `${(d.loc || []).slice(1).join(".")}: ${d.msg}`).join("; ")
      : detail || `${resp.status} ${resp.statusText}`;
    const err = /** @type {HttpError} */ (new Error(text));
    err.status = resp.status;
    err.body = body;
    throw err;
  }
  return body;
}

/** @param {string} url @returns {Promise<any>} */
export async function getJSON(url) {
  return handle(await fetch(url, { credentials: "same-origin", headers: { Accept: "application/json" } }));
}

/** @param {string} url @param {unknown} [body] @returns {Promise<any>} */
export async function postJSON(url, body = {}) {
  return handle(
    await fetch(url, {
      method: "POST",
      credentials: "same-origin",
      headers: {
        "Content-Type": "application/json",
        Accept: "application/json",
        "X-CSRF-Token": csrfToken(),
      },
      body: JSON.stringify(body),
    }),
  );
}

/** What a failed request or command threw, as text for the page.
 * @param {unknown} e @returns {string} */
export function errorText(e) {
  return e instanceof Error ? e.message : String(e);
}

/**
 * The element with this id, as a `kind` (HTMLElement, HTMLInputElement, ...). The
 * page's template has it: a missing one, or one of another kind, is a bug, named here.
 * Elements a page may lack are looked up with document.getElementById.
 * @template {Element} T
 * @param {string} id
 * @param {new (...args: any[]) => T} kind
 * @returns {T}
 */
export function byId(id, kind) {
  const e = document.getElementById(id);
  if (!(e instanceof kind)) throw new TypeError(`#${id}: not a ${kind.name} (${e ? e.tagName : "missing"})`);
  return e;
}

/**
 * The first element under `root` matching `selector`, as a `kind` (as byId).
 * @template {Element} T
 * @param {ParentNode} root
 * @param {string} selector
 * @param {new (...args: any[]) => T} kind
 * @returns {T}
 */
export function query(root, selector, kind) {
  const e = root.querySelector(selector);
  if (!(e instanceof kind)) throw new TypeError(`${selector}: not a ${kind.name} (${e ? e.tagName : "missing"})`);
  return e;
}

/**
 * Tiny element helper: el("td", {class: "num"}, "12"). Attributes: `class`, `text`
 * (textContent), `on<event>` (a listener), true (present), false/null/undefined (absent).
 * @template {keyof HTMLElementTagNameMap} K
 * @param {K} tag
 * @param {Record<string, unknown>} [attrs]
 * @param {...(Node | string | number | null | undefined)} children
 * @returns {HTMLElementTagNameMap[K]}
 */
export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "class") e.className = String(v);
    else if (k === "text") e.textContent = String(v);
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), /** @type {EventListener} */ (v));
    else if (v === true) e.setAttribute(k, "");
    else e.setAttribute(k, String(v));
  }
  for (const c of children) {
    if (c === null || c === undefined) continue;
    e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return e;
}

/** @param {unknown} v @param {number} [digits] */
export function fmtNum(v, digits = 1) {
  return typeof v === "number" && Number.isFinite(v) ? v.toFixed(digits) : "—";
}

/** m:ss.s of a session time. @param {unknown} s [s] */
export function fmtTime(s) {
  if (typeof s !== "number" || !Number.isFinite(s)) return "";
  const m = Math.floor(s / 60);
  const r = s - m * 60;
  return `${m}:${r.toFixed(1).padStart(4, "0")}`;
}
