// @ts-check
// Side lists of the dashboard: sessions, participant/observer links, exports, protocols.

import { byId, el, errorText, getJSON, postJSON } from "./api.js";
import { $, S, hooks, message } from "./dash_common.js";

/** @typedef {import("./messages.js").SessionRow} SessionRow */
/** @typedef {import("./messages.js").ParticipantRow} ParticipantRow */
/** @typedef {import("./messages.js").LinkRow} LinkRow */
/** @typedef {import("./messages.js").ExportRow} ExportRow */

// ---------------------------------------------------------------- sessions, links, exports

export async function refreshSessions() {
  try {
    /** @type {[SessionRow[], ParticipantRow[]]} */
    const [sessions, participants] = await Promise.all([getJSON("/api/sessions"), getJSON("/api/participants")]);
    const list = $("sessions");
    list.replaceChildren();
    if (!sessions.length) list.append(el("li", { class: "empty", text: "No sessions yet." }));
    for (const s of sessions) {
      const btn = s.open
        ? el("span", { class: "badge info", text: s.phase || "open" })
        : el("button", { type: "button", class: "small", text: "Open", "aria-label": `Open session ${s.session_id}`,
          onclick: () => hooks.send({ type: "open_session", session_id: s.session_id }) });
      list.append(el("li", { class: s.open ? "current" : "" },
        el("div", { class: "grow" },
          el("div", { class: "title", text: s.participant_code }),
          el("div", { class: "sub mono", text: s.session_id })),
        btn));
    }
    const dl = $("participant-codes");
    dl.replaceChildren(...participants.map((p) => el("option", { value: p.code })));
  } catch (e) {
    message("cmd-msg", `Could not load sessions: ${errorText(e)}`, "bad");
  }
}

export async function refreshLinks() {
  try {
    const q = S.sessionId ? `?session_id=${encodeURIComponent(S.sessionId)}` : "";
    /** @type {LinkRow[]} */
    const links = await getJSON(`/api/links${q}`);
    const box = $("links");
    box.replaceChildren();
    for (const l of links) {
      if (l.role === "participant" && l.session_id !== S.sessionId) continue;
      const copy = el("button", { type: "button", class: "small", text: "Copy", onclick: async () => {
        try { await navigator.clipboard.writeText(l.url); copy.textContent = "Copied"; } catch { prompt("Copy the link:", l.url); }
      } });
      const open = el("a", { class: "button small", href: l.url, target: "_blank", rel: "noreferrer noopener", text: "Open" });
      const revoke = el("button", { type: "button", class: "small danger", text: "Revoke", onclick: async () => {
        if (!confirm(`Revoke this ${l.role} link? Anyone using it is disconnected.`)) return;
        try { await postJSON(`/api/links/${l.id}/revoke`); refreshLinks(); } catch (e) { message("cmd-msg", errorText(e), "bad"); }
      } });
      const state = l.active ? (l.role === "participant" ? (l.confirmed_utc ? "started" : "not started") : "active") : "revoked";
      box.append(el("div", { class: `link-row${l.active ? "" : " revoked"}`, "data-role": l.role },
        el("div", { class: "row" },
          el("span", { class: `badge ${l.role === "participant" ? "info" : ""}`, text: l.role }),
          el("span", { class: "muted grow", text: `${state}${l.session_id ? "" : " · any session"}` })),
        el("div", { class: "url", text: l.url, title: l.url }),
        l.active ? el("div", { class: "actions" }, copy, open, revoke) : null));
    }
    if (!box.children.length) box.append(el("p", { class: "empty", text: "No links yet." }));
  } catch (e) {
    message("cmd-msg", `Could not load links: ${errorText(e)}`, "bad");
  }
}

export async function refreshExports() {
  const list = $("exports");
  list.replaceChildren();
  if (!S.sessionId) return;
  try {
    /** @type {ExportRow[]} */
    const files = await getJSON(`/api/sessions/${S.sessionId}/exports`);
    for (const f of files.slice(0, 8)) {
      list.append(el("li", {},
        el("a", { class: "grow mono", href: f.url, download: f.name, text: f.name }),
        el("span", { class: "muted", text: `${(f.bytes / 1024).toFixed(0)} kB` })));
    }
  } catch { /* no exports yet */ }
}

export async function loadProtocols() {
  try {
    /** @type {string[]} protocol file names */
    const names = await getJSON("/api/protocols");
    const sel = byId("new-protocol", HTMLSelectElement);
    sel.replaceChildren(...names.map((n) => el("option", { value: n, text: n.replace(/\.toml$/, "") })));
    if (names.includes("paper.toml")) sel.value = "paper.toml";
  } catch (e) { message("cmd-msg", errorText(e), "bad"); }
}
