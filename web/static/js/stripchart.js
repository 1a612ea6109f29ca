// @ts-check
// A small canvas strip chart: several series against time, the newest at the right.
//
//   const c = new StripChart(canvas, {series: [{name: "q_f", color: "#1f8a55"}], windowS: 10,
//                                     unit: "deg"});
//   c.push(t_s, {q_f: 12.3});   // any rate; drawing happens once per animation frame
//
// Values are kept in ring buffers (no allocation per sample). The y range follows the
// data in the window (with a little margin) unless `min`/`max` fix it; `minSpan` keeps
// flat signals from being blown up into noise.

/**
 * One series: `name` is its key in push()'s values, `dash` a canvas line dash [px].
 * @typedef {{name: string, label?: string, color: string, dash?: number[]}} Series
 */

/**
 * @typedef {object} ChartOptions
 * @property {Series[]} [series]
 * @property {number} [windowS]  the time shown [s] (10)
 * @property {number} [min]  fixed y minimum (else from the data)
 * @property {number} [max]  fixed y maximum
 * @property {number} [minSpan]  smallest y span (flat signals stay flat)
 * @property {string} [unit]
 */

const CAPACITY = 4096;
/** @type {Set<StripChart>} */
const charts = new Set();
let scheduled = false;

function frame() {
  scheduled = false;
  for (const c of charts) if (c.dirty) c.draw();
}

function schedule() {
  if (!scheduled) {
    scheduled = true;
    requestAnimationFrame(frame);
  }
}

class Ring {
  /** @param {number} n capacity */
  constructor(n) {
    this.t = new Float64Array(n);
    this.v = new Float64Array(n);
    this.n = n;
    this.start = 0;
    this.len = 0;
  }
  /** @param {number} t @param {number} v */
  push(t, v) {
    const i = (this.start + this.len) % this.n;
    this.t[i] = t;
    this.v[i] = v;
    if (this.len < this.n) this.len++;
    else this.start = (this.start + 1) % this.n;
  }
  clear() {
    this.start = 0;
    this.len = 0;
  }
  /** The k-th oldest sample. @param {number} k @returns {[number, number]} [t, v] */
  at(k) {
    const i = (this.start + k) % this.n;
    return [this.t[i], this.v[i]];
  }
}

/** A 1/2/5 x 10^n grid step giving about `target` lines over `span`.
 * @param {number} span @param {number} target */
function niceStep(span, target) {
  const raw = span / Math.max(1, target);
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  const m = raw / p;
  return (m < 1.5 ? 1 : m < 3 ? 2 : m < 7 ? 5 : 10) * p;
}

/** @param {number} v @param {number} step */
function fmt(v, step) {
  const digits = step >= 1 ? 0 : Math.min(3, Math.ceil(-Math.log10(step)));
  return v.toFixed(digits);
}

export class StripChart {
  /** @param {HTMLCanvasElement} canvas @param {ChartOptions} [opts] */
  constructor(canvas, opts = {}) {
    this.canvas = canvas;
    const ctx = canvas.getContext("2d");
    if (!ctx) throw new Error("no 2d canvas context");
    this.ctx = ctx;
    this.series = (opts.series || []).map((s) => ({ ...s, ring: new Ring(CAPACITY) }));
    this.windowS = opts.windowS || 10;
    this.fixedMin = opts.min;
    this.fixedMax = opts.max;
    this.minSpan = opts.minSpan || 1e-6;
    this.unit = opts.unit || "";
    /** @type {number | null} the newest time pushed [s] */
    this.tNow = null;
    this.dirty = true;
    this.width = 0;
    this.height = 0;
    this._resize();
    if (typeof ResizeObserver !== "undefined") {
      /** @type {ResizeObserver | undefined} */
      this._ro = new ResizeObserver(() => {
        this._resize();
        this.dirty = true;
        schedule();
      });
      this._ro.observe(canvas);
    }
    charts.add(this);
    schedule();
  }

  _resize() {
    const r = this.canvas.getBoundingClientRect();
    const dpr = window.devicePixelRatio || 1;
    this.width = Math.max(1, r.width);
    this.height = Math.max(1, r.height);
    this.canvas.width = Math.round(this.width * dpr);
    this.canvas.height = Math.round(this.height * dpr);
    this.ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  }

  /** Add one sample per named series at time t_s (missing or non-finite values are skipped).
   * @param {number} t [s] @param {Record<string, number | null | undefined>} values by series name */
  push(t, values) {
    if (!Number.isFinite(t)) return;
    if (this.tNow !== null && t < this.tNow - 1) this.clear(); // time went back: new session
    this.tNow = this.tNow === null ? t : Math.max(this.tNow, t);
    for (const s of this.series) {
      const v = values[s.name];
      if (typeof v === "number" && Number.isFinite(v)) s.ring.push(t, v);
    }
    this.dirty = true;
    schedule();
  }

  clear() {
    for (const s of this.series) s.ring.clear();
    this.tNow = null;
    this.dirty = true;
    schedule();
  }

  /** @param {string} name @returns {number | null} the series' newest value */
  latest(name) {
    const s = this.series.find((x) => x.name === name);
    if (!s || s.ring.len === 0) return null;
    return s.ring.at(s.ring.len - 1)[1];
  }

  /** The y range over the samples from t0 on. @param {number} t0 [s] @returns {[number, number]} */
  _range(t0) {
    let lo = Infinity;
    let hi = -Infinity;
    for (const s of this.series) {
      const r = s.ring;
      for (let k = 0; k < r.len; k++) {
        const [t, v] = r.at(k);
        if (t < t0) continue;
        if (v < lo) lo = v;
        if (v > hi) hi = v;
      }
    }
    if (this.fixedMin !== undefined) lo = this.fixedMin;
    if (this.fixedMax !== undefined) hi = this.fixedMax;
    if (!Number.isFinite(lo) || !Number.isFinite(hi)) return [-1, 1];
    if (hi - lo < this.minSpan) {
      const mid = (hi + lo) / 2;
      lo = mid - this.minSpan / 2;
      hi = mid + this.minSpan / 2;
    }
    const pad = (hi - lo) * 0.08;
    return [this.fixedMin !== undefined ? lo : lo - pad, this.fixedMax !== undefined ? hi : hi + pad];
  }

  draw() {
    this.dirty = false;
    const ctx = this.ctx;
    const W = this.width;
    const H = this.height;
    const left = 44;
    const right = 8;
    const top = 6;
    const bottom = 18;
    const pw = W - left - right;
    const ph = H - top - bottom;
    ctx.clearRect(0, 0, W, H);
    if (pw <= 10 || ph <= 10) return;
    const tEnd = this.tNow === null ? 0 : this.tNow;
    const t0 = tEnd - this.windowS;
    const [lo, hi] = this._range(t0);
    const x = (/** @type {number} */ t) => left + ((t - t0) / this.windowS) * pw;
    const y = (/** @type {number} */ v) => top + (1 - (v - lo) / (hi - lo)) * ph;

    ctx.font = "11px system-ui, sans-serif";
    ctx.textBaseline = "middle";
    ctx.lineWidth = 1;
    const step = niceStep(hi - lo, 4);
    ctx.strokeStyle = "#e6e8ee";
    ctx.fillStyle = "#7a8397";
    ctx.textAlign = "right";
    for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-12; v += step) {
      const yy = Math.round(y(v)) + 0.5;
      ctx.beginPath();
      ctx.moveTo(left, yy);
      ctx.lineTo(W - right, yy);
      ctx.stroke();
      ctx.fillText(fmt(Math.abs(v) < step / 1e6 ? 0 : v, step), left - 6, yy);
    }
    if (lo < 0 && hi > 0) {
      ctx.strokeStyle = "#c9ced8";
      const yy = Math.round(y(0)) + 0.5;
      ctx.beginPath();
      ctx.moveTo(left, yy);
      ctx.lineTo(W - right, yy);
      ctx.stroke();
    }
    ctx.textAlign = "center";
    ctx.textBaseline = "alphabetic";
    for (let s = 0; s <= this.windowS; s += 2) {
      const xx = Math.round(x(tEnd - s)) + 0.5;
      ctx.fillText(s === 0 ? "now" : `-${s} s`, xx, H - 4);
    }
    ctx.save();
    ctx.beginPath();
    ctx.rect(left, top, pw, ph);
    ctx.clip();
    ctx.lineWidth = 1.6;
    ctx.lineJoin = "round";
    for (const s of this.series) {
      const r = s.ring;
      if (r.len === 0) continue;
      ctx.strokeStyle = s.color;
      ctx.setLineDash(s.dash || []);
      ctx.beginPath();
      let started = false;
      for (let k = 0; k < r.len; k++) {
        const [t, v] = r.at(k);
        if (t < t0 - 0.5) continue;
        const px = x(t);
        const py = y(v);
        if (!started) {
          ctx.moveTo(px, py);
          started = true;
        } else ctx.lineTo(px, py);
      }
      ctx.stroke();
    }
    ctx.restore();
    ctx.setLineDash([]);
  }

  destroy() {
    charts.delete(this);
    if (this._ro) this._ro.disconnect();
  }
}

/** Build a chart block (title, legend, canvas) inside `parent` and return the chart.
 * @param {HTMLElement} parent @param {string} title @param {string} unit @param {Series[]} series
 * @param {ChartOptions} [opts] @returns {StripChart} */
export function addChart(parent, title, unit, series, opts = {}) {
  const box = document.createElement("div");
  box.className = "chart";
  const head = document.createElement("div");
  head.className = "head";
  const t = document.createElement("span");
  t.className = "t";
  t.textContent = unit ? `${title} [${unit}]` : title;
  const legend = document.createElement("span");
  legend.className = "legend";
  for (const s of series) {
    const item = document.createElement("span");
    const sw = document.createElement("i");
    sw.style.background = s.color;
    item.append(sw, document.createTextNode(s.label || s.name));
    legend.append(item);
  }
  head.append(t, legend);
  const canvas = document.createElement("canvas");
  canvas.setAttribute("role", "img");
  canvas.setAttribute("aria-label", `${title} over the last ${opts.windowS || 10} seconds`);
  box.append(head, canvas);
  parent.append(box);
  return new StripChart(canvas, { series, unit, ...opts });
}
