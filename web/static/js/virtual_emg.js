// @ts-check
// Mouse/keyboard control of the participant page (the keyboard/mouse source): the page
// sends {type: "virtual_emg", wrist, cocontraction, seq} at 50 Hz while it is on.
//
// wrist in [-1, 1]: the mouse's x across the task's axis (or the arrow keys);
// cocontraction in [0, 1]: held Space ramps it up and release down (~0.3 s each way), the
// wheel sets a level that is kept for 1 s before it relaxes. The server renumbers seq per
// connection, so a reloaded page that counts from 0 again is not taken for a stale one.
//
// Whether it is on is a setting of this tab (sessionStorage, per link): it survives every
// page transition (task -> questionnaire -> task) and reloads.

/**
 * @typedef {object} VirtualEmgOptions
 * @property {string} token  the participant link's token (names the tab's setting)
 * @property {(msg: object) => void} send  sends one websocket message
 * @property {() => number} spanPx  half-width of the drawn axis [CSS px]
 */

export class VirtualEmg {
  /** @param {VirtualEmgOptions} opts */
  constructor(opts) {
    this.opts = opts;
    this.on = false;
    this.wrist = 0;
    this.cc = 0;
    this.space = false;
    this.seq = 0;
    this.wheelHold = 0; // ticks left to keep a wheel-set level
    /** @type {ReturnType<typeof setInterval> | undefined} */
    this.timer = undefined;
    this.ccMeter = /** @type {HTMLElement} */ (document.getElementById("vemg-cc"));
    this.help = /** @type {HTMLElement} */ (document.getElementById("vemg-help"));
    this.key = `impedance-lab.mouse-control.${opts.token}`;
  }

  start() {
    if (this.on) return;
    this.on = true;
    this.help.hidden = false;
    this.timer = setInterval(() => this.tick(), 20); // 50 Hz
  }

  stop() {
    this.on = false;
    this.help.hidden = true;
    clearInterval(this.timer);
  }

  tick() {
    if (this.space) this.cc = Math.min(1, this.cc + 0.07);
    else if (this.wheelHold <= 0) this.cc = Math.max(0, this.cc - 0.07);
    if (this.wheelHold > 0) this.wheelHold -= 1;
    this.ccMeter.style.width = `${this.cc * 100}%`;
    this.sendNow();
  }

  /** Send the present signals at once (when on), outside the 50 Hz beat. */
  sendNow() {
    if (!this.on) return;
    this.opts.send({ type: "virtual_emg", wrist: this.wrist, cocontraction: +this.cc.toFixed(3), seq: this.seq++ });
  }

  /**
   * Wire the tab's setting to ``toggle`` (restored now, stored on change) and the mouse,
   * wheel and keys to the signals.
   * @param {HTMLInputElement} toggle
   */
  attach(toggle) {
    toggle.addEventListener("change", () => {
      // A setting of this tab: the questionnaire page and the next task page read it back.
      sessionStorage.setItem(this.key, toggle.checked ? "1" : "0");
      if (toggle.checked) this.start();
      else this.stop();
    });
    window.addEventListener("mousemove", (ev) => {
      this.wrist = Math.max(-1, Math.min(1, (ev.clientX - window.innerWidth / 2) / this.opts.spanPx()));
    });
    window.addEventListener("wheel", (ev) => {
      if (!this.on) return;
      this.cc = Math.max(0, Math.min(1, this.cc - Math.sign(ev.deltaY) * 0.1));
      this.wheelHold = 50; // keep a wheel-set level for 1 s before it relaxes
    }, { passive: true });
    window.addEventListener("keydown", (ev) => {
      if (!this.on) return;
      if (ev.code === "Space") {
        this.space = true;
        ev.preventDefault();
      } else if (ev.key === "ArrowLeft" || ev.key === "ArrowRight") {
        this.wrist = Math.max(-1, Math.min(1, this.wrist + (ev.key === "ArrowRight" ? 0.05 : -0.05)));
      }
    });
    window.addEventListener("keyup", (ev) => {
      if (ev.code === "Space") this.space = false;
    });
  }

  /**
   * Turn on again if this tab had it on (after a reload or a questionnaire).
   * @param {HTMLInputElement} toggle
   */
  restore(toggle) {
    if (sessionStorage.getItem(this.key) === "1") {
      toggle.checked = true;
      this.start();
    }
  }
}
