// The console page: live stream in, controls out.  Every control goes to the console
// server, which forwards it to the node's own parameter or service; the answer (or the
// node's refusal and its reason) is shown as it comes back.
'use strict';

const TOKEN = new URLSearchParams(location.search).get('token') || '';
const DEG = 180 / Math.PI;
const MUSCLES = ['hip flex', 'hip ext', 'knee ext', 'knee flex', 'rect fem', 'hamstr'];
const $ = (id) => document.getElementById(id);

// What the browser tests read (and an operator can inspect in the dev tools).
const stats = window.consoleStats = {
  frames: 0, samples: 0, lastSampleT: null, lastFrameAt: null, lags: [], draws: 0,
  connected: false, lastFrame: null,
  // Script time (s) spent on frames (parse, charts' data, panels) and on redraws.
  frameScriptS: 0, drawScriptS: 0,
};

let charts = null;
let pressureChart = null;
let dirty = false;
let drawPending = false;
let latestT = null;
let lastFrame = null;
let inputsFilled = false;
let lagShownAt = -Infinity;
const LAG_TEXT_PERIOD_S = 0.25;

async function api(method, path, body) {
  const opts = { method, headers: { 'X-Airgait-Token': TOKEN } };
  if (body !== undefined) {
    opts.headers['Content-Type'] = 'application/json';
    opts.body = JSON.stringify(body);
  }
  try {
    const r = await fetch(path, opts);
    const data = await r.json().catch(() => ({ ok: false, message: `HTTP ${r.status}` }));
    if (data.ok === undefined) data.ok = r.ok;
    return data;
  } catch (e) {
    return { ok: false, message: `console server unreachable: ${e}` };
  }
}

function show(el, res) {
  el.textContent = res.message || (res.ok ? 'done' : 'failed');
  el.className = 'result ' + (res.ok ? 'ok' : 'bad');
}

function fmt(v, digits, unit) {
  return (v === null || v === undefined) ? '–' : `${v.toFixed(digits)} ${unit}`;
}

// Panels are written only where their text changes: an unchanged write still costs the
// page a style and layout pass, at every frame.
function setText(el, text) {
  if (el.textContent !== text) el.textContent = text;
}

function setClass(el, cls) {
  if (el.className !== cls) el.className = cls;
}

function setState(el, text, level) {
  setText(el, text);
  setClass(el, level === 'ok' ? 'state-ok' : level === 'warn' ? 'state-warn'
    : level === 'bad' ? 'state-bad' : '');
}

// -- live stream --------------------------------------------------------------------------

function connect() {
  const es = new EventSource('/api/stream' + (TOKEN ? `?token=${encodeURIComponent(TOKEN)}` : ''));
  es.onopen = () => { stats.connected = true; };
  es.onmessage = (ev) => onMessage(ev.data);
  es.onerror = () => {
    stats.connected = false;
    $('link').textContent = 'no live data: reconnecting…';
    $('link').className = 'pill bad';
  };
}

function onMessage(data) {
  const t0 = performance.now();
  onFrame(JSON.parse(data));
  stats.frameScriptS += (performance.now() - t0) / 1000;
}

function onFrame(f) {
  const now = Date.now() / 1000;
  stats.frames++;
  stats.lastFrameAt = now;
  stats.lastFrame = f;
  lastFrame = f;
  if (f.full) { charts.forEach((c) => c.clear()); }
  for (const s of f.samples) {
    const [t, rh, rk, mh, mk] = s;
    charts[0].push(t, [rh * DEG, mh * DEG]);
    charts[1].push(t, [rk * DEG, mk * DEG]);
    stats.samples++;
  }
  if (f.latest_sample_s !== null) {
    latestT = f.latest_sample_s;
    stats.lastSampleT = latestT;
    if (!f.full) {
      stats.lags.push(now - latestT);
      if (stats.lags.length > 500) stats.lags.shift();
    }
  }
  const age = f.latest_sample_s === null ? null : now - f.latest_sample_s;
  setText($('link'), age === null ? 'live: no controller_state yet'
    : age > 1 ? `live: last sample ${age.toFixed(1)} s ago` : 'live');
  setClass($('link'), 'pill ' + (age !== null && age < 1 ? 'ok' : 'bad'));
  // The lag as a number for a person to read: four times a second, not at every frame.
  if (now - lagShownAt >= LAG_TEXT_PERIOD_S) {
    lagShownAt = now;
    setText($('lag'), age === null ? '' : `${(age * 1000).toFixed(0)} ms behind · ` +
      `${f.stream ? f.stream.clients : 0} page(s)`);
  }
  updatePanels(f);
  dirty = true;
  // One redraw per frame as frames arrive (the stream sets the refresh rate, and a tab
  // whose animation frames are throttled still refreshes); frames that arrive in a burst
  // after a stall are drawn once, so the page catches up instead of drawing the past.
  if (!drawPending) { drawPending = true; setTimeout(redraw, 0); }
}

function redraw() {
  drawPending = false;
  if (dirty && latestT !== null) {
    const t0 = performance.now();
    charts.forEach((c) => c.draw(latestT));
    const f = lastFrame;
    const cmd = f.pressure_command_pa, est = f.pressure_estimate_pa;
    const groups = MUSCLES.map((_, i) => [cmd ? cmd[i] / 1000 : null, est ? est[i] / 1000 : null]);
    pressureChart.draw(groups, f.clamped);
    stats.draws++;
    dirty = false;
    stats.drawScriptS += (performance.now() - t0) / 1000;
  }
}

// -- panels -------------------------------------------------------------------------------

function updatePanels(f) {
  const c = f.controller;
  if (c) {
    setText($('ctl-mode'), c.mode);
    setState($('ctl-commanding'), c.commanding ? 'yes' : 'no', c.commanding ? 'ok' : 'warn');
    setText($('ctl-status'), c.status);
    // Below 1 the law is holding back its PD correction on the slew limit.
    const g = c.feedback_gain;
    setState($('ctl-gain'), g === null || g === undefined ? '–' : g.toFixed(2),
      g !== null && g !== undefined && g < 0.995 ? 'warn' : 'ok');
  }
  const b = f.bridge;
  const estopBtn = $('estop');
  if (b) {
    const v = b.values;
    setText($('bridge-name'), b.name);
    setState($('br-message'), b.stale ? `no /diagnostics for ${b.age_s.toFixed(0)} s` : b.message,
      b.stale ? 'bad' : ['ok', 'warn', 'bad', 'bad'][b.level] || 'bad');
    setText($('br-lifecycle'), v.lifecycle_state || '–');
    setState($('br-watchdog'), v.watchdog || '–', v.watchdog === 'commanding' ? 'ok' : 'warn');
    const latched = v.estop === 'latched';
    setState($('br-estop'), latched ? `LATCHED: ${v.estop_reason}` : (v.estop || '–'),
      latched ? 'bad' : 'ok');
    setText($('br-rate'), v.loop_rate_hz ? `${v.loop_rate_hz} Hz (of ${v.nominal_rate_hz || '?'})` : '–');
    estopBtn.classList.toggle('latched', latched);
    $('banner').classList.toggle('hidden', !latched);
    if (latched) setText($('banner'), `EMERGENCY STOP LATCHED (${v.estop_reason}): all muscles vented.`);
  }
  const m = f.metrics || {};
  for (const j of ['hip', 'knee']) {
    setText($(`trk-${j}-rmse`), m[j] ? fmt(m[j].rmse_deg, 2, '°') : '–');
    setText($(`trk-${j}-shift`), m[j] ? fmt(m[j].time_shift_ms, 0, 'ms') : '–');
  }
  setText($('trk-window'), m.window_s ? `last ${m.cycles} cycles (${m.window_s.toFixed(1)} s)` : '');
  setText($('trk-status'), m.status === 'ok' ? '' : (m.status || ''));
  const gait = (f.controls || {}).gait, ctl = (f.controls || {}).controller;
  if (gait && gait.values) {
    const walking = gait.values.walking;
    setText($('walk-state'), walking === true ? 'walking' : walking === false ? 'standing' : '');
    const latched = b && b.values.estop === 'latched';
    $('reset-open').disabled = !(latched && walking === false);
    $('reset-open').title = latched && walking !== false ? 'stop walking first' : '';
    for (const [name, r] of Object.entries(gait.ranges || {})) {
      const el = $(`rg-${name}`);
      if (el && r.min !== undefined) setText(el, `${r.min}–${r.max}`);
    }
  }
  if (ctl && ctl.ranges && ctl.ranges.base_force_n) {
    const r = ctl.ranges.base_force_n;
    setText($('rg-base_force_n'), `${r.min}–${r.max}`);
  }
  if (!inputsFilled && gait && ctl && gait.values.period_s !== undefined &&
      ctl.values.mode !== undefined) {
    $('in-period').value = gait.values.period_s;
    $('in-amplitude').value = gait.values.amplitude_scale;
    $('in-mode').value = ctl.values.mode;
    $('in-base-force').value = ctl.values.base_force_n;
    inputsFilled = true;
  }
  const rec = f.recording;
  setText($('rec-state'), rec ? `recording ${rec.name} (${(Date.now() / 1000 - rec.started_unix_s).toFixed(0)} s)` : '');
  $('rec-start').disabled = !!rec;
  $('rec-stop').disabled = !rec;
}

// -- controls -----------------------------------------------------------------------------

async function estop(ev) {
  // Straight to the server, before any page update.  The press time is the event's
  // (what the browser tests time the vent from).
  stats.estopClickedAt = (performance.timeOrigin + ev.timeStamp) / 1000;
  const res = await api('POST', '/api/estop');
  stats.estopResult = res;
  const banner = $('banner');
  banner.classList.remove('hidden');
  banner.textContent = res.ok ? 'EMERGENCY STOP LATCHED: all muscles vented.' : res.message;
  show($('result'), res);
}

async function applyControl(spec) {
  const [node, name, inputId] = spec.split('/');
  const el = $(inputId);
  let value = el.value;
  if (el.type === 'number') {
    if (value.trim() === '' || !Number.isFinite(Number(value))) {
      show($('result'), { ok: false, message: `${name}: enter a number` });
      return;
    }
    value = Number(value);
  }
  show($('result'), await api('POST', '/api/param', { node, name, value }));
}

async function refreshTrials() {
  const res = await api('GET', '/api/trials');
  if (!res.ok) return;
  const body = $('trials').querySelector('tbody');
  body.textContent = '';
  for (const t of res.trials) {
    const tr = document.createElement('tr');
    tr.dataset.trial = t.id;
    const fig = t.figures || {};
    const cell = (text) => { const td = document.createElement('td'); td.textContent = text; tr.appendChild(td); return td; };
    cell(t.name);
    cell(t.notes || '');
    cell(t.state + (t.error ? `: ${t.error}` : ''));
    for (const j of ['hip', 'knee']) {
      const td = cell(fig[j] ? `${fig[j].rmse_deg.toFixed(2)}° / ${fig[j].time_shift_ms === null ? 'n/a' : fig[j].time_shift_ms.toFixed(0) + ' ms'}` : '–');
      td.className = `fig-${j}`;
    }
    const td = cell('');
    if (t.has_figure) {
      const img = document.createElement('img');
      img.src = `/api/trials/${encodeURIComponent(t.id)}/excursion.png` + (TOKEN ? `?token=${encodeURIComponent(TOKEN)}` : '');
      img.alt = `excursion of ${t.name}`;
      td.appendChild(img);
    }
    body.appendChild(tr);
  }
}

function setup() {
  charts = [
    new LineChart($('chart-hip'), { windowS: 10, yMin: -15, yMax: 35, series: [
      { name: 'reference', color: '#2563eb', width: 2 }, { name: 'measured', color: '#dc2626', width: 2 }] }),
    new LineChart($('chart-knee'), { windowS: 10, yMin: -5, yMax: 70, series: [
      { name: 'reference', color: '#2563eb', width: 2 }, { name: 'measured', color: '#dc2626', width: 2 }] }),
  ];
  pressureChart = new BarChart($('chart-pressure'), { labels: MUSCLES, max: 600, colors: ['#111827', '#f59e0b'] });
  // On the press, not the release; a keyboard activation (click without a pointer) too.
  $('estop').addEventListener('pointerdown', (ev) => { if (ev.button === 0) estop(ev); });
  $('estop').addEventListener('click', (ev) => { if (ev.detail === 0) estop(ev); });
  $('walk-start').addEventListener('click', async () => show($('result'), await api('POST', '/api/walk', { walking: true })));
  $('walk-stop').addEventListener('click', async () => show($('result'), await api('POST', '/api/walk', { walking: false })));
  document.querySelectorAll('[data-apply]').forEach((b) => b.addEventListener('click', () => applyControl(b.dataset.apply)));
  $('reset-open').addEventListener('click', () => { $('reset-confirm').classList.remove('hidden'); $('reset-check').checked = false; $('reset-do').disabled = true; });
  $('reset-cancel').addEventListener('click', () => $('reset-confirm').classList.add('hidden'));
  $('reset-check').addEventListener('change', () => { $('reset-do').disabled = !$('reset-check').checked; });
  $('reset-do').addEventListener('click', async () => {
    $('reset-confirm').classList.add('hidden');
    show($('result'), await api('POST', '/api/reset', { confirm: 'reset' }));
  });
  $('rec-start').addEventListener('click', async () => {
    show($('rec-result'), await api('POST', '/api/record/start', { name: $('rec-name').value, notes: $('rec-notes').value }));
  });
  $('rec-stop').addEventListener('click', async () => {
    show($('rec-result'), await api('POST', '/api/record/stop'));
    refreshTrials();
  });
  connect();
  refreshTrials();
  setInterval(refreshTrials, 2000);
}

document.addEventListener('DOMContentLoaded', setup);
