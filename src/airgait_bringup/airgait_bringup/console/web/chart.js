// A small scrolling line chart and a grouped bar chart on <canvas>, no library.
'use strict';

/** Lines over the last `windowS` seconds of time `t` (s); y in the unit of the data. */
class LineChart {
  constructor(canvas, opts) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.windowS = opts.windowS || 10;
    this.series = opts.series;            // [{name, color, width}]
    this.yMin = opts.yMin; this.yMax = opts.yMax;
    this.unit = opts.unit || '';
    this.t = [];
    this.values = this.series.map(() => []);
    this.draws = 0;
  }

  /** Append samples [t, v0, v1, ...] with t rising; a second past the window they go. */
  push(t, vals) {
    const last = this.t.length ? this.t[this.t.length - 1] : -Infinity;
    if (!(t > last)) return;
    this.t.push(t);
    vals.forEach((v, i) => this.values[i].push(v));
    // Trimmed in batches (a second's worth past the window), not at every sample: each
    // trim moves the whole history.
    const cut = t - this.windowS - 1;
    if (this.t[0] < cut) {
      let n = 0;
      while (n < this.t.length && this.t[n] < t - this.windowS) n++;
      this.t.splice(0, n); this.values.forEach((a) => a.splice(0, n));
    }
  }

  clear() { this.t = []; this.values = this.series.map(() => []); }

  /** The y range of the fixed scale and of the data from time `t0` (s) on. */
  _range(t0) {
    let lo = this.yMin, hi = this.yMax;
    let k0 = 0;
    while (k0 < this.t.length && this.t[k0] < t0) k0++;
    for (const arr of this.values) {
      for (let k = k0; k < arr.length; k++) {
        const v = arr[k];
        if (v === null) continue;
        if (v < lo) lo = v; if (v > hi) hi = v;
      }
    }
    return [lo, hi];
  }

  draw(tNow) {
    const { ctx, canvas } = this;
    const w = canvas.width, h = canvas.height, left = 48, right = 8, top = 8, bottom = 22;
    ctx.clearRect(0, 0, w, h);
    const t1 = tNow, t0 = tNow - this.windowS;
    const [lo, hi] = this._range(t0);
    const x = (t) => left + (t - t0) / (t1 - t0) * (w - left - right);
    const y = (v) => top + (hi - v) / (hi - lo) * (h - top - bottom);
    ctx.font = '12px system-ui, sans-serif';
    ctx.strokeStyle = '#e5e7eb'; ctx.fillStyle = '#6b7280'; ctx.lineWidth = 1;
    const step = niceStep((hi - lo) / 4);
    for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9; v += step) {
      ctx.beginPath(); ctx.moveTo(left, y(v)); ctx.lineTo(w - right, y(v)); ctx.stroke();
      ctx.fillText(v.toFixed(step < 1 ? 1 : 0), 4, y(v) + 4);
    }
    for (let s = Math.ceil(t0); s <= t1; s += 1) {
      const age = Math.round(t1 - s);
      if (age % 2) continue;
      ctx.beginPath(); ctx.moveTo(x(s), top); ctx.lineTo(x(s), h - bottom); ctx.stroke();
      ctx.fillText(age === 0 ? 'now' : `-${age} s`, x(s) - 12, h - 6);
    }
    this.series.forEach((s, i) => {
      const vals = this.values[i];
      ctx.strokeStyle = s.color; ctx.lineWidth = s.width || 2;
      ctx.beginPath();
      // A point less than a pixel from the last one drawn adds nothing to the line but
      // its cost (200 samples/s over a 10 s window is more than two per pixel column);
      // the last point of a run is always drawn, so the line ends where the data do.
      let pen = false, px = 0, py = 0;
      const n = this.t.length;
      for (let k = 0; k < n; k++) {
        const v = vals[k];
        if (v === null || this.t[k] < t0) { pen = false; continue; }
        const xk = x(this.t[k]), yk = y(v);
        if (!pen) {
          ctx.moveTo(xk, yk);
        } else {
          const endOfRun = k === n - 1 || vals[k + 1] === null;
          if (!endOfRun && (xk - px) ** 2 + (yk - py) ** 2 < 1) continue;
          ctx.lineTo(xk, yk);
        }
        pen = true; px = xk; py = yk;
      }
      ctx.stroke();
    });
    this.draws++;
  }
}

/** Six groups of two bars (command, estimate) on a fixed scale. */
class BarChart {
  constructor(canvas, opts) {
    this.canvas = canvas; this.ctx = canvas.getContext('2d');
    this.labels = opts.labels; this.max = opts.max; this.colors = opts.colors;
    this.draws = 0;
  }

  draw(groups, flags) {
    const { ctx, canvas } = this;
    const w = canvas.width, h = canvas.height, left = 48, bottom = 34, top = 8;
    ctx.clearRect(0, 0, w, h);
    ctx.font = '12px system-ui, sans-serif';
    const y = (v) => top + (1 - Math.min(Math.max(v / this.max, 0), 1)) * (h - top - bottom);
    ctx.strokeStyle = '#e5e7eb'; ctx.fillStyle = '#6b7280';
    for (let v = 0; v <= this.max + 1e-9; v += this.max / 4) {
      ctx.beginPath(); ctx.moveTo(left, y(v)); ctx.lineTo(w, y(v)); ctx.stroke();
      ctx.fillText(v.toFixed(0), 4, y(v) + 4);
    }
    const gw = (w - left) / this.labels.length;
    this.labels.forEach((label, i) => {
      const x0 = left + i * gw + gw * 0.15, bw = gw * 0.32;
      (groups[i] || []).forEach((v, j) => {
        if (v === null || v === undefined) return;
        ctx.fillStyle = this.colors[j];
        ctx.fillRect(x0 + j * bw, y(v), bw - 3, y(0) - y(v));
      });
      ctx.fillStyle = flags && flags[i] ? '#b91c1c' : '#374151';
      ctx.fillText(label + (flags && flags[i] ? ' (clamped)' : ''), left + i * gw + 6, h - 18);
      const cmd = (groups[i] || [])[0];
      if (cmd !== null && cmd !== undefined) {
        ctx.fillStyle = '#6b7280'; ctx.fillText(cmd.toFixed(0), left + i * gw + 6, h - 4);
      }
    });
    this.draws++;
  }
}

function niceStep(raw) {
  const p = Math.pow(10, Math.floor(Math.log10(raw || 1)));
  const m = raw / p;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}
