// @ts-check
// Live websocket client: snapshot on (re)connect, per-topic sequence numbers,
// ping/pong, reconnection with backoff, commands with replies.
//
// A command whose socket closes before its answer is sent again, unchanged, once the
// socket is open again (until its timeout): the page cannot know whether it ran. Its
// idempotency_key (random per page load) makes the server run it once and answer the
// copy with the first one's result (server/api/_replies.py).
//
// Server messages: {type: "snapshot", seq: {topic: n}, data}, {type: topic, seq, data}
// for topic in state/events/progress/session/health, {type: "dropped", counts, total},
// {type: "ping", id}, {type: "result", id, ok, message, data}, {type: "error", code, message}.

/** @typedef {import("./messages.js").CommandResult} CommandResult */
/** @typedef {"connecting" | "open" | "closed" | "stopped"} SocketStatus */

/** @typedef {"state" | "events" | "progress" | "session" | "health"} Topic */

/**
 * @typedef {object} Handlers
 * @property {(data: import("./messages.js").Snapshot, msg: any) => void} [snapshot]
 * @property {(topic: Topic, data: any, seq: number) => void} [message]  data by topic:
 *   state StateFrame, events LiveEvent, progress Progress, session SessionInfo,
 *   health Health (messages.js); the handlers' own functions take them typed
 * @property {(s: SocketStatus, detail?: number) => void} [status]  detail: the close code
 * @property {(msg: {type: "error", id?: string, code?: string, message: string}) => void} [error]
 * @property {(msg: {type: "dropped", counts: Record<string, number>, total: number}) => void} [dropped]
 */

/** @type {readonly string[]} */
const TOPICS = ["state", "events", "progress", "session", "health"];

export class LiveSocket {
  /**
   * @param {string} path  websocket path, e.g. "/ws/clinician"
   * @param {Handlers} handlers
   */
  constructor(path, handlers = {}) {
    this.path = path;
    this.h = handlers;
    /** @type {WebSocket | null} */
    this.ws = null;
    /** @type {Record<string, number>} last sequence number per topic */
    this.seq = {};
    this.gaps = 0;
    this.backoffMs = 500;
    /** @type {Map<string, {resolve: (r: CommandResult) => void, reject: (e: Error) => void, frame?: string}>} */
    this.pending = new Map();
    this.nextId = 1;
    this.pageKey = randomKey();
    this.closedByUs = false;
    this._refusals = 0; // refused handshakes in a row
    this.stopped = false; // revoked / logged out: do not reconnect
  }

  url() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    return `${proto}//${location.host}${this.path}`;
  }

  connect() {
    if (this.stopped) return;
    this._status("connecting");
    const ws = new WebSocket(this.url());
    this.ws = ws;
    ws.onopen = () => {
      this.backoffMs = 500;
      this._status("open");
      // Commands left without an answer by the last socket: the same frames again.
      for (const [, p] of this.pending) if (p.frame) ws.send(p.frame);
    };
    ws.onmessage = (ev) => this._onMessage(ev.data);
    ws.onclose = (ev) => {
      if (ev.code === 4003 || ev.code === 4001 || ev.code === 1008) {
        this.stopped = ev.code !== 1008 || this._refusedTwice();
      }
      if (this.stopped) {
        for (const [, p] of this.pending) p.reject(new Error("connection closed"));
        this.pending.clear();
        this._status("stopped", ev.code);
        return;
      }
      this._status("closed", ev.code);
      const wait = this.backoffMs;
      this.backoffMs = Math.min(this.backoffMs * 2, 8000);
      setTimeout(() => this.connect(), wait);
    };
  }

  _refusedTwice() {
    // A refused handshake (1008) twice in a row means the credential is gone.
    this._refusals += 1;
    return this._refusals >= 2;
  }

  /** @param {SocketStatus} s @param {number} [detail] */
  _status(s, detail) {
    if (s === "open") this._refusals = 0;
    if (this.h.status) this.h.status(s, detail);
  }

  /** @param {string} text */
  _onMessage(text) {
    /** @type {any} a server message (see the header), checked field by field below */
    let msg;
    try {
      msg = JSON.parse(text);
    } catch {
      return;
    }
    const t = msg.type;
    if (t === "snapshot") {
      this.seq = { ...(msg.seq || {}) };
      if (this.h.snapshot) this.h.snapshot(msg.data || {}, msg);
    } else if (TOPICS.includes(t)) {
      const last = this.seq[t];
      if (t !== "state" && last !== undefined && msg.seq > last + 1) this.gaps += msg.seq - last - 1;
      if (last !== undefined && msg.seq <= last) return; // older than what we have
      this.seq[t] = msg.seq;
      if (this.h.message) this.h.message(t, msg.data, msg.seq);
    } else if (t === "ping") {
      this.send({ type: "pong", id: msg.id });
    } else if (t === "result") {
      const p = this.pending.get(msg.id);
      if (p) {
        this.pending.delete(msg.id);
        p.resolve(msg);
      }
    } else if (t === "error") {
      const p = msg.id !== undefined ? this.pending.get(msg.id) : undefined;
      if (p) {
        this.pending.delete(msg.id);
        p.resolve({ ok: false, message: msg.message, code: msg.code });
      } else if (this.h.error) this.h.error(msg);
    } else if (t === "dropped") {
      if (this.h.dropped) this.h.dropped(msg);
    }
  }

  get isOpen() {
    return this.ws !== null && this.ws.readyState === WebSocket.OPEN;
  }

  /** Send one message now; false (nothing sent) while the socket is not open.
   * @param {object} obj @returns {boolean} */
  send(obj) {
    if (!this.ws || this.ws.readyState !== WebSocket.OPEN) return false;
    this.ws.send(JSON.stringify(obj));
    return true;
  }

  /** Send a command; resolves with the server's result {ok, message, data}. A socket
   * that closes first does not fail it: it is sent again on the next socket (above),
   * and fails only when no answer came within ``timeoutMs``.
   * @param {{type: string, [k: string]: unknown}} cmd @param {number} [timeoutMs]
   * @returns {Promise<CommandResult>} */
  command(cmd, timeoutMs = 15000) {
    const n = this.nextId++;
    const id = `c${n}`;
    const frame = JSON.stringify({ type: "command", id, idempotency_key: `${this.pageKey}-${n}`, command: cmd });
    return new Promise((resolve, reject) => {
      const ws = this.ws;
      if (!ws || ws.readyState !== WebSocket.OPEN) {
        reject(new Error("not connected"));
        return;
      }
      ws.send(frame);
      this.pending.set(id, { resolve, reject, frame });
      setTimeout(() => {
        if (this.pending.has(id)) {
          this.pending.delete(id);
          reject(new Error("no answer from the server (the log shows whether it ran)"));
        }
      }, timeoutMs);
    });
  }
}

/** 24 random characters of [0-9a-f]: this page load's part of its commands' keys. */
function randomKey() {
  const bytes = new Uint8Array(12);
  crypto.getRandomValues(bytes);
  return Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
}
