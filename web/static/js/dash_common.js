// @ts-check
// Dashboard state and small helpers shared by its modules.

import { byId, query } from "./api.js";

/** @typedef {import("./messages.js").ActivityInfo} ActivityInfo */
/** @typedef {import("./messages.js").CommandResult} CommandResult */
/** @typedef {import("./messages.js").PlanStep} PlanStep */
/** @typedef {import("./messages.js").QuestionnaireDue} QuestionnaireDue */

/** An element of the dashboard's template by id (api.js byId).
 * @param {string} id @returns {HTMLElement} */
export const $ = (id) => byId(id, HTMLElement);

/**
 * @typedef {object} DashState
 * @property {boolean} open
 * @property {string | null} sessionId
 * @property {string} phase
 * @property {ActivityInfo | null} activity
 * @property {QuestionnaireDue | null} questionnaire  while one waits for the participant
 * @property {PlanStep[]} plan
 * @property {Set<number>} stepsDone  plan indices
 * @property {{extensor: number, flexor: number}} channels  1-based channel numbers
 * @property {number} faults
 * @property {number[]} rmsMax  per channel, the bars' scale
 * @property {Set<string>} trialsShown  trial keys in the table
 * @property {number | null} lastEventT
 * @property {boolean} blockPicked  the clinician chose a block in the selector
 */

/** @type {DashState} */
export const S = {
  open: false,
  sessionId: null,
  phase: "idle",
  activity: null,
  questionnaire: null,
  plan: [],
  stepsDone: new Set(),
  channels: { extensor: 4, flexor: 8 },
  faults: 0,
  rmsMax: [],
  trialsShown: new Set(),
  lastEventT: null,
  blockPicked: false,
};

/**
 * Functions one module needs from another, set by dashboard.js (avoids import cycles).
 * @type {{send: (cmd: Record<string, unknown> & {type: string}) => Promise<CommandResult>,
 *         refreshSessionInfo: () => void}}
 */
export const hooks = {
  send: async () => ({ ok: false, message: "not ready" }),
  refreshSessionInfo: () => {},
};

/** @type {Record<string, number>} */
const messageTimers = {};
/** @param {string} id @param {string} text @param {string} [cls] */
export function message(id, text, cls = "") {
  const m = $(id);
  m.textContent = text;
  m.className = `message ${cls}`;
  clearTimeout(messageTimers[id]);
  // Successes fade after a while; errors stay until the next action.
  if (cls !== "bad") messageTimers[id] = setTimeout(() => { m.textContent = ""; }, 8000);
}


/** A Progress row (#p-...): its meter at `frac` (0..1) and its text; absent rows are skipped.
 * @param {string} id @param {number | null | undefined} frac @param {string} text @param {string} [cls] */
export function setProgress(id, frac, text, cls = "") {
  const box = document.getElementById(id);
  if (!box) return;
  query(box, ".meter > span", HTMLElement).style.width = `${Math.max(0, Math.min(1, frac || 0)) * 100}%`;
  query(box, "[data-text]", HTMLElement).textContent = text;
  box.classList.remove("done", "failed");
  if (cls) box.classList.add(cls);
}
