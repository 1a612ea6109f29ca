// @ts-check
// The participant's questionnaire pages (the form and "skip these questions?"): they stay
// connected to /ws/participant/<token> so that
// - a form the clinician skips (or that is no longer the one due) closes at once: the
//   form is replaced by a message and the page returns to the task; nothing can be
//   submitted into a form the server has closed (a submission already on its way is
//   answered by the server: stored, or refused with a message, never both);
// - mouse control (the keyboard/mouse source), when this tab has it on, keeps the source
//   alive with a neutral input while the participant answers (the task page resumes
//   the mouse input when it is back), so the source is not reported lost meanwhile.
//
// The page element #q-live carries data-token, data-qid, data-block-index, data-occasion;
// after closing it gets data-closed="skipped" | "elsewhere".

import { LiveSocket } from "./ws.js";

const box = /** @type {HTMLElement} */ (document.getElementById("q-live"));
const token = box.dataset.token || "";
const mine = {
  id: box.dataset.qid || "",
  block_index: Number(box.dataset.blockIndex),
  occasion: Number(box.dataset.occasion || 0),
};
const RETURN_MS = 4000; // time to read the message before the task returns [ms]

/** @param {any} q the session's questionnaire {id, block_index, occasion} or null */
function isMine(q) {
  return !!q && q.id === mine.id && q.block_index === mine.block_index && (q.occasion || 0) === mine.occasion;
}

let submitted = false;
document.querySelectorAll("form").forEach((f) => f.addEventListener("submit", () => { submitted = true; }));

/** @param {"skipped" | "elsewhere"} why */
function close(why) {
  if (box.dataset.closed || submitted) return; // a submission on its way: the server answers
  box.dataset.closed = why;
  document.querySelectorAll("form button, form input, form textarea").forEach((e) => {
    /** @type {HTMLInputElement} */ (e).disabled = true;
  });
  const panel = document.querySelector("main .panel") || document.body;
  const msg = document.createElement("div");
  msg.className = "closed-box";
  msg.setAttribute("role", "alert");
  msg.id = "q-closed";
  msg.textContent = why === "skipped"
    ? "The experimenter has ended these questions. Nothing you typed here was recorded. The task continues in a moment."
    : "These questions are not open any more. The task continues in a moment.";
  const back = document.createElement("a");
  back.className = "button primary";
  back.href = `/p/${token}/task`;
  back.textContent = "Back to the task";
  back.id = "q-back";
  panel.replaceChildren(msg, back);
  setTimeout(() => location.assign(back.href), RETURN_MS);
}

/** @param {any} s a snapshot or "session" message */
function onSession(s) {
  if (!s || typeof s !== "object" || !("questionnaire" in s)) return;
  if (!isMine(s.questionnaire)) close("elsewhere");
}

const live = new LiveSocket(`/ws/participant/${token}`, {
  snapshot(d) {
    if (!d.open) return;
    onSession(d);
  },
  message(topic, data) {
    if (topic === "session") onSession(data);
    else if (topic === "events" && data && data.kind === "questionnaire_skipped") close("skipped");
    else if (topic === "events" && data && data.kind === "questionnaire_closed"
      && (data.questionnaire ?? mine.id) === mine.id && (data.occasion ?? mine.occasion) === mine.occasion) {
      // The one event both sides act on (answered, declined or skipped).
      close(data.outcome === "skipped" ? "skipped" : "elsewhere");
    }
  },
});
live.connect();

// Neutral mouse-control input while the form is open (see the header).
if (sessionStorage.getItem(`impedance-lab.mouse-control.${token}`) === "1") {
  let seq = 0;
  setInterval(() => live.send({ type: "virtual_emg", wrist: 0, cocontraction: 0, seq: seq++ }), 100);
}
