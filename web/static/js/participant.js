// @ts-check
// Participant task page: a full-screen canvas redrawn at the display's rate
// (requestAnimationFrame), interpolating the ~60 Hz state frames from /ws/participant/<token>.
//
// Geometry (DESIGN §3.9, protocol [screen]): a horizontal wrist-angle axis, positive =
// flexion to the right; x = centre + angle_deg * px_per_deg (CSS px). Cursor = q_f, a
// green circle of cursor_radius_dp dp; target = a purple circle of target_radius_dp dp;
// 1 dp = px_per_dp CSS px. Nothing on this page names the method (M or B).
//
// The screen fits (fit()): when the protocol's axis (+-axis_limit_deg at px_per_deg, plus
// room for its end labels) is wider than the window, everything is scaled by one factor
// `scale` < 1: px per degree and both radii, so target and cursor keep their sizes in
// degrees. The page reports {type: "screen", width_px, height_px, px_per_deg, scale,
// targets_visible} to the server on (re)connect and on every resize.
//
// The server starts a trial only after the page says the task is on screen: in phase
// "block" (not the instructions), visible, the page sends the command
// {type: "task_shown", trial_index: n} once per trial index n (again after a reconnect).
//
// Mouse control (the keyboard/mouse source, virtual_emg.js) is a setting of this tab
// (sessionStorage): it survives every page transition (task -> questionnaire -> task).
//
// For tests and diagnostics the canvas carries data attributes updated every drawn frame:
// data-frames, data-phase, data-cursor-x, data-target-x, data-cue-x (CSS px, "" if hidden),
// and after every fit: data-scale, data-px-per-deg-used, data-axis-x0, data-axis-x1,
// data-targets-visible; data-task-shown is the last trial index acknowledged.

import { VirtualEmg } from "./virtual_emg.js";
import { LiveSocket } from "./ws.js";

const canvas = /** @type {HTMLCanvasElement} */ (document.getElementById("task"));
const ctx = /** @type {CanvasRenderingContext2D} */ (canvas.getContext("2d"));
const token = canvas.dataset.token || "";
const G = {
  pxPerDeg: Number(canvas.dataset.pxPerDeg) || 10,
  pxPerDp: Number(canvas.dataset.pxPerDp) || 1,
  cursorDp: Number(canvas.dataset.cursorRadiusDp) || 8,
  targetDp: Number(canvas.dataset.targetRadiusDp) || 6,
  limitDeg: Number(canvas.dataset.axisLimitDeg) || 80,
  /** @type {number[]} the protocol's targets [deg] (from the session message) */
  targetsDeg: [],
  scale: 1, // fit(): factor on the protocol's px sizes (<= 1)
  ppd: Number(canvas.dataset.pxPerDeg) || 10, // px per degree in use = pxPerDeg * scale
  targetsVisible: true,
};
// Room at each end of the axis for its tick labels ("-80°") [CSS px].
const AXIS_MARGIN_PX = 28;

const COLORS = {
  cursor: "#3ccf7d",
  target: "#a855f7",
  cue: "#e5e7eb",
  axis: "#3a3f4b",
  tick: "#5a6070",
  label: "#8a90a0",
  dwell: "#f5d0fe",
};

const LEVEL_TEXT = {
  relaxed: "Keep your muscles relaxed",
  medium: "Medium co-contraction",
  stiff: "Stiff wrist: co-contract firmly",
};

// ---------------------------------------------------------------- live state

const L = {
  phase: "waiting",
  session: null,
  prev: null, // {t_s, recv_ms, q, target, cue}
  cur: null,
  frame: null, // latest raw frame
  frames: 0,
  questionnaireUrl: null,
  connected: false,
  /** @type {number | undefined} last trial index acknowledged with task_shown */
  ackedTrial: undefined,
  ackedAt: -Infinity, // performance.now() of the last task_shown sent
};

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

function num(v) {
  return typeof v === "number" && Number.isFinite(v) ? v : null;
}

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

function lerp(a, b, u) {
  if (a === null) return b;
  if (b === null) return null;
  return a + (b - a) * u;
}

/** Positions at display time: interpolate across the last frame interval (one frame late). */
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

const big = document.getElementById("overlay-big");
const small = document.getElementById("overlay-small");
const level = document.getElementById("overlay-level");
const readyBtn = document.getElementById("ready");
const progressText = document.getElementById("progress-text");

function setOverlay(b, s = "", lvl = "", showReady = false) {
  if (big.textContent !== b) big.textContent = b;
  if (small.textContent !== s) small.textContent = s;
  level.hidden = !lvl;
  if (lvl && level.textContent !== lvl) level.textContent = lvl;
  readyBtn.hidden = !showReady;
}

function calibrationText(instr) {
  if (!instr) return ["Calibration", ""];
  if (instr === "relax") return ["Please relax", "Rest your arm and wait."];
  if (instr.startsWith("rest")) return ["Rest", `Next: ${instr.replace("rest, then ", "").replaceAll("_", " ")}`];
  return [`Contract: ${instr.replaceAll("_", " ")}`, "As strongly as you comfortably can, and hold."];
}

function updateOverlay() {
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
      return setOverlay("", axis, LEVEL_TEXT[f.instruction] || (f.instruction || ""));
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

function setPhase(p) {
  if (p === L.phase) return;
  L.phase = p;
  canvas.dataset.phase = p;
  updateOverlay();
  ackTask();
}

function onSession(s) {
  if (!s) return;
  L.session = { ...(L.session || {}), ...s };
  if (s.screen && Array.isArray(s.screen.targets_deg)) {
    G.targetsDeg = s.screen.targets_deg.filter((v) => Number.isFinite(v));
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
  const s = L.session || {};
  const n = s.trial_index;
  const onScreen = L.connected && L.phase === "block" && !s.awaiting_ready
    && document.visibilityState === "visible" && !L.questionnaireUrl;
  if (!onScreen || typeof n !== "number" || !live.isOpen) return;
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
    px_per_deg: +G.ppd.toFixed(4),
    scale: +G.scale.toFixed(4),
    targets_visible: G.targetsVisible,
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

/** Scale the protocol's geometry to the window (see the header); publishes the result. */
function fit() {
  const W = window.innerWidth;
  const half = Math.max(1, W / 2 - AXIS_MARGIN_PX);
  const want = G.limitDeg * G.pxPerDeg;
  G.scale = want > half ? half / want : 1;
  G.ppd = G.pxPerDeg * G.scale;
  // Every target with its whole circle inside the drawn axis and the window.
  const rDeg = (G.targetDp * G.pxPerDp) / G.pxPerDeg;
  const visibleDeg = Math.min(G.limitDeg, half / G.ppd);
  const far = G.targetsDeg.length ? Math.max(...G.targetsDeg.map(Math.abs)) : 0;
  G.targetsVisible = far + rDeg <= visibleDeg + 1e-9 && window.innerHeight >= 200;
  const d = canvas.dataset;
  d.scale = G.scale.toFixed(4);
  d.pxPerDegUsed = G.ppd.toFixed(4);
  d.axisX0 = xOf(-G.limitDeg).toFixed(1);
  d.axisX1 = xOf(G.limitDeg).toFixed(1);
  d.targetsVisible = String(G.targetsVisible);
  reportScreen();
}

function resize() {
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.round(window.innerWidth * dpr);
  canvas.height = Math.round(window.innerHeight * dpr);
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  fit();
}
window.addEventListener("resize", resize);

/** @param {number} deg */
function xOf(deg) {
  return window.innerWidth / 2 + deg * G.ppd;
}

function drawAxis(cy) {
  const x0 = xOf(-G.limitDeg);
  const x1 = xOf(G.limitDeg);
  ctx.strokeStyle = COLORS.axis;
  ctx.lineWidth = 2;
  ctx.beginPath();
  ctx.moveTo(x0, cy);
  ctx.lineTo(x1, cy);
  ctx.stroke();
  ctx.fillStyle = COLORS.label;
  ctx.font = "13px system-ui, sans-serif";
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  ctx.strokeStyle = COLORS.tick;
  ctx.lineWidth = 1;
  for (let d = -Math.floor(G.limitDeg / 10) * 10; d <= G.limitDeg; d += 10) {
    const x = Math.round(xOf(d)) + 0.5;
    const major = d % 20 === 0;
    ctx.beginPath();
    ctx.moveTo(x, cy - (major ? 8 : 4));
    ctx.lineTo(x, cy + (major ? 8 : 4));
    ctx.stroke();
    if (major) ctx.fillText(`${d}°`, x, cy + 14);
  }
  ctx.textAlign = "left";
  ctx.fillText("extension", x0, cy + 34);
  ctx.textAlign = "right";
  ctx.fillText("flexion", x1, cy + 34);
}

function circle(x, y, r, fill) {
  ctx.beginPath();
  ctx.arc(x, y, r, 0, Math.PI * 2);
  ctx.fillStyle = fill;
  ctx.fill();
}

function draw(now) {
  const W = window.innerWidth;
  const H = window.innerHeight;
  ctx.clearRect(0, 0, W, H);
  const cy = Math.round(H * 0.55);
  drawAxis(cy);
  const s = sample(now);
  const f = L.frame || {};
  const rCursor = G.cursorDp * G.pxPerDp * G.scale;
  const rTarget = G.targetDp * G.pxPerDp * G.scale;
  const show = L.connected && (L.phase === "block" || L.phase === "acquisition" || L.phase === "paused" || L.phase === "calibration" || L.phase === "signal_check");
  let tx = "";
  let cx = "";
  let ux = "";
  if (show && s.target !== null) {
    const x = xOf(s.target);
    const prog = typeof f.dwell_progress === "number" ? f.dwell_progress : 0;
    if (prog > 0) {
      ctx.beginPath();
      ctx.arc(x, cy, rTarget + 6, -Math.PI / 2, -Math.PI / 2 + prog * Math.PI * 2);
      ctx.strokeStyle = COLORS.dwell;
      ctx.lineWidth = 3;
      ctx.stroke();
    }
    circle(x, cy, rTarget, COLORS.target);
    tx = x.toFixed(1);
  }
  if (show && s.cue !== null && L.phase === "acquisition") {
    const x = xOf(s.cue);
    ctx.beginPath();
    ctx.arc(x, cy, rCursor + 4, 0, Math.PI * 2);
    ctx.strokeStyle = COLORS.cue;
    ctx.lineWidth = 3;
    ctx.stroke();
    ux = x.toFixed(1);
  }
  if (show && s.q !== null) {
    const x = xOf(s.q);
    circle(x, cy, rCursor, COLORS.cursor);
    cx = x.toFixed(1);
  }
  L.frames += 1;
  canvas.dataset.frames = String(L.frames);
  canvas.dataset.cursorX = cx;
  canvas.dataset.targetX = tx;
  canvas.dataset.cueX = ux;
  requestAnimationFrame(draw);
}
requestAnimationFrame(draw);

// ---------------------------------------------------------------- virtual EMG (mouse/keyboard)

const vemg = new VirtualEmg({ token, send: (msg) => live.send(msg), spanPx: () => G.limitDeg * G.ppd });
const toggle = /** @type {HTMLInputElement} */ (document.getElementById("vemg-toggle"));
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

const dot = document.getElementById("conn-dot");
const connText = document.getElementById("conn-text");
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
resize();
vemg.restore(toggle);
live.connect();
