// @ts-check
// The participant's task canvas: the protocol's geometry fitted to the window, and the
// drawing of one frame (axis, target with its dwell ring, cue ring, cursor).
//
// Geometry (DESIGN §3.9, protocol [screen]): a horizontal wrist-angle axis, positive =
// flexion to the right; x = centre + angle_deg * px_per_deg (CSS px). Cursor = q_f, a
// green circle of cursor_radius_dp dp; target = a purple circle of target_radius_dp dp;
// 1 dp = px_per_dp CSS px. The protocol's values come from the canvas's data attributes.
//
// The screen fits (fit()): when the protocol's axis (+-axis_limit_deg at px_per_deg, plus
// room for its end labels) is wider than the window, everything is scaled by one factor
// `scale` < 1: px per degree and both radii, so target and cursor keep their sizes in
// degrees. After every fit the canvas carries data-scale, data-px-per-deg-used,
// data-axis-x0, data-axis-x1, data-targets-visible; after every drawn frame data-frames,
// data-cursor-x, data-target-x, data-cue-x (CSS px, "" if hidden).
//
// This module only draws what it is given: which phase shows what is the page's
// (participant.js), the positions come from the server's frames.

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

/**
 * Positions to draw at one display time [deg]; null: not drawn.
 * @typedef {{q: number | null, target: number | null, cue: number | null}} Positions
 */

/**
 * What one frame shows besides the positions.
 * @typedef {object} FrameLook
 * @property {boolean} show  draw target and cursor at all (the page's phase rule)
 * @property {boolean} cue  draw the cue ring (training-data acquisition)
 * @property {number} dwellProgress  the target's dwell ring, 0..1 of a full turn
 */

export class TaskCanvas {
  /** @param {HTMLCanvasElement} canvas */
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = /** @type {CanvasRenderingContext2D} */ (canvas.getContext("2d"));
    const d = canvas.dataset;
    this.pxPerDeg = Number(d.pxPerDeg) || 10;
    this.pxPerDp = Number(d.pxPerDp) || 1;
    this.cursorDp = Number(d.cursorRadiusDp) || 8;
    this.targetDp = Number(d.targetRadiusDp) || 6;
    this.limitDeg = Number(d.axisLimitDeg) || 80;
    /** @type {number[]} the protocol's targets [deg] (from the session message) */
    this.targetsDeg = [];
    this.scale = 1; // fit(): factor on the protocol's px sizes (<= 1)
    this.ppd = this.pxPerDeg; // px per degree in use = pxPerDeg * scale
    this.targetsVisible = true;
    this.frames = 0;
  }

  /** @param {unknown[]} targetsDeg the protocol's targets [deg]; non-numbers are dropped */
  setTargets(targetsDeg) {
    this.targetsDeg = /** @type {number[]} */ (targetsDeg.filter((v) => Number.isFinite(v)));
  }

  /** Half-width of the drawn axis [CSS px]. */
  spanPx() {
    return this.limitDeg * this.ppd;
  }

  /** Scale the protocol's geometry to the window (see the header); publishes the result. */
  fit() {
    const W = window.innerWidth;
    const half = Math.max(1, W / 2 - AXIS_MARGIN_PX);
    const want = this.limitDeg * this.pxPerDeg;
    this.scale = want > half ? half / want : 1;
    this.ppd = this.pxPerDeg * this.scale;
    // Every target with its whole circle inside the drawn axis and the window.
    const rDeg = (this.targetDp * this.pxPerDp) / this.pxPerDeg;
    const visibleDeg = Math.min(this.limitDeg, half / this.ppd);
    const far = this.targetsDeg.length ? Math.max(...this.targetsDeg.map(Math.abs)) : 0;
    this.targetsVisible = far + rDeg <= visibleDeg + 1e-9 && window.innerHeight >= 200;
    const d = this.canvas.dataset;
    d.scale = this.scale.toFixed(4);
    d.pxPerDegUsed = this.ppd.toFixed(4);
    d.axisX0 = this.xOf(-this.limitDeg).toFixed(1);
    d.axisX1 = this.xOf(this.limitDeg).toFixed(1);
    d.targetsVisible = String(this.targetsVisible);
  }

  /** The backing store at the device's pixel ratio, then fit(). */
  resize() {
    const dpr = window.devicePixelRatio || 1;
    this.canvas.width = Math.round(window.innerWidth * dpr);
    this.canvas.height = Math.round(window.innerHeight * dpr);
    this.ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    this.fit();
  }

  /** @param {number} deg @returns {number} x [CSS px] */
  xOf(deg) {
    return window.innerWidth / 2 + deg * this.ppd;
  }

  /** @param {number} cy the axis's y [CSS px] */
  drawAxis(cy) {
    const ctx = this.ctx;
    const x0 = this.xOf(-this.limitDeg);
    const x1 = this.xOf(this.limitDeg);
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
    for (let d = -Math.floor(this.limitDeg / 10) * 10; d <= this.limitDeg; d += 10) {
      const x = Math.round(this.xOf(d)) + 0.5;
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

  /** @param {number} x @param {number} y @param {number} r [CSS px] @param {string} fill */
  circle(x, y, r, fill) {
    const ctx = this.ctx;
    ctx.beginPath();
    ctx.arc(x, y, r, 0, Math.PI * 2);
    ctx.fillStyle = fill;
    ctx.fill();
  }

  /** A stroked arc from angle a0 to a1 [rad].
   * @param {number} x @param {number} y @param {number} r [CSS px]
   * @param {number} a0 @param {number} a1 @param {string} stroke */
  ring(x, y, r, a0, a1, stroke) {
    const ctx = this.ctx;
    ctx.beginPath();
    ctx.arc(x, y, r, a0, a1);
    ctx.strokeStyle = stroke;
    ctx.lineWidth = 3;
    ctx.stroke();
  }

  /** Draw one frame and publish what was drawn (see the header).
   * @param {Positions} s @param {FrameLook} look */
  draw(s, look) {
    const ctx = this.ctx;
    const W = window.innerWidth;
    const H = window.innerHeight;
    ctx.clearRect(0, 0, W, H);
    const cy = Math.round(H * 0.55);
    this.drawAxis(cy);
    const rCursor = this.cursorDp * this.pxPerDp * this.scale;
    const rTarget = this.targetDp * this.pxPerDp * this.scale;
    let tx = "";
    let cx = "";
    let ux = "";
    if (look.show && s.target !== null) {
      const x = this.xOf(s.target);
      const prog = look.dwellProgress;
      // clockwise from the top, a full turn when the dwell is complete
      if (prog > 0) this.ring(x, cy, rTarget + 6, -Math.PI / 2, -Math.PI / 2 + prog * Math.PI * 2, COLORS.dwell);
      this.circle(x, cy, rTarget, COLORS.target);
      tx = x.toFixed(1);
    }
    if (look.show && s.cue !== null && look.cue) {
      const x = this.xOf(s.cue);
      this.ring(x, cy, rCursor + 4, 0, Math.PI * 2, COLORS.cue);
      ux = x.toFixed(1);
    }
    if (look.show && s.q !== null) {
      const x = this.xOf(s.q);
      this.circle(x, cy, rCursor, COLORS.cursor);
      cx = x.toFixed(1);
    }
    this.frames += 1;
    const d = this.canvas.dataset;
    d.frames = String(this.frames);
    d.cursorX = cx;
    d.targetX = tx;
    d.cueX = ux;
  }
}
