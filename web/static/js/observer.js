// @ts-check
// Observer page: read-only live plots and a summary; the 3D view is viser's own page in
// the iframe (relayed by the server behind the same token). Nothing is ever sent but pong.

import { byId, fmtNum } from "./api.js";
import { addChart } from "./stripchart.js";
import { LiveSocket } from "./ws.js";

/** @typedef {import("./messages.js").StateFrame} StateFrame */

/** An element of the observer page's template by id (api.js byId).
 * @param {string} id @returns {HTMLElement} */
const $ = (id) => byId(id, HTMLElement);
const token = $("observer").dataset.token;
const box = $("charts");
const charts = {
  q: addChart(box, "Wrist angle", "deg", [
    { name: "q_f", label: "q_f plant", color: "#1f8a55" },
    { name: "q_r", label: "q_r intent", color: "#7c3aed", dash: [5, 3] },
    { name: "target", label: "target", color: "#c084fc", dash: [2, 3] },
  ], { minSpan: 10 }),
  kd: addChart(box, "Stiffness K", "N·m/rad", [{ name: "k", label: "K", color: "#0e7490" }], { minSpan: 1 }),
  tau: addChart(box, "Torques", "N·m", [
    { name: "tau_f", label: "tau_f", color: "#be123c" },
    { name: "tau_ext", label: "tau_ext", color: "#475569", dash: [4, 3] },
  ], { minSpan: 1 }),
  emg: addChart(box, "EMG RMS", "", [
    { name: "ext", label: "ch4", color: "#2f5bd3" },
    { name: "flex", label: "ch8", color: "#c2410c" },
  ], { min: 0, minSpan: 1 }),
};

/** @param {StateFrame | null | undefined} f */
function onState(f) {
  if (!f) return;
  const t = f.t_s;
  const rms = f.emg_rms || [];
  charts.q.push(t, { q_f: f.q_f_deg, q_r: f.q_r_deg, target: f.target_deg });
  charts.kd.push(t, { k: f.k_nm_rad });
  charts.tau.push(t, { tau_f: f.tau_f_nm, tau_ext: f.tau_ext_nm });
  charts.emg.push(t, { ext: rms[3], flex: rms[7] });
  $("now-phase").textContent = f.phase || "—";
  $("now-trial").textContent = f.trial_index == null ? "—" : `${f.trial_index + 1}${f.trials_in_block ? " of " + f.trials_in_block : ""}`;
  $("now-q").textContent = `${fmtNum(f.q_f_deg)}° / ${fmtNum(f.q_r_deg)}°`;
  $("now-target").textContent = f.target_deg == null ? "—" : `${fmtNum(f.target_deg, 0)}°`;
  $("now-kd").textContent = `${fmtNum(f.k_nm_rad)} / ${fmtNum(f.d_nm_s_rad, 2)}`;
}

/** @param {{open?: boolean, session_id?: string | null, phase?: string}} d */
function setSession(d) {
  const open = !!d.open || !!d.session_id;
  $("top-session").textContent = open && d.session_id ? `session ${d.session_id}` : "waiting for a session";
  const p = $("top-phase");
  p.hidden = !d.phase;
  p.textContent = d.phase || "";
}

// The status pill says what is true now: "live" while messages arrive (the last one less
// than STALE_MS ago), "connected" when the socket is open but nothing flows (no session
// running), "reconnecting" / "connecting" while the socket is down, "link withdrawn".
const STALE_MS = 3000;
const C = { socket: "connecting", lastMsg: -Infinity, open: false };
function renderPill() {
  const c = $("conn");
  let text = C.socket;
  let cls = "warn";
  if (C.socket === "open") {
    const flowing = performance.now() - C.lastMsg < STALE_MS;
    text = flowing ? "live" : C.open ? "connected · no data" : "connected · no session";
    cls = flowing ? "ok" : "plain";
  } else if (C.socket === "closed") text = "reconnecting";
  else if (C.socket === "stopped") [text, cls] = ["link withdrawn", "bad"];
  if (c.textContent !== text) c.textContent = text;
  c.className = `pill ${cls}`;
  c.dataset.state = C.socket;
}
setInterval(renderPill, 500);

const live = new LiveSocket(`/ws/observer/${token}`, {
  status(s) {
    C.socket = s;
    renderPill();
  },
  snapshot(d) {
    // A (re)connect: everything from this one snapshot.
    C.open = !!d.open;
    C.lastMsg = d.state ? performance.now() : C.lastMsg;
    for (const c of Object.values(charts)) c.clear();
    setSession(d.open ? d : { open: false });
    if (d.state) onState(d.state);
    renderPill();
  },
  message(topic, data) {
    C.lastMsg = performance.now();
    if (topic === "state") onState(data);
    else if (topic === "session") {
      C.open = true;
      setSession({ ...data, open: true });
    }
    renderPill();
  },
});
live.connect();
