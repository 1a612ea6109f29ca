// @ts-check
// Clinician dashboard: sessions, links, exports, session control, live signals, trials, events.
// Live data arrives on /ws/clinician (snapshot first, then state/events/progress/session);
// commands go over the same socket (fallback: POST /api/commands); everything else is JSON.
// Panels live in dash_live.js (signals, progress, trials, events) and dash_lists.js.

import { byId, el, errorText, fmtNum, getJSON, postJSON } from "./api.js";
import { $, S, hooks, message, setProgress } from "./dash_common.js";
import { loadProtocols, refreshExports, refreshLinks, refreshSessions } from "./dash_lists.js";
import { argsOf, entryFor, refreshAllowedSoon, renderButtons, setAllowed } from "./dash_controls.js";
import { addEvent, buildBars, charts, clearTrials, loadTrials, onProgress, onState } from "./dash_live.js";
import { resetLog } from "./dash_log.js";
import { onResultEvent, renderResults, resetResults } from "./dash_results.js";
import { LiveSocket } from "./ws.js";
import { renderHealth, setResync } from "./dash_health.js";

/** @typedef {import("./messages.js").PlanStep} PlanStep */
/** @typedef {import("./messages.js").TrialsStep} TrialsStep */
/** @typedef {import("./messages.js").SessionInfo} SessionInfo */
/** @typedef {import("./messages.js").Snapshot} Snapshot */
/** @typedef {import("./messages.js").CommandResult} CommandResult */

/** @type {Record<string, string>} */
const PHASE_TEXT = {
  idle: "No session open",
  setup: "Choose an EMG source",
  ready: "Ready",
  done: "Protocol complete",
  signal_check: "Signal check",
  calibration: "Calibration",
  acquisition: "Recording training data",
  training: "Training",
  instructions: "Instructions shown to the participant",
  block: "Block running",
  questionnaire: "Questionnaire on the participant's screen",
  paused: "Paused",
};
const RUNNING = new Set(["signal_check", "calibration", "acquisition", "training", "instructions", "block", "questionnaire"]);
// Which Progress row a done plan step fills (after a reload the steps say what is done).
/** @type {Record<string, string>} */
const STEP_ROW = { calibration: "p-calibration", acquisition: "p-acquisition" };
/** @type {Record<string, [string, string]>} the source's one setting: [key, label] */
const SOURCE_PARAM = {
  lsl: ["name", "LSL stream name (optional)"],
  replay: ["file", "recording under recordings/"],
  myo: ["tty", "serial port (optional)"],
};

// ---------------------------------------------------------------- plan and controls

/** The plan list's two lines for a step. @param {PlanStep} s @returns {[string, string]} */
function stepText(s) {
  switch (s.kind) {
    case "signal_check": return ["Signal check", `${fmtNum(s.duration_s, s.duration_s < 10 ? 1 : 0)} s`];
    case "calibration": return ["Calibration", (s.contractions || []).join(", ").replaceAll("_", " ")];
    case "acquisition": return ["Training data", `${s.fe_repetitions} FE + ${s.urd_repetitions} URD repetitions`];
    case "training": return [`Train ${s.method}`, ""];
    case "trials": {
      const n = (s.target_indices || []).length;
      const range = n ? `trials ${s.first_trial + 1}–${s.first_trial + n} of ${s.block_trials}` : "";
      return [s.block_name, `${s.block_kind.replace("_", " ")} · ${range}${s.force_field ? " · force field" : ""}`];
    }
    case "questionnaire": return [`Questionnaire (${s.ref})`, `${s.block_name}, after trial ${s.after_trial}`];
    default: return [/** @type {{kind: string}} */ (s).kind, ""]; // a kind this page does not know
  }
}

function renderPlan() {
  const list = $("plan");
  list.replaceChildren();
  const current = S.activity && S.activity.step_index;
  let nextMarked = false;
  for (const s of S.plan) {
    const done = S.stepsDone.has(s.index);
    let cls = done ? "done" : "";
    if (s.index === current) cls = "current";
    else if (!done && !nextMarked && current == null) {
      cls = "next";
      nextMarked = true;
    }
    const [what, detail] = stepText(s);
    list.append(el("li", { class: cls },
      el("span", { class: "dot", "aria-hidden": "true" }),
      el("div", {}, el("div", { class: "what", text: what }), el("div", { class: "detail", text: detail })),
      el("span", { class: "sr-only", text: done ? "done" : cls === "current" ? "running" : "" })));
  }
  $("plan-summary").textContent = S.plan.length ? `${S.stepsDone.size} of ${S.plan.length} steps done` : "";
  /** @type {Map<number, TrialsStep>} */
  const blocks = new Map();
  for (const s of S.plan) if (s.kind === "trials" && !blocks.has(s.block_index)) blocks.set(s.block_index, s);
  const sel = byId("block-index", HTMLSelectElement);
  const keep = sel.value;
  sel.replaceChildren();
  for (const [i, s] of blocks) {
    const allDone = S.plan.filter((x) => x.kind === "trials" && x.block_index === i).every((x) => S.stepsDone.has(x.index));
    sel.append(el("option", { value: i, text: `${i + 1}. ${s.block_name}${allDone ? " ✓" : ""}` }));
  }
  // The running block, else the first block not done, unless the clinician has just
  // picked another one (kept until the next block starts).
  const act = S.activity;
  const runningBlock = act && act.block_index != null && (S.phase === "block" || S.phase === "instructions" || S.phase === "questionnaire" || S.phase === "paused")
    ? String(act.block_index) : null;
  const nxt = /** @type {TrialsStep | undefined} */ (S.plan.find((x) => x.kind === "trials" && !S.stepsDone.has(x.index)));
  const auto = runningBlock ?? (nxt ? String(nxt.block_index) : null);
  if (runningBlock !== null) S.blockPicked = false;
  if (S.blockPicked && keep && [...sel.options].some((o) => o.value === keep)) sel.value = keep;
  else if (auto !== null) sel.value = auto;
  else if (keep) sel.value = keep;
}

/** Progress rows of finished steps (a reload must not show "—" for them). */
function renderStepsDone() {
  for (const st of S.plan) {
    if (!S.stepsDone.has(st.index)) continue;
    const id = st.kind === "training" ? `p-train-${st.method}` : STEP_ROW[st.kind];
    const box = id && document.getElementById(id);
    if (box && !box.classList.contains("done")) setProgress(id, 1, "done", "done");
  }
}

function renderControls() {
  const open = S.open;
  const phase = S.phase;
  const running = RUNNING.has(phase);
  const paused = phase === "paused";
  renderButtons(); // enabled from the server's allowed_commands only
  byId("new-participant-link", HTMLButtonElement).disabled = !open;
  byId("export", HTMLButtonElement).disabled = !S.sessionId;
  $("phase").textContent = PHASE_TEXT[phase] || phase;
  const tp = $("top-phase");
  tp.hidden = !open;
  tp.textContent = phase;
  tp.className = `pill ${paused ? "warn" : running ? "info" : phase === "done" ? "ok" : ""}`;
}

/** @type {number | undefined} */
let sessionsTimer;
function refreshSessionsSoon() {
  clearTimeout(sessionsTimer);
  sessionsTimer = setTimeout(() => {
    refreshSessions();
    refreshLinks();
  }, 300);
}

/** @param {SessionInfo} msg */
function applySession(msg) {
  // The "session" topic and the snapshot share these keys (SessionRunner.describe).
  if (msg.phase && msg.phase !== S.phase) refreshSessionsSoon();
  if (Array.isArray(msg.allowed_commands)) setAllowed(msg.allowed_commands);
  else refreshAllowedSoon();
  if (msg.plan) S.plan = msg.plan;
  if (msg.steps_done) S.stepsDone = new Set(msg.steps_done);
  S.phase = msg.phase || S.phase;
  S.activity = msg.activity || null;
  S.questionnaire = msg.questionnaire || null;
  const nxt = msg.next_step;
  const idle = ["ready", "setup"].includes(S.phase);
  $("next-step").textContent = nxt && idle ? `next: ${stepText(nxt)[0]}` : "";
  const pill = $("activity-pill");
  if (msg.awaiting_ready) {
    pill.hidden = false;
    pill.className = "pill warn";
    pill.textContent = "waiting for the participant to press Ready";
  } else if (msg.questionnaire) {
    pill.hidden = false;
    pill.className = "pill info";
    const q = msg.questionnaire;
    pill.textContent = `questionnaire ${q.id}${q.block_index != null ? ` (block ${q.block_index + 1})` : ""}`;
  } else pill.hidden = true;
  if (msg.n_trials) {
    const i = msg.trial_index == null ? msg.n_trials : msg.trial_index;
    const b = msg.activity && msg.activity.block_index != null ? `block ${msg.activity.block_index + 1} · ` : "";
    setProgress("p-block", i / msg.n_trials, `${b}trial ${Math.min(i + 1, msg.n_trials)} of ${msg.n_trials}`);
  }
  renderPlan();
  renderStepsDone();
  renderControls();
}

// ---------------------------------------------------------------- snapshot

/** @param {Snapshot} d */
function onSnapshot(d) {
  // Every (re)connect and reload: the whole view is rebuilt from this one snapshot.
  S.open = !!d.open;
  S.sessionId = d.open ? d.session_id ?? null : S.sessionId;
  S.phase = d.open ? d.phase : "idle";
  renderHealth(d.health);
  $("top-session").textContent = d.open ? `session ${d.session_id}` : "no session open";
  $("session-label").textContent = d.open && d.session ? `${d.session.participant_code} · ${d.session.protocol}${d.session.source ? " · source " + d.session.source : ""}${d.session.calibrated ? " · calibrated" : ""}` : "";
  setAllowed(d.allowed_commands);
  resetLog(d.faults);
  resetResults();
  clearTrials();
  for (const id of ["p-calibration", "p-acquisition", "p-train-M", "p-train-B", "p-block"]) setProgress(id, 0, "—");
  if (d.open) {
    for (const c of Object.values(charts)) c.clear();
    applySession(d);
    // Each kind's latest progress (the snapshot's `progress`, the very last one, is among them).
    for (const p of Object.values(d.progress_by_kind || {})) onProgress(p);
    renderStepsDone();
    if (d.state) onState(d.state);
    for (const e of d.recent_events || []) {
      addEvent(e);
      onResultEvent(e);
    }
    renderResults(d.results);
    loadTrials();
  } else {
    S.plan = [];
    S.stepsDone = new Set();
    S.activity = null;
    S.questionnaire = null;
    renderPlan();
  }
  renderControls();
  refreshSessions();
  refreshLinks();
  refreshExports();
}

async function refreshSessionInfo() {
  try {
    const snap = await getJSON("/api/state");
    if (snap.open && snap.session) {
      const s = snap.session;
      $("session-label").textContent = `${s.participant_code} · ${s.protocol}${s.source ? " · source " + s.source : ""}${s.calibrated ? " · calibrated" : ""}`;
    }
  } catch { /* shown elsewhere */ }
}

// ---------------------------------------------------------------- commands

/** Send a command (the open session's id added), show its answer, return it.
 * @param {Record<string, unknown> & {type: string}} cmd @returns {Promise<CommandResult>} */
async function send(cmd) {
  if (S.sessionId && !["create_session", "open_session"].includes(cmd.type)) cmd.session_id = S.sessionId;
  message("cmd-msg", `${cmd.type.replaceAll("_", " ")}…`);
  /** @type {CommandResult} */
  let result;
  try {
    result = live.isOpen ? await live.command(cmd) : await postJSON("/api/commands", cmd);
  } catch (caught) {
    const e = /** @type {import("./api.js").HttpError} */ (caught);
    result = { ok: false, message: e.body ? e.body.message || e.message : e.message };
  }
  message("cmd-msg", result.message || (result.ok ? "done" : "refused"), result.ok ? "ok" : "bad");
  if (result.ok && (cmd.type === "create_session" || cmd.type === "open_session")) {
    refreshSessions();
  }
  return result;
}

document.querySelectorAll("[data-cmd]").forEach((node) => {
  const b = /** @type {HTMLButtonElement} */ (node);
  b.addEventListener("click", () => {
    const type = b.dataset.cmd || "";
    /** @type {Record<string, unknown> & {type: string}} */
    const cmd = { type, ...argsOf(b) };
    // The server's warning is the question; confirmed commands carry confirm: true.
    const warning = entryFor(type, argsOf(b))?.warning;
    if (warning) {
      if (!confirm(warning)) return;
      cmd.confirm = true;
    }
    if (type === "abort" && !confirm("Abort the running step? Its data so far is kept.")) return;
    if (type === "skip_questionnaire") {
      // Names the form on screen, so a stale page cannot skip the next one.
      const q = S.questionnaire;
      if (!q || !confirm("Skip this questionnaire? No answers are recorded and the session goes on.")) return;
      Object.assign(cmd, { questionnaire_id: q.id, block_index: q.block_index, occasion: q.occasion || 0 });
    }
    if (type === "select_source") {
      const kind = byId("source-kind", HTMLSelectElement).value;
      cmd.kind = kind;
      const p = SOURCE_PARAM[kind];
      const v = byId("source-param", HTMLInputElement).value.trim();
      cmd.settings = p && v ? { [p[0]]: v } : {};
    }
    send(cmd);
  });
});

$("source-kind").addEventListener("change", () => {
  const p = SOURCE_PARAM[byId("source-kind", HTMLSelectElement).value];
  const input = byId("source-param", HTMLInputElement);
  input.hidden = !p;
  if (p) {
    input.placeholder = p[1];
    $("source-param-label").textContent = p[1];
  }
});

$("new-session").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const code = byId("new-code", HTMLInputElement).value.trim();
  if (!/^[A-Za-z0-9]{1,32}$/.test(code)) {
    message("cmd-msg", "Participant code: 1–32 letters or digits.", "bad");
    $("new-code").focus();
    return;
  }
  const r = await send({ type: "create_session", participant_code: code, protocol: byId("new-protocol", HTMLSelectElement).value });
  if (r.ok) byId("new-code", HTMLInputElement).value = "";
});

$("new-participant-link").addEventListener("click", async () => {
  try {
    await postJSON("/api/links", { role: "participant", session_id: S.sessionId });
    refreshLinks();
  } catch (e) { message("cmd-msg", errorText(e), "bad"); }
});
$("new-observer-link").addEventListener("click", async () => {
  try {
    await postJSON("/api/links", { role: "observer", session_id: null });
    refreshLinks();
  } catch (e) { message("cmd-msg", errorText(e), "bad"); }
});
$("refresh-sessions").addEventListener("click", refreshSessions);
$("block-index").addEventListener("change", () => {
  S.blockPicked = true;
  renderButtons();
});

$("export").addEventListener("click", async () => {
  const btn = byId("export", HTMLButtonElement);
  btn.disabled = true;
  message("export-msg", "Exporting…");
  try {
    const r = await postJSON(`/api/sessions/${S.sessionId}/exports`, { format: byId("export-format", HTMLSelectElement).value });
    message("export-msg", `Written ${r.name}`, "ok");
    refreshExports();
  } catch (e) {
    message("export-msg", errorText(e), "bad");
  } finally {
    btn.disabled = !S.sessionId;
  }
});


// ---------------------------------------------------------------- socket

const live = new LiveSocket("/ws/clinician", {
  status(s) {
    const c = $("conn");
    /** @type {Record<string, [string, string]>} */
    const map = { open: ["live", "ok"], connecting: ["connecting", "warn"], closed: ["reconnecting", "warn"], stopped: ["logged out", "bad"] };
    const [text, cls] = map[s] || [s, ""];
    c.textContent = text;
    c.className = `pill ${cls}`;
    if (s === "stopped") location.href = "/login";
  },
  snapshot: onSnapshot,
  message(topic, data) {
    if (topic === "health") {
      renderHealth(data);
      return;
    }
    if (topic === "state") onState(data);
    else if (topic === "events") {
      addEvent(data);
      onResultEvent(data);
      if (data && ["trial_start", "trial_end", "trial_aborted", "step_done"].includes(data.kind)) refreshAllowedSoon();
    } else if (topic === "progress") onProgress(data);
    else if (topic === "session") {
      if (data.session_id !== S.sessionId || !S.open) {
        // Another session was opened: start from its full snapshot.
        getJSON("/api/state").then(onSnapshot).catch((e) => message("cmd-msg", e.message, "bad"));
        return;
      }
      applySession(data);
    }
  },
  error(msg) { message("cmd-msg", msg.message, "bad"); },
});

hooks.send = send;
setResync(() => getJSON("/api/state").then(onSnapshot).catch((e) => message("cmd-msg", e.message, "bad")));
hooks.refreshSessionInfo = refreshSessionInfo;
buildBars(8);
renderControls();
loadProtocols();
live.connect();
