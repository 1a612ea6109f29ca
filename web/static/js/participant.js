// @ts-check
// Participant task page: a full-screen canvas redrawn at the display's rate
// (requestAnimationFrame), interpolating the ~60 Hz state frames from /ws/participant/<token>.
// Nothing on this page names the method (M or B).
//
// The geometry, its fit to the window and the drawing are task_canvas.js's. The page
// reports {type: "screen", width_px, height_px, px_per_deg, scale, targets_visible} to
// the server on (re)connect and on every resize (every fit).
//
// The server starts a trial only after the page says the task is on screen: in phase
// "block" (not the instructions), visible, the page sends the command
// {type: "task_shown", trial_index: n} once per trial index n (again after a reconnect).
//
// Mouse control (the keyboard/mouse source, virtual_emg.js) is a setting of this tab
// (sessionStorage): it survives every page transition (task -> questionnaire -> task).
//
// For tests and diagnostics the canvas carries data attributes: those of task_canvas.js
// (every drawn frame and every fit), data-phase, and data-task-shown, the last trial
// index acknowledged.

import { byId } from "./api.js";
import { TaskCanvas } from "./task_canvas.js";
import { VirtualEmg } from "./virtual_emg.js";
import { LiveSocket } from "./ws.js";

/** @typedef {import("./messages.js").StateFrame} StateFrame */
/** @typedef {import("./messages.js").SessionInfo} SessionInfo */
/** A frame's positions as received [deg] (null: not shown), with its arrival time.
 * @typedef {{t_s: number, recv: number, q: number | null, target: number | null,
 *            cue: number | null}} Kept */

const canvas = byId("task", HTMLCanvasElement);
const token = canvas.dataset.token || "";
const view = new TaskCanvas(canvas);

/** @type {Record<string, string>} */
const LEVEL_TEXT = {
  relaxed: "Keep your muscles relaxed",
  medium: "Medium co-contraction",
  stiff: "Stiff wrist: co-contract firmly",
};

// ---------------------------------------------------------------- live state

const L = {
  phase: "waiting",
  /** @type {SessionInfo | null} the session messages merged */
  session: null,
  /** @type {Kept | null} */
  prev: null,
  /** @type {Kept | null} */
  cur: null,
  /** @type {StateFrame | null} latest raw frame */
  frame: null,
  /** @type {string | null} */
  questionnaireUrl: null,
  connected: false,
  /** @type {number | undefined} last trial index acknowledged with task_shown */
  ackedTrial: undefined,
  ackedAt: -Infinity, // performance.now() of the last task_shown sent
};

/** @param {StateFrame} f @returns {Kept} */
function keep(f) {
  const cueUrd = f.cue_axis === "urd";
  return {
    t_s: f.t_s,
    recv: performance.now(),
    q: num(f.q_f_deg),
    target: num(f.target_deg),
    cue: num(cueUrd ? f.cue_urd_deg : f.cue_deg),
  };
}

/** @param {unknown} v */
function num(v) {
  return typeof v === "number" && Number.isFinite(v) ? v : null;
}

/** @param {StateFrame | null | undefined} f */
function onFrame(f) {
  if (!f) return;
  L.frame = f;
  const k = keep(f);
  if (L.cur && k.t_s <= L.cur.t_s) return;
  L.prev = L.cur;
  L.cur = k;
  if (f.phase) setPhase(f.phase);
  updateOverlay(); // instructions change within a phase (calibration, acquisition)
  if (f.awaiting_task_shown) ackTask();
}

/** @param {number | null} a @param {number | null} b @param {number} u 0..1 */
function lerp(a, b, u) {
  if (a === null) return b;
  if (b === null) return null;
  return a + (b - a) * u;
}

/** Positions at display time: interpolate across the last frame interval (one frame late).
 * @param {number} now performance.now() [ms] @returns {import("./task_canvas.js").Positions} */
function sample(now) {
  const { prev, cur } = L;
  if (!cur) return { q: null, target: null, cue: null };
  if (!prev) return cur;
  const span = Math.max(1, (cur.t_s - prev.t_s) * 1000);
  const u = Math.max(0, Math.min(1, (now - cur.recv) / span));
  return {
    q: lerp(prev.q, cur.q, u),
    // The target jumps (shown/hidden/moved): never interpolate it.
    target: cur.target,
    cue: lerp(prev.cue, cur.cue, u),
  };
}

// ---------------------------------------------------------------- overlay text

const big = byId("overlay-big", HTMLElement);
const small = byId("overlay-small", HTMLElement);
const level = byId("overlay-level", HTMLElement);
const readyBtn = byId("ready", HTMLButtonElement);
const progressText = byId("progress-text", HTMLElement);

/** @param {string} b @param {string} [s] @param {string} [lvl] @param {boolean} [showReady] */
function setOverlay(b, s = "", lvl = "", showReady = false) {
  if (big.textContent !== b) big.textContent = b;
  if (small.textContent !== s) small.textContent = s;
  level.hidden = !lvl;
  if (lvl && level.textContent !== lvl) level.textContent = lvl;
  readyBtn.hidden = !showReady;
}

/** @param {string | null | undefined} instr @returns {[string, string]} */
function calibrationText(instr) {
  if (!instr) return ["Calibration", ""];
  if (instr === "relax") return ["Please relax", "Rest your arm and wait."];
  if (instr.startsWith("rest")) return ["Rest", `Next: ${instr.replace("rest, then ", "").replaceAll("_", " ")}`];
  return [`Contract: ${instr.replaceAll("_", " ")}`, "As strongly as you comfortably can, and hold."];
}

function updateOverlay() {
  /** @type {Partial<StateFrame>} */
  const f = L.frame || {};
  const p = L.phase;
  progressText.textContent = "";
  if (!L.connected) return setOverlay("Connecting…");
  switch (p) {
    case "waiting":
    case "idle":
    case "setup":
    case "ready":
      return setOverlay("Please wait", "The experimenter is preparing the next part.");
    case "signal_check":
      return setOverlay("Please relax", "We are checking the sensors.");
    case "calibration": {
      const [b, s] = calibrationText(f.instruction);
      return setOverlay(b, s);
    }
    case "acquisition": {
      if (f.repetition && f.repetitions) progressText.textContent = `repetition ${f.repetition} of ${f.repetitions}`;
      const axis = f.cue_axis === "urd" ? "Follow the white ring with ulnar / radial deviation" : "Follow the white ring with your wrist";
      return setOverlay("", axis, LEVEL_TEXT[String(f.instruction)] || (f.instruction || ""));
    }
    case "training":
      return setOverlay("Please wait a moment", "The system is being prepared.");
    case "instructions":
      return setOverlay("Instructions", f.instruction || "Press “I am ready” when you are ready.", "", true);
    case "block":
      if (f.trials_in_block) {
        const i = f.trial_index == null ? "" : `trial ${f.trial_index + 1} of ${f.trials_in_block}`;
        progressText.textContent = i;
      }
      return setOverlay("", "");
    case "questionnaire":
      return setOverlay("A few questions", "Opening the questionnaire…");
    case "paused":
      return setOverlay("Paused", "Please wait for the experimenter.");
    case "done":
      return setOverlay("Thank you!", "This part of the session is complete.");
    default:
      return setOverlay("Please wait", "");
  }
}

/** @param {string} p */
function setPhase(p) {
  if (p === L.phase) return;
  L.phase = p;
  canvas.dataset.phase = p;
  updateOverlay();
  ackTask();
}

/** @param {SessionInfo | null | undefined} s */
function onSession(s) {
  if (!s) return;
  L.session = { ...(L.session || {}), ...s };
  if (s.screen && Array.isArray(s.screen.targets_deg)) {
    view.setTargets(s.screen.targets_deg);
    fit();
  }
  if (s.phase) setPhase(s.phase);
  const q = s.questionnaire;
  if (q && q.id) {
    const url = `/p/${token}/questionnaire/${encodeURIComponent(q.id)}?block_index=${q.block_index}&occasion=${q.occasion || 0}`;
    if (L.questionnaireUrl !== url) {
      L.questionnaireUrl = url;
      vemg.stop();
      setTimeout(() => location.assign(url), 600);
    }
  }
  updateOverlay();
  ackTask();
}

// ---------------------------------------------------------------- acknowledgements

/** Tell the server the task is on screen (see the header): once per trial index, and
 * again (at most once a second) while the server says it still waits for it. */
function ackTask() {
  /** @type {Partial<SessionInfo>} */
  const s = L.session || {};
  const n = s.trial_index;
  const onScreen = L.connected && L.phase === "block" && !s.awaiting_ready
    && document.visibilityState === "visible" && !L.questionnaireUrl;
  if (!onScreen || typeof n !== "number" || !live.isOpen) return;
  /** @type {Partial<StateFrame>} */
  const f = L.frame || {};
  const awaiting = f.awaiting_task_shown ?? (s.activity && s.activity.awaiting_task_shown);
  const now = performance.now();
  if (awaiting === false) return;
  if (awaiting === true ? now - L.ackedAt < 1000 : L.ackedTrial === n) return;
  L.ackedTrial = n;
  L.ackedAt = now;
  // Mouse control speaks first, on the same socket: the trial then starts on a fresh
  // message, not on the last one before the questionnaire (the server counts 0.5 s of
  // silence as a lost source, and a page that has just loaded may not have sent yet).
  vemg.sendNow();
  // The runtime's participant command task_shown (trial_index 0-based, as in the session
  // payload); a refusal (stale index) needs no action: the next session message retries.
  live.command({ type: "task_shown", trial_index: n }).then((r) => {
    if (r.ok) canvas.dataset.taskShown = String(n);
  }, () => { if (L.ackedTrial === n) L.ackedTrial = undefined; });
}
document.addEventListener("visibilitychange", ackTask);

/** Report the window and the scale in use (the server stores them with each trial). */
function reportScreen() {
  live.send({
    type: "screen",
    width_px: window.innerWidth,
    height_px: window.innerHeight,
    px_per_deg: +view.ppd.toFixed(4),
    scale: +view.scale.toFixed(4),
    targets_visible: view.targetsVisible,
  });
}

readyBtn.addEventListener("click", async () => {
  readyBtn.disabled = true;
  try {
    const r = await live.command({ type: "ready" });
    if (!r.ok) small.textContent = r.message || "Not accepted, please wait.";
  } catch {
    small.textContent = "Not connected. Please wait.";
  } finally {
    readyBtn.disabled = false;
  }
});

// ---------------------------------------------------------------- drawing

/** Fit the geometry to the window (task_canvas.js) and tell the server what is in use. */
function fit() {
  view.fit();
  reportScreen();
}

window.addEventListener("resize", () => {
  view.resize();
  reportScreen();
});

/** @param {number} now performance.now() of this display frame [ms] */
function draw(now) {
  const s = sample(now);
  /** @type {Partial<StateFrame>} */
  const f = L.frame || {};
  const p = L.phase;
  view.draw(s, {
    show: L.connected && (p === "block" || p === "acquisition" || p === "paused" || p === "calibration" || p === "signal_check"),
    cue: p === "acquisition",
    dwellProgress: typeof f.dwell_progress === "number" ? f.dwell_progress : 0,
  });
  requestAnimationFrame(draw);
}
requestAnimationFrame(draw);

// ---------------------------------------------------------------- virtual EMG (mouse/keyboard)

const vemg = new VirtualEmg({ token, send: (msg) => live.send(msg), spanPx: () => view.spanPx() });
const toggle = byId("vemg-toggle", HTMLInputElement);
vemg.attach(toggle);
window.addEventListener("keydown", (ev) => {
  // Space and the arrows belong to mouse control (virtual_emg.js) while it is on.
  if (ev.key === "Enter" && !readyBtn.hidden) readyBtn.click();
});
// Full screen on the first gesture (browsers allow it only then).
window.addEventListener("pointerdown", () => {
  if (!document.fullscreenElement && document.documentElement.requestFullscreen) {
    document.documentElement.requestFullscreen().catch(() => {});
  }
}, { once: true });

// ---------------------------------------------------------------- socket

const dot = byId("conn-dot", HTMLElement);
const connText = byId("conn-text", HTMLElement);
const live = new LiveSocket(`/ws/participant/${token}`, {
  status(s) {
    L.connected = s === "open";
    dot.className = `dot ${s === "open" ? "ok" : s === "stopped" ? "bad" : ""}`;
    connText.textContent = { open: "connected", connecting: "connecting", closed: "reconnecting", stopped: "link not valid" }[s] || s;
    if (s === "stopped") setOverlay("This link is no longer valid", "Please ask the experimenter.");
    else updateOverlay();
  },
  snapshot(d) {
    // A (re)connect: rebuild everything from this one snapshot.
    L.prev = null;
    L.cur = null;
    L.session = null;
    L.ackedTrial = undefined;
    if (d.state) onFrame(d.state);
    onSession(d);
    setPhase(d.open ? d.phase || "ready" : "waiting");
    updateOverlay();
    reportScreen();
    ackTask();
  },
  message(topic, data) {
    if (topic === "state") onFrame(data);
    else if (topic === "session") onSession(data);
  },
});
view.resize();
reportScreen();
vemg.restore(toggle);
live.connect();
