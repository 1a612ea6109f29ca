// @ts-check
// "Results" card of the dashboard: what each finished step produced, as the server
// reports it (the snapshot's `results`, and the events that end a step). Rendered
// generically: every scalar field with its unit from the name (`_rad`, `_s`, `_nm` ...),
// per-channel arrays as lists, figure routes as links that open in a new tab. The page
// computes nothing of its own.

import { el } from "./api.js";

// Events that end a step and carry its result (the payload, or its `result` field).
/** @type {Record<string, string>} */
const RESULT_EVENTS = {
  signal_check_done: "Signal check",
  calibration_done: "Calibration",
  acquisition_end: "Training data",
  training_done: "Training",
  block_segment_end: "Block",
  block_end: "Block",
  report_done: "Report",
};
const SKIP = new Set(["kind", "t_s", "session_id", "plan", "trial_index"]);
/** @type {[string, string][]} suffix, unit */
const UNITS = [["_rad_s", "rad/s"], ["_rad", "rad"], ["_deg", "°"], ["_nm", "N·m"], ["_s", "s"], ["_hz", "Hz"], ["_bits", "bits"], ["_percent", "%"]];

/** @type {Map<string, {title: string, data: Record<string, any>}>} */
const results = new Map();

export function resetResults() {
  results.clear();
  render();
}

/** @param {string} k */
function label(k) {
  for (const [suffix, unit] of UNITS) if (k.endsWith(suffix)) return `${k.slice(0, -suffix.length).replaceAll("_", " ")} [${unit}]`;
  return k.replaceAll("_", " ");
}

/** @param {any} v @returns {string} */
function fmt(v) {
  if (typeof v === "number") return Number.isInteger(v) ? String(v) : v.toPrecision(3);
  if (typeof v === "boolean") return v ? "yes" : "no";
  if (Array.isArray(v)) return v.map((/** @type {unknown} */ x, i) => `ch${i + 1} ${fmt(x)}`).join(" · ");
  return String(v);
}

/** @param {string} k @param {any} v */
function isLink(k, v) {
  return typeof v === "string" && v.startsWith("/") && (/figure|report|url|route/.test(k) || /\.(png|svg|html)$/.test(v));
}

/** @param {Record<string, any>} data @returns {HTMLElement} */
function table(data) {
  const dl = el("dl", { class: "kv" });
  for (const [k, v] of Object.entries(data)) {
    if (SKIP.has(k) || v === null || v === undefined) continue;
    if (isLink(k, v)) {
      dl.append(el("dt", { text: label(k) }), el("dd", {}, el("a", { href: v, target: "_blank", rel: "noopener", text: "open in a new tab", "data-result-link": k })));
    } else if (typeof v === "object" && !Array.isArray(v)) {
      // One level of nesting (per-channel maxima, thresholds): flattened.
      for (const [k2, v2] of Object.entries(v)) {
        if (v2 === null || (typeof v2 === "object" && !Array.isArray(v2))) continue;
        dl.append(el("dt", { text: `${label(k)} · ${label(k2)}` }), el("dd", { text: fmt(v2) }));
      }
    } else {
      dl.append(el("dt", { text: label(k) }), el("dd", { text: fmt(v) }));
    }
  }
  return dl;
}

function render() {
  const box = document.getElementById("results");
  if (!box) return;
  box.replaceChildren(...[...results.entries()].map(([key, r]) =>
    el("section", { class: "result", "data-result": key }, el("h3", { text: r.title }), table(r.data))));
  const empty = document.getElementById("results-empty");
  if (empty) empty.hidden = results.size > 0;
}

/** @param {string} key @param {string} title @param {Record<string, any>} data */
export function setResult(key, title, data) {
  results.set(key, { title, data });
  render();
}

/** The snapshot's results: {key: {title?, ...fields}} or a list of {key, title, ...}.
 * @param {any} r */
export function renderResults(r) {
  if (Array.isArray(r)) {
    for (const x of r) if (x && x.key) results.set(String(x.key), { title: x.title || String(x.key), data: x });
  } else if (r && typeof r === "object") {
    for (const [k, v] of Object.entries(r)) if (v && typeof v === "object") results.set(k, { title: v.title || label(k), data: v });
  }
  render();
}

/** @param {any} e an event */
export function onResultEvent(e) {
  if (!e || !(e.kind in RESULT_EVENTS)) return;
  const data = e.result && typeof e.result === "object" ? e.result : e;
  let title = RESULT_EVENTS[e.kind];
  let key = e.kind.replace(/_(done|end)$/, "");
  if (e.method) { title += ` ${e.method}`; key += `-${e.method}`; }
  if (e.block_index != null) { title += ` ${e.block_index + 1}${e.block_name ? ` · ${e.block_name}` : ""}`; key = `block-${e.block_index}`; }
  const { block_name: _n, method: _m, block_kind: _k, ...rest } = data;
  setResult(key, title, rest);
}
