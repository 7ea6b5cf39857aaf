// epsil live dashboard: frames from /api/stream (server-sent events, common/dashboard/frame.h),
// drawn with dygraphs. Each display bin holds the min and max of its cycles per channel: both
// are drawn, in the order they happened, so a one-cycle spike still shows.
'use strict';

const WINDOW_S = 20;          // strip chart width
const REDRAW_MS = 250;
const LEFT = '#1f5fbf', LEFT_T = '#0b2e6b', RIGHT = '#c0392b', RIGHT_T = '#6b1209';
const R2D = 180 / Math.PI;
const TOPIC_COLOURS = ['#222222', '#1f5fbf', '#c0392b', '#7b3fa0', '#2e8b57', '#c98a00', '#00838f', '#8d5524',
  '#e377c2', '#7f7f7f', '#17becf', '#bcbd22', '#5b6ee1', '#d35400'];

let ch = {};                  // channel name -> index in the frame's arrays
let rows = [];                // [t_s, v0 .. vN-1] two per bin (earlier, later extreme)
let binW = 0.02;
let frames = 0, binsDrawn = 0, lastBin = null, lastFrame = null;
let drawnSamples = { rack_pos_m: [], sw_angle_rad: [] };
let latRows = [], missRows = [], topicNames = [], lastStatusT = -1;
let dirty = false;
const session = Math.random().toString(36).slice(2, 10);   // tells one page load from another

function v(r, name, scale) {
  const x = r[1 + ch[name]];
  return x === null || x === undefined ? null : x * (scale || 1);
}

// the charts: columns of the row (with a display scale), labels with units, per-side colours
const charts = [
  { id: 'wheel', ylabel: 'wheel angle [deg]', y2label: 'wheel torque [N\u00b7m]',
    series: [['wheel angle [deg]', 'sw_angle_rad', R2D, '#222'], ['wheel torque [N\u00b7m]', 'sw_torque_Nm', 1, '#2e8b57', 'y2']] },
  { id: 'rack', ylabel: 'rack position [mm]',
    series: [['rack position [mm]', 'rack_pos_m', 1000, '#7b3fa0']] },
  { id: 'left', ylabel: 'tie-rod force [N]', y2label: 'eq. 19 error [%]',
    series: [['target L [N]', 'target_left_N', 1, LEFT_T, null, true], ['load cell L [N]', 'loadcell_left_N', 1, LEFT],
             ['eq. 19 error L [%]', 'eq19_left', 100, '#7fa7e0', 'y2']] },
  { id: 'right', ylabel: 'tie-rod force [N]', y2label: 'eq. 19 error [%]',
    series: [['target R [N]', 'target_right_N', 1, RIGHT_T, null, true], ['load cell R [N]', 'loadcell_right_N', 1, RIGHT],
             ['eq. 19 error R [%]', 'eq19_right', 100, '#e89a90', 'y2']] },
  { id: 'vehicle', ylabel: 'speed [km/h]', y2label: 'lateral acceleration [m/s\u00b2]',
    series: [['speed [km/h]', 'speed_mps', 3.6, '#00838f'], ['lateral acc. [m/s\u00b2]', 'lat_acc_mps2', 1, '#8d5524', 'y2']] },
  { id: 'fsm', ylabel: 'FSM state [-]', step: true, range: [-0.5, 10.5],
    series: [['FSM left', 'fsm_left', 1, LEFT], ['FSM right', 'fsm_right', 1, RIGHT]] },
];

function makeChart(c) {
  const labels = ['run time [s]'].concat(c.series.map(s => s[0]));
  const series = {};
  c.series.forEach(s => {
    series[s[0]] = { axis: s[4] === 'y2' ? 'y2' : 'y', strokePattern: s[5] ? Dygraph.DASHED_LINE : null };
  });
  const opts = {
    labels, series, colors: c.series.map(s => s[3]), xlabel: 'run time [s]', ylabel: c.ylabel,
    legend: 'always', labelsDiv: document.getElementById('lg-' + c.id), labelsSeparateLines: false,
    connectSeparatedPoints: true, strokeWidth: 1.3, stepPlot: !!c.step, axisLabelFontSize: 11,
    xLabelHeight: 14, yLabelWidth: 14, rightGap: 4, drawGrid: true, gridLineColor: '#e3e6eb',
    axes: { x: { axisLabelFormatter: x => x.toFixed(1) }, y: { axisLabelWidth: 54 },
            y2: { axisLabelWidth: 54, independentTicks: true, drawGrid: false } },
  };
  if (c.y2label) opts.y2label = c.y2label;
  if (c.range) opts.valueRange = c.range;
  c.g = new Dygraph(document.getElementById('c-' + c.id), [[0].concat(c.series.map(() => null))], opts);
}

function statusChart(id, ylabel, logscale) {
  const o = { labels: ['run time [s]', '-'], xlabel: 'run time [s]', ylabel, legend: 'always',
    labelsDiv: document.getElementById('lg-' + id), connectSeparatedPoints: true, strokeWidth: 1.3,
    drawPoints: true, pointSize: 2, colors: TOPIC_COLOURS,
    logscale: !!logscale, axisLabelFontSize: 11, xLabelHeight: 14, yLabelWidth: 14, gridLineColor: '#e3e6eb',
    axes: { x: { axisLabelFormatter: x => x.toFixed(1) }, y: { axisLabelWidth: 54 } } };
  return new Dygraph(document.getElementById('c-' + id), [[0, null]], o);
}

charts.forEach(makeChart);
const latChart = statusChart('lat', 'latency p99 [\u00b5s]', false);
const missChart = statusChart('miss', 'deadline misses [-]', false);

// two rows per bin: for each channel the extreme that came first at t, the other at t + w/2
function addBin(b, period) {
  const n = b.n.length, r1 = [b.t_s], r2 = [b.t_s + binW / 2];
  for (let i = 0; i < n; i++) {
    if (!b.n[i]) { r1.push(null); r2.push(null); continue; }
    const loFirst = b.lo_seq[i] <= b.hi_seq[i];
    r1.push(loFirst ? b.lo[i] : b.hi[i]);
    r2.push(loFirst ? b.hi[i] : b.lo[i]);
  }
  if (rows.length && rows[rows.length - 1][0] >= r1[0]) {   // out of order: a new run, start again
    if (rows[rows.length - 1][0] - r1[0] > 1) rows = []; else return;
  }
  rows.push(r1, r2);
  binsDrawn++;
  lastBin = b;
  for (const name of ['rack_pos_m', 'sw_angle_rad']) {
    const i = ch[name];
    if (!b.n[i]) continue;
    const list = drawnSamples[name];
    list.push({ seq: b.lo_seq[i], v: b.lo[i] }, { seq: b.hi_seq[i], v: b.hi[i] });
    if (list.length > 40) list.splice(0, list.length - 40);
  }
}

// one row per status snapshot (about 1 Hz): p99 latency and deadline misses per 1 kHz input
function addStatus(snap) {
  if (snap.t_s <= lastStatusT) return;
  lastStatusT = snap.t_s;
  for (const r of snap.topics)
    if (!topicNames.includes(r.topic) && r.topic !== 'ServiceStatus' && r.topic !== 'RunControl') topicNames.push(r.topic);
  const byName = {};
  snap.topics.forEach(r => { byName[r.topic] = r; });
  latRows.push([snap.t_s].concat(topicNames.map(n => byName[n] && byName[n].p99_us > 0 ? byName[n].p99_us : null)));
  missRows.push([snap.t_s].concat(topicNames.map(n => byName[n] ? byName[n].misses : null)));
}

function fmt(x, d) { return x === null || x === undefined ? '-' : Number(x).toFixed(d); }

function updateBar(f) {
  const vd = f.verdict, el = document.getElementById('verdict');
  el.textContent = vd.state;
  el.className = 'badge ' + vd.state;
  document.getElementById('fsm-left').textContent = vd.fsm[0] === null ? '-' : vd.fsm[0];
  document.getElementById('fsm-right').textContent = vd.fsm[1] === null ? '-' : vd.fsm[1];
  document.getElementById('trip').textContent = vd.trip_side
    ? vd.trip_side + (vd.trip_input ? ': ' + vd.trip_input : '') + (vd.trips > 1 ? ' (' + vd.trips + ' trips)' : '')
    : 'none';
  document.getElementById('misses').textContent = vd.misses;
  document.getElementById('late').textContent = f.late_samples;
  document.getElementById('runstate').textContent = f.run.state;
  const L = f.latest, s = L.seq[ch.sw_angle_rad];
  document.getElementById('seq').textContent = s === null ? '-' : s;
  document.getElementById('runtime').textContent = s === null ? '-' : (s * f.period_s).toFixed(2) + ' s';
  const val = (n, k, d) => fmt(L.v[ch[n]] === null ? null : L.v[ch[n]] * k, d);
  document.getElementById('readout').innerHTML =
    `<span><b>angle</b> ${val('sw_angle_rad', R2D, 2)} deg</span><span><b>torque</b> ${val('sw_torque_Nm', 1, 2)} N\u00b7m</span>` +
    `<span><b>rack</b> ${val('rack_pos_m', 1000, 3)} mm</span><span><b>speed</b> ${val('speed_mps', 3.6, 1)} km/h</span>` +
    `<span><b>lat. acc.</b> ${val('lat_acc_mps2', 1, 2)} m/s\u00b2</span>` +
    `<span><b>L</b> ${val('target_left_N', 1, 0)} / ${val('loadcell_left_N', 1, 0)} N</span>` +
    `<span><b>R</b> ${val('target_right_N', 1, 0)} / ${val('loadcell_right_N', 1, 0)} N</span>` +
    `<span><b>e19</b> ${val('eq19_left', 100, 2)} / ${val('eq19_right', 100, 2)} %</span>`;
  const tb = document.querySelector('#topics tbody');
  tb.innerHTML = f.topics.map(r => `<tr><td>${r.topic}</td><td>${r.samples}</td>` +
    `<td class="${r.misses ? 'bad' : ''}">${r.misses}</td><td class="${r.gaps ? 'bad' : ''}">${r.gaps}</td>` +
    `<td>${fmt(r.p50_us, 1)}</td><td>${fmt(r.p99_us, 1)}</td><td>${fmt(r.max_us, 1)}</td></tr>`).join('');
  const links = document.getElementById('links');
  if (f.run.links.length) {
    links.hidden = false;
    links.innerHTML = '<b>run over:</b> ' + f.run.links.map(l => `<a href="${l.href}">${l.name}</a>`).join('');
  }
}

function onFrame(f) {
  if (!f.channels) return;
  f.channels.forEach((n, i) => { ch[n] = i; });
  binW = f.cycles_per_bin * f.period_s;
  f.bins.forEach(b => addBin(b, f.period_s));
  (f.status_history || []).forEach(addStatus);
  frames++;
  lastFrame = f;
  updateBar(f);
  dirty = true;
}

function redraw() {
  if (!dirty || !rows.length) return;
  dirty = false;
  // the last WINDOW_S seconds of run time, or the whole run while it is shorter
  const tmax = rows[rows.length - 1][0], tmin = Math.max(tmax - WINDOW_S, rows[0][0]);
  let i0 = 0;
  while (i0 < rows.length && rows[i0][0] < tmax - WINDOW_S - 5) i0++;
  if (i0 > 0) rows.splice(0, i0);
  for (const c of charts) {
    const data = rows.map(r => [r[0]].concat(c.series.map(s => v(r, s[1], s[2]))));
    c.g.updateOptions({ file: data, dateWindow: [tmin, tmax] });
  }
  while (latRows.length && latRows[0][0] < tmax - WINDOW_S - 5) { latRows.shift(); missRows.shift(); }
  if (latRows.length && topicNames.length) {
    const pad = a => a.concat(new Array(1 + topicNames.length - a.length).fill(null));
    const labels = ['run time [s]'].concat(topicNames);
    const win = [tmin, Math.max(tmax, latRows[latRows.length - 1][0])];
    latChart.updateOptions({ file: latRows.map(pad), labels, dateWindow: win, logscale: true });
    missChart.updateOptions({ file: missRows.map(pad), labels, dateWindow: win });
  }
  publishDrawn();
}

// what was drawn, for the tests (DOM and POST /api/drawn): the newest bin and a few of its
// samples with their cycle, to be compared with the recording's rows of the same seq
function drawnState() {
  return { session, at_ms: Date.now(), frames, bins: binsDrawn, last_bin: lastBin ? { seq: lastBin.seq, t_s: lastBin.t_s } : null,
    samples: drawnSamples, verdict: lastFrame ? lastFrame.verdict.state : null,
    run: lastFrame ? lastFrame.run.state : null, links: lastFrame ? lastFrame.run.links.length : 0 };
}

function publishDrawn() {
  const st = drawnState();
  document.getElementById('drawn').textContent = JSON.stringify(st);
  document.body.dataset.frames = frames;
  document.body.dataset.bins = binsDrawn;
  if (lastBin) document.body.dataset.lastSeq = lastBin.seq;
}

setInterval(() => {
  if (!frames) return;
  fetch('/api/drawn', { method: 'POST', headers: { 'Content-Type': 'application/json' },
    body: JSON.stringify(drawnState()) }).catch(() => {});
}, 1000);

function connect() {
  const es = new EventSource('/api/stream');
  const conn = document.getElementById('conn');
  es.onopen = () => { conn.textContent = 'live'; };
  es.onmessage = e => { onFrame(JSON.parse(e.data)); };
  es.onerror = () => { conn.textContent = 'reconnecting'; };
}

setInterval(redraw, REDRAW_MS);
connect();
