// @ts-check
// The dashboard's command buttons, rendered from the server's `allowed_commands`
// (every snapshot carries it: [{command, args, allowed, reason, warning}]). The page
// re-implements no rule: a button is enabled exactly when the server's entry for its
// command (and arguments: train's method, start_block's index) says allowed; a refused
// one shows the server's reason as its tooltip and, for the next protocol step, as text.
// An entry with a `warning` needs the clinician's confirmation (the warning is the
// question) and is then sent with `confirm: true`.

import { byId, getJSON } from "./api.js";
import { S } from "./dash_common.js";

/** @typedef {import("./messages.js").AllowedCommand} Allowed */

/** @type {Allowed[] | null} null until the server has said anything */
let allowed = null;

/** @param {Allowed[] | undefined | null} list */
export function setAllowed(list) {
  if (Array.isArray(list)) allowed = list;
  renderButtons();
}

/** The entry for a command with these arguments (undefined: not offered by this server).
 * @param {string} command @param {Record<string, unknown>} args */
export function entryFor(command, args = {}) {
  if (!allowed) return undefined;
  return allowed.find((e) => e.command === command
    && Object.entries(e.args || {}).every(([k, v]) => args[k] === v));
}

/** The arguments a button's command carries now. @param {HTMLElement} b */
export function argsOf(b) {
  const type = b.dataset.cmd || "";
  if (type === "train") return { method: b.dataset.method };
  if (type === "start_block") return { index: Number(byId("block-index", HTMLSelectElement).value || 0) };
  return {};
}

export function renderButtons() {
  document.querySelectorAll("button[data-cmd]").forEach((node) => {
    const b = /** @type {HTMLButtonElement} */ (node);
    const type = b.dataset.cmd || "";
    if (allowed === null) {
      b.disabled = !S.open && type !== "select_source" ? true : b.disabled;
      return;
    }
    const e = entryFor(type, argsOf(b));
    b.hidden = e === undefined && b.dataset.optional !== undefined;
    const ok = !!e && e.allowed;
    b.disabled = !ok;
    const why = e ? (e.allowed ? e.warning || "" : e.reason || "") : "not offered by this server";
    b.title = why;
    b.dataset.reason = ok ? "" : why;
    if (ok && e && e.warning) b.dataset.confirm = e.warning;
    else delete b.dataset.confirm;
  });
  // The block selector: each block's own entry (completed, model missing, ...).
  const sel = byId("block-index", HTMLSelectElement);
  for (const o of sel.options) {
    const e = entryFor("start_block", { index: Number(o.value) });
    o.title = e && !e.allowed ? e.reason || "" : "";
  }
  // The next protocol step, in words: what it is and, if refused, why.
  const nxt = entryFor("next_step");
  const why = document.getElementById("next-why");
  if (why) why.textContent = nxt && !nxt.allowed && S.open ? nxt.reason || "" : "";
}

// Some state changes reach the dashboard only as events (a trial starts or ends): ask
// for a fresh snapshot then, coalesced, when the server's session messages do not
// carry the list themselves.
let timer = 0;
export function refreshAllowedSoon() {
  clearTimeout(timer);
  timer = window.setTimeout(async () => {
    try {
      const snap = await getJSON("/api/state");
      if (Array.isArray(snap.allowed_commands)) setAllowed(snap.allowed_commands);
    } catch { /* the socket's status shows the connection */ }
  }, 150);
}
