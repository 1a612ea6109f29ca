// Live websocket client: snapshot on (re)connect, per-topic sequence numbers,
// ping/pong, reconnection with backoff, commands with replies.
//
// Server messages: {type: "snapshot", seq: {topic: n}, data}, {type: topic, seq, data}
// for topic in state/events/progress/session/health, {type: "dropped", counts, total},
// {type: "ping", id}, {type: "result", id, ok, message, data}, {type: "error", code, message}.

const TOPICS = ["state", "events", "progress", "session", "health"];

export class LiveSocket {
  /**
   * @param {string} path  websocket path, e.g. "/ws/clinician"
   * @param {object} handlers  {snapshot(data), message(topic, data, seq), status(s, detail),
   *                            error(msg), dropped(msg)}
   */
  constructor(path, handlers = {}) {
    this.path = path;
    this.h = handlers;
    this.ws = null;
    this.seq = {};
    this.gaps = 0;
    this.backoffMs = 500;
    this.pending = new Map();
    this.nextId = 1;
    this.closedByUs = false;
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
    };
    ws.onmessage = (ev) => this._onMessage(ev.data);
    ws.onclose = (ev) => {
      for (const [, p] of this.pending) p.reject(new Error("connection closed"));
      this.pending.clear();
      if (ev.code === 4003 || ev.code === 4001 || ev.code === 1008) {
        this.stopped = ev.code !== 1008 || this._refusedTwice();
      }
      if (this.stopped) {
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
    this._refusals = (this._refusals || 0) + 1;
    return this._refusals >= 2;
  }

  _status(s, detail) {
    if (s === "open") this._refusals = 0;
    if (this.h.status) this.h.status(s, detail);
  }

  _onMessage(text) {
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

  send(obj) {
    if (!this.isOpen) return false;
    this.ws.send(JSON.stringify(obj));
    return true;
  }

  /** Send a command; resolves with the server's result {ok, message, data}. */
  command(cmd, timeoutMs = 15000) {
    const id = `c${this.nextId++}`;
    return new Promise((resolve, reject) => {
      if (!this.send({ type: "command", id, command: cmd })) {
        reject(new Error("not connected"));
        return;
      }
      this.pending.set(id, { resolve, reject });
      setTimeout(() => {
        if (this.pending.has(id)) {
          this.pending.delete(id);
          reject(new Error("no answer from the server"));
        }
      }, timeoutMs);
    });
  }

  /** Send a questionnaire or any request with an id; resolves with the result. */
  request(obj, timeoutMs = 15000) {
    const id = `r${this.nextId++}`;
    return new Promise((resolve, reject) => {
      if (!this.send({ ...obj, id })) {
        reject(new Error("not connected"));
        return;
      }
      this.pending.set(id, { resolve, reject });
      setTimeout(() => {
        if (this.pending.has(id)) {
          this.pending.delete(id);
          reject(new Error("no answer from the server"));
        }
      }, timeoutMs);
    });
  }
}
