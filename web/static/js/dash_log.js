// @ts-check
// The dashboard's event log, for a person: events in session-time order (oldest first),
// grouped by the part of the session they belong to (session, signal check, calibration,
// training data, training, block N); faults are collapsed: consecutive reports of one
// kind are one row with their count, and a summary above the log lists every fault kind
// once with its exact count and a one-line explanation. A filter shows all, events only
// or faults only, and a search box narrows by text.
//
// Fault events are the runtime's {kind: "fault", fault, message, count, since_last}
// plus events named *_failed, source_stalled and source_lost.

import { byId, el, fmtTime, query } from "./api.js";
import { $ } from "./dash_common.js";

const MAX_EVENTS = 600;
// Events that say nothing to a clinician on their own (their effect is shown elsewhere).
const QUIET = new Set(["activity_end"]);

/** One line per fault kind: what happened and what it means for the data.
 * @type {Record<string, string>} */
const EXPLAIN = {
  catchup_limited: "The 1 kHz loop fell behind real time (busy machine) and skipped ahead; those steps' timing is approximate.",
  controller: "The intent model or controller raised an error; the plant held its last signals.",
  features: "EMG features could not be computed for some samples.",
  source: "The EMG source reported a problem (see the message).",
  source_stalled: "The EMG source sent no samples for a while: check the armband, cable or the participant's page.",
  source_lost: "The EMG source stopped: no samples arrived (for mouse control: the participant's page sent nothing).",
  storage: "Data could not be written to the session folder: check the disk.",
  storage_queue_full: "The storage writer fell behind; samples waited in memory.",
  tick: "One loop tick raised an error; the loop went on.",
  activity: "The running step raised an error.",
  calibration_failed: "The calibration could not compute the EMG maxima (see the message).",
  training_failed: "Training stopped with an error; no model was stored.",
};

/** @typedef {import("./messages.js").LiveEvent} Ev */
/** @type {Ev[]} */
let events = [];
/** @type {Map<string, {count: number, last_t: number | null, message: string}>} */
const faults = new Map();
let scheduled = false;

/** @param {Ev} e */
export function isFault(e) {
  return e.kind === "fault" || e.kind.endsWith("_failed") || e.kind === "source_stalled" || e.kind === "source_lost";
}
/** @param {Ev} e */
function faultKind(e) {
  return e.kind === "fault" ? String(e.fault || "fault") : e.kind;
}
/** @param {string} kind */
export function explain(kind) {
  return EXPLAIN[kind] || `An internal fault (${kind.replaceAll("_", " ")}); the server log has the details.`;
}

/** Which part of the session an event belongs to. @param {Ev} e */
function groupOf(e) {
  const k = e.kind;
  if (e.block_index != null) return `Block ${e.block_index + 1}${e.block_name ? ` · ${e.block_name}` : ""}`;
  if (k.startsWith("signal_check")) return "Signal check";
  if (k.startsWith("calibration") || k.startsWith("contraction")) return "Calibration";
  if (k.startsWith("acquisition") || k.startsWith("rep_")) return "Training data";
  if (k.startsWith("training")) return `Training${e.method ? " " + e.method : ""}`;
  if (k.startsWith("report")) return "Report";
  return "Session";
}

/** A short description: block/trial in words, then the scalar fields. @param {Ev} e */
function describe(e) {
  if (e.kind === "fault") return e.message || "";
  const skip = new Set(["kind", "t_s", "session_id", "block_index", "trial_index", "plan", "block_name", "fault"]);
  const parts = [];
  if (e.trial_index != null) parts.push(`trial ${e.trial_index + 1}`);
  for (const [k, v] of Object.entries(e)) {
    if (skip.has(k) || v === null || v === undefined || typeof v === "object") continue;
    parts.push(`${k.replaceAll("_", " ")} ${typeof v === "number" ? +v.toFixed(3) : v}`);
  }
  return parts.join(" · ");
}

/** Start over (a snapshot): fault counts from the server's exact per-kind counters.
 * @param {Record<string, number> | undefined} counts */
export function resetLog(counts) {
  events = [];
  faults.clear();
  if (counts && typeof counts === "object") {
    for (const [k, n] of Object.entries(counts)) if (+n > 0) faults.set(k, { count: +n, last_t: null, message: "" });
  }
  schedule();
}

/** @param {Ev} e */
export function logEvent(e) {
  if (!e || typeof e.kind !== "string" || QUIET.has(e.kind)) return;
  const t = typeof e.t_s === "number" ? e.t_s : events.length ? events[events.length - 1].t_s ?? 0 : 0;
  /** @type {Ev} */
  const ev = { ...e, t_s: t };
  // Sorted insert (events can arrive out of order: snapshot, reconnect, several sources).
  let i = events.length;
  while (i > 0 && (events[i - 1].t_s ?? 0) > t) i--;
  const dup = events[i - 1];
  if (dup && dup.t_s === t && dup.kind === ev.kind && describe(dup) === describe(ev)) return;
  events.splice(i, 0, ev);
  if (events.length > MAX_EVENTS) events.splice(0, events.length - MAX_EVENTS);
  if (isFault(ev)) {
    const k = faultKind(ev);
    const f = faults.get(k) || { count: 0, last_t: null, message: "" };
    f.count = ev.kind === "fault" && typeof ev.count === "number" ? Math.max(f.count, ev.count) : f.count + 1;
    f.last_t = t;
    f.message = ev.message || ev.reason || ev.error || f.message;
    faults.set(k, f);
  }
  schedule();
}

function schedule() {
  if (scheduled) return;
  scheduled = true;
  requestAnimationFrame(render);
}

function render() {
  scheduled = false;
  const total = [...faults.values()].reduce((a, f) => a + f.count, 0);
  const fc = $("fault-count");
  fc.textContent = total ? `${total} fault${total === 1 ? "" : "s"} · ${faults.size} kind${faults.size === 1 ? "" : "s"}` : "no faults";
  fc.className = `pill ${total ? "bad" : "plain"}`;
  const sum = $("fault-summary");
  sum.replaceChildren(...[...faults.entries()].sort((a, b) => b[1].count - a[1].count).map(([k, f]) =>
    el("li", { class: "fault", "data-fault": k },
      el("span", { class: "k", text: k.replaceAll("_", " ") }),
      el("span", { class: "n", text: `×${f.count}` }),
      el("span", { class: "d", text: explain(k), title: f.message || explain(k) }))));
  sum.hidden = faults.size === 0;

  const filter = byId("log-filter", HTMLSelectElement).value;
  const needle = byId("log-search", HTMLInputElement).value.trim().toLowerCase();
  const log = $("log");
  const box = log.parentElement;
  const atBottom = !box || box.scrollHeight - box.scrollTop - box.clientHeight < 30;
  const items = [];
  let group = "";
  /** @type {{li: HTMLElement, kind: string, n: number} | null} */
  let last = null;
  for (const e of events) {
    const fault = isFault(e);
    if ((filter === "events" && fault) || (filter === "faults" && !fault)) continue;
    const text = describe(e);
    if (needle && !`${e.kind} ${text}`.toLowerCase().includes(needle)) continue;
    const g = groupOf(e);
    if (g !== group) {
      group = g;
      last = null;
      items.push(el("li", { class: "group", text: `${g} · ${fmtTime(e.t_s)}` }));
    }
    const kind = fault ? faultKind(e) : "";
    if (fault && last && last.kind === kind) {
      // Collapse consecutive reports of one fault kind into one row with the count.
      last.n += e.kind === "fault" ? +e.since_last || 1 : 1;
      query(last.li, ".n", HTMLElement).textContent = `×${last.n}`;
      continue;
    }
    /** @type {HTMLLIElement} */
    const li = el("li", { class: fault ? "fault" : "", "data-kind": e.kind, "data-t": e.t_s },
      el("span", { class: "t", text: fmtTime(e.t_s) }),
      el("span", { class: "k", text: (fault ? kind : e.kind).replaceAll("_", " ") }),
      fault ? el("span", { class: "n", text: `×${e.kind === "fault" ? +e.since_last || 1 : 1}` }) : null,
      el("span", { class: "d", text: fault ? explain(kind) : text, title: text }));
    items.push(li);
    last = fault ? { li, kind, n: e.kind === "fault" ? +e.since_last || 1 : 1 } : null;
  }
  log.replaceChildren(...items);
  if (box && atBottom) box.scrollTop = box.scrollHeight;
}

$("log-filter").addEventListener("change", schedule);
$("log-search").addEventListener("input", schedule);
