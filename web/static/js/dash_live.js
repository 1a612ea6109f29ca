// @ts-check
// Live panels of the dashboard: signal bars, progress bars, strip charts, trials, events.

import { byId, el, errorText, fmtNum, getJSON, query } from "./api.js";
import { $, S, hooks, message, setProgress } from "./dash_common.js";
import { logEvent } from "./dash_log.js";
import { addChart } from "./stripchart.js";

/** @typedef {import("./messages.js").StateFrame} StateFrame */
/** @typedef {import("./messages.js").Progress} Progress */
/** @typedef {import("./messages.js").LiveEvent} LiveEvent */
/** @typedef {import("./messages.js").TrialRow} TrialRow */

// ---------------------------------------------------------------- charts

const chartsBox = $("charts");
export const charts = {
  emg: addChart(chartsBox, "EMG RMS", "", [
    { name: "ext", label: "extensor", color: "#2f5bd3" },
    { name: "flex", label: "flexor", color: "#c2410c" },
  ], { min: 0, minSpan: 1 }),
  q: addChart(chartsBox, "Wrist angle", "deg", [
    { name: "q_f", label: "q_f plant", color: "#1f8a55" },
    { name: "q_r", label: "q_r intent", color: "#7c3aed", dash: [5, 3] },
    { name: "target", label: "target", color: "#c084fc", dash: [2, 3] },
    { name: "cue", label: "cue", color: "#94a3b8", dash: [6, 3] },
  ], { minSpan: 10 }),
  k: addChart(chartsBox, "Stiffness K", "N·m/rad", [{ name: "k", label: "K", color: "#0e7490" }], { minSpan: 1 }),
  d: addChart(chartsBox, "Damping D", "N·m·s/rad", [{ name: "d", label: "D", color: "#a16207" }], { minSpan: 0.1 }),
  tau: addChart(chartsBox, "Torques", "N·m", [
    { name: "tau_f", label: "tau_f controller", color: "#be123c" },
    { name: "tau_ext", label: "tau_ext field", color: "#475569", dash: [4, 3] },
  ], { minSpan: 1 }),
};

// ---------------------------------------------------------------- signal bars

/** One bar per EMG channel (the extensor and flexor channels marked). @param {number} n */
export function buildBars(n) {
  const box = $("bars");
  box.replaceChildren();
  box.style.gridTemplateColumns = `repeat(${n}, minmax(0, 1fr))`;
  for (let i = 0; i < n; i++) {
    const main = i + 1 === S.channels.extensor || i + 1 === S.channels.flexor;
    const role = i + 1 === S.channels.extensor ? "ext" : i + 1 === S.channels.flexor ? "flex" : "";
    box.append(
      el("div", { class: `bar${main ? " main" : ""}`, id: `bar-${i}`, title: role ? `channel ${i + 1} (${role})` : `channel ${i + 1}` },
        el("div", { class: "track" }, el("div", { class: "fill" })),
        el("span", { class: "name", text: `ch${i + 1}${role ? " " + role : ""}` }),
        el("span", { class: "val", text: "—" }),
        el("span", { class: "flag" })),
    );
  }
  S.rmsMax = new Array(n).fill(1);
}

/** @param {(number | null)[] | undefined} rms  per channel (null: not finite)
 * @param {(string[] | undefined)[] | null | undefined} flags  the signal check's, per channel */
export function updateBars(rms, flags) {
  if (!Array.isArray(rms) || rms.length === 0) return;
  if ($("bars").children.length !== rms.length) buildBars(rms.length);
  const peak = Math.max(...rms.map((v) => (typeof v === "number" && Number.isFinite(v) ? v : 0)), 1e-9);
  for (let i = 0; i < rms.length; i++) {
    // Scale: a slowly decaying maximum over all channels, so bars stay comparable.
    S.rmsMax[i] = Math.max(peak, S.rmsMax[i] * 0.995, 1e-9);
    const bar = $(`bar-${i}`);
    const v = rms[i];
    query(bar, ".fill", HTMLElement).style.height = `${Math.min(100, (100 * (v || 0)) / S.rmsMax[i])}%`;
    query(bar, ".val", HTMLElement).textContent = typeof v === "number" && Number.isFinite(v) ? v.toFixed(v < 10 ? 2 : 1) : "—";
    if (flags) {
      const f = flags[i] || [];
      bar.classList.toggle("flagged", f.length > 0);
      query(bar, ".flag", HTMLElement).textContent = f.join(", ").replace("_", " ");
    }
  }
}

// ---------------------------------------------------------------- progress bars

/** A "progress" message (or one of the snapshot's): its row of the Progress card.
 * @param {Progress} p */
export function onProgress(p) {
  if (!p || typeof p !== "object") return;
  if (p.kind === "calibration") {
    const n = p.count || p.of || 1;
    const i = p.number || (p.index || 0) + 1;
    const what = (p.contraction || "").replace("_", " ");
    setProgress("p-calibration", (i - (p.contracting ? 0.5 : 1)) / n,
      `${i} of ${n}: ${p.contracting ? "contract" : "rest"} ${what}`);
  } else if (p.kind === "acquisition") {
    const y = p.n_repetitions || p.of || 0;
    const x = p.repetition || 0;
    const lvl = p.cocontraction ? ` · ${p.cocontraction}` : "";
    const ax = p.axis ? ` · ${p.axis.toUpperCase()}` : "";
    // Never "done" from here: after the last repetition's end a redo can still follow
    // (the clinician's, or a rejected repetition), and the row went done and back. The
    // step's end says done (acquisition_end below; steps done after a reload).
    setProgress("p-acquisition", y ? x / y : 0, `Repetition ${x} of ${y}${ax}${lvl}`);
    document.getElementById("acq-redo-hint")?.remove();
  } else if (p.kind === "training") {
    const id = `p-train-${p.method}`;
    const ev = p.evaluations ?? p.n_evaluations;
    const max = p.max_evaluations;
    const frac = p.state === "done" ? 1 : max ? (ev || 0) / max : 0;
    let text = p.state || "";
    if (p.state === "running") {
      text = max ? `${ev ?? 0} / ${max} evaluations` : "running";
      if (Number.isFinite(p.best_cost)) text += ` · best ${p.best_cost.toPrecision(3)}`;
      if (Number.isFinite(p.eta_s)) text += ` · ${Math.ceil(p.eta_s)} s left`;
    } else if (p.state === "failed" || p.state === "aborted") {
      text = `${p.state}${p.error ? ": " + p.error : ""}`;
    }
    setProgress(id, frac, text, p.state === "done" ? "done" : p.state === "failed" ? "failed" : "");
  } else if (p.kind === "signal_check") {
    updateBars(p.rms, p.flags);
    $("signal-note").textContent = S.phase === "signal_check"
      ? `signal check · ${fmtNum(p.remaining_s, 0)} s left` : "EMG RMS per channel";
  } else if (p.kind === "report") {
    // The analysis runs on the server; its status stays visible until it ends.
    const link = byId("report-link", HTMLAnchorElement);
    if (p.state === "done" && p.url) {
      link.href = p.url;
      link.hidden = false;
      message("export-msg", "Report ready: it opens in a new tab.", "ok");
    } else if (p.state === "failed") {
      message("export-msg", `Report failed: ${p.error || "see the server log"}`, "bad");
    } else {
      $("export-msg").textContent = `Building the report… ${p.message || ""}`;
      $("export-msg").className = "message";
    }
  } else if (p.kind === "block") {
    if (p.waiting_for === "participant") query($("p-block"), "[data-text]", HTMLElement).textContent = "waiting for the participant";
  }
}

// ---------------------------------------------------------------- trials and events

/** One attempt of a trial: the stored row (end_t_s) and the live event (t_s) end at the
 * same session time, so that is the key (an aborted and a repeated attempt differ). */
function trialKey(/** @type {TrialRow} */ t) {
  const end = t.end_t_s ?? t.t_s;
  return `${t.block_index}/${t.trial_index}/${typeof end === "number" ? end.toFixed(3) : ""}`;
}

export function clearTrials() {
  S.trialsShown.clear();
  query($("trials"), "tbody", HTMLTableSectionElement).replaceChildren();
  $("trials-empty").hidden = false;
  $("trials-summary").textContent = "";
}

/** The stored trials of the open session (after a reload or reconnect). */
export async function loadTrials() {
  const sid = S.sessionId;
  if (!sid) return;
  try {
    /** @type {{channels?: {extensor: number, flexor: number} | null, n_channels?: number | null,
     *          report?: boolean}} GET /api/sessions/{id} */
    const detail = await getJSON(`/api/sessions/${sid}`);
    if (detail.channels) {
      S.channels = detail.channels;
      buildBars(detail.n_channels || 8);
    }
    const link = byId("report-link", HTMLAnchorElement);
    link.hidden = !detail.report;
    link.href = `/sessions/${sid}/report`;
    /** @type {TrialRow[]} */
    const trials = await getJSON(`/api/sessions/${sid}/trials`);
    if (sid !== S.sessionId) return;
    trials.sort((a, b) => (a.end_t_s ?? 0) - (b.end_t_s ?? 0));
    for (const t of trials) addTrial(t, false);
  } catch (e) {
    message("cmd-msg", `Could not load trials: ${errorText(e)}`, "bad");
  }
}

/** A row of the trials table (newest first), once per attempt.
 * @param {TrialRow} t a stored trial or a trial_end event @param {boolean} fresh just ended */
export function addTrial(t, fresh) {
  const key = trialKey(t);
  if (S.trialsShown.has(key)) return;
  S.trialsShown.add(key);
  const ok = t.outcome === "success";
  const aborted = t.outcome === "aborted";
  const elapsed = t.elapsed_s ?? (t.measures && t.measures.elapsed_s) ?? (t.end_t_s != null && t.start_t_s != null ? t.end_t_s - t.start_t_s : null);
  const near = t.near_misses ?? (t.measures && t.measures.near_misses);
  const target = t.target_deg ?? (t.target_rad != null ? (t.target_rad * 180) / Math.PI : null);
  const row = el("tr", { class: `${fresh ? "fresh" : ""}${aborted ? " aborted" : ""}`, "data-key": key },
    el("td", { text: t.block_index != null ? t.block_index + 1 : "—" }),
    el("td", { class: "num", text: t.trial_index != null ? t.trial_index + 1 : "—" }),
    el("td", { class: "num", text: `${fmtNum(target, 0)}°` }),
    el("td", {}, el("span", { class: `badge ${ok ? "ok" : aborted ? "" : "bad"}`, text: aborted ? "aborted (repeated)" : t.outcome })),
    el("td", { class: "num", text: fmtNum(elapsed, 2) }),
    el("td", { class: "num", text: near ?? "—" }));
  const body = query($("trials"), "tbody", HTMLTableSectionElement);
  body.prepend(row);
  $("trials-empty").hidden = true;
  const rows = [...body.children];
  const nAborted = rows.filter((r) => r.classList.contains("aborted")).length;
  const n = rows.length - nAborted;
  const success = rows.filter((r) => r.querySelector(".badge.ok")).length;
  $("trials-summary").textContent = `${n} trials · ${success} successful`
    + (nAborted ? ` · ${nAborted} aborted attempt${nAborted === 1 ? "" : "s"} (repeated)` : "");
}

/** @param {LiveEvent} e */
export function addEvent(e) {
  if (!e || typeof e.kind !== "string") return;
  logEvent(e);
  if (e.kind === "trial_end") addTrial(e, true);
  if (e.kind === "trial_aborted") addTrial({ ...e, outcome: "aborted" }, true);
  if (e.kind === "trial_end" && e.trials_in_block) {
    const done = e.trial_index + 1;
    setProgress("p-block", done / e.trials_in_block, `block ${e.block_index + 1} · ${done} of ${e.trials_in_block} trials done`);
  }
  if (e.kind === "signal_check_done") $("signal-note").textContent = e.ok ? "signal check passed" : "signal check: see the flags";
  // Whatever ended the signal check (done, aborted), its countdown is over.
  if (e.kind === "activity_end" && e.phase === "signal_check" && e.outcome !== "completed") $("signal-note").textContent = `signal check ${e.outcome || "ended"}`;
  if (e.kind === "calibration_done") setProgress("p-calibration", 1, "done", "done");
  if (e.kind === "calibration_failed") setProgress("p-calibration", 1, `failed: ${e.reason || ""}`, "failed");
  if (e.kind === "acquisition_end") $("p-acquisition").classList.add("done");
  if (e.kind === "block_end") setProgress("p-block", 1, `block ${e.block_index + 1} complete`, "done");
  if (e.kind === "source_selected" || e.kind === "session_created") hooks.refreshSessionInfo();
}

// ---------------------------------------------------------------- live frames

/** @param {StateFrame | null | undefined} f */
export function onState(f) {
  if (!f) return;
  const t = f.t_s;
  const rms = f.emg_rms || [];
  updateBars(rms, null);
  charts.emg.push(t, { ext: rms[S.channels.extensor - 1], flex: rms[S.channels.flexor - 1] });
  charts.q.push(t, { q_f: f.q_f_deg, q_r: f.q_r_deg, target: f.target_deg, cue: f.cue_deg });
  charts.k.push(t, { k: f.k_nm_rad });
  charts.d.push(t, { d: f.d_nm_s_rad });
  charts.tau.push(t, { tau_f: f.tau_f_nm, tau_ext: f.tau_ext_nm });
  if (f.trials_in_block && f.trial_index != null && (f.phase === "block" || f.phase === undefined)) {
    // The running trial, frame by frame (the session message comes only at segment changes).
    const bi = f.block_index != null ? `block ${f.block_index + 1} · ` : "";
    setProgress("p-block", f.trial_index / f.trials_in_block, `${bi}trial ${f.trial_index + 1} of ${f.trials_in_block}`);
  }
  const src = $("source-state");
  if (f.source_state) {
    src.hidden = false;
    src.textContent = f.source_stalled ? "source stalled" : f.source_state;
    src.className = `pill ${f.source_stalled ? "bad" : f.source_state === "streaming" ? "ok" : "warn"}`;
  }
}

