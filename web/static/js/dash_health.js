// @ts-check
// Engine health next to the live indicator: tick p99 and missed deadlines of the last
// minute, as the engine publishes them once a second on the "health" topic (also in the
// snapshot). The level (ok / warn / bad) is the server's verdict against DESIGN §5; this
// page only shows it. When the engine process has died the pill says so and the
// "Restart engine" button starts a new one that reopens the session.

import { postJSON } from "./api.js";
import { message } from "./dash_common.js";

/**
 * @typedef {{state?: string, level?: string, tick_p99_s?: number|null,
 *   lateness_p99_s?: number|null, missed_deadlines?: number|null, window_s?: number,
 *   scheduling?: string|null, cpus?: number[], engine_mode?: string, pid?: number|null,
 *   can_restart?: boolean, message?: string, restarts?: number}} Health
 */

const LEVEL_CLASS = /** @type {Record<string, string>} */ ({ ok: "ok", warn: "warn", bad: "bad" });

/** @type {() => void} */
let resync = () => {};

/** What to call after a restart so the page rebuilds from a fresh snapshot. */
export function setResync(/** @type {() => void} */ fn) {
  resync = fn;
}

/** @param {number|null|undefined} s seconds */
function ms(s) {
  return typeof s === "number" && Number.isFinite(s) ? `${(s * 1e3).toFixed(2)} ms` : "—";
}

/** The pill's text for a health payload (exported for tests of the wording). */
export function healthText(/** @type {Health} */ h) {
  if (h.state === "down") return "engine stopped";
  const missed = typeof h.missed_deadlines === "number" ? h.missed_deadlines : "—";
  return `engine · tick p99 ${ms(h.tick_p99_s)} · missed ${missed}/min`;
}

/** Show ``h`` (a "health" message or ``snapshot.health``); hidden when there is none. */
export function renderHealth(/** @type {Health|null|undefined} */ h) {
  const pill = document.getElementById("engine-health");
  const button = document.getElementById("restart-engine");
  if (!pill || !button) return;
  if (!h || typeof h !== "object") {
    pill.hidden = true;
    button.hidden = true;
    return;
  }
  pill.hidden = false;
  pill.textContent = healthText(h);
  pill.className = `pill ${LEVEL_CLASS[h.level || ""] || ""}`;
  pill.dataset.level = h.level || "";
  pill.dataset.state = h.state || "";
  const where = h.engine_mode === "process" ? `engine process${h.pid ? " " + h.pid : ""}` : "engine in the web server";
  const cpus = h.cpus && h.cpus.length ? ` · CPUs ${h.cpus.join(",")}` : "";
  pill.title = `${h.message || ""}\n${where} · ${h.scheduling || "scheduling unknown"}${cpus}` +
    `\nlateness p99 ${ms(h.lateness_p99_s)} (budgets: tick p99 < 1 ms, lateness p99 < 2 ms, no missed deadline)`;
  button.hidden = !h.can_restart;
}

async function restart() {
  if (!confirm("Start a new engine and reopen the session? Stored data are kept; a running trial is repeated.")) return;
  const button = /** @type {HTMLButtonElement|null} */ (document.getElementById("restart-engine"));
  if (button) button.disabled = true;
  message("cmd-msg", "restarting the engine…");
  try {
    const r = await postJSON("/api/engine/restart", {});
    message("cmd-msg", r.message || "engine restarted", "ok");
    resync();
  } catch (e) {
    const err = /** @type {{message: string, body?: {message?: string}}} */ (e);
    message("cmd-msg", (err.body && err.body.message) || err.message, "bad");
  } finally {
    if (button) button.disabled = false;
  }
}

document.getElementById("restart-engine")?.addEventListener("click", restart);
