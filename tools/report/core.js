'use strict';
// mctrack report page: shared helpers and the entry point. Every panel is drawn by plain canvas
// code (no library: the page must open without network and nothing is vendored). Text from the
// data (camera ids, paths, summary.json) only ever goes through textContent, never innerHTML.
//
// Status for tests (tests/cli/report_html.sh): when all panels are drawn, the page logs
// "MCT-REPORT-STATUS {json}" on the console and sets footer#status data-state to ok | error. The
// JSON lists every script error and each plot's box on the page with the colours it painted
// solidly there, so a screenshot can be checked pixel by pixel.
const MCT = {
  data: null,
  status: { state: 'pending', errors: [], panels: [] },
  pending: [],  // [name, element, colours]; boxes are measured once the layout is final
};

window.addEventListener('error', (e) => {
  MCT.status.errors.push(String(e.message || e));
});

function el(tag, attrs, text) {
  const e = document.createElement(tag);
  if (attrs) for (const k of Object.keys(attrs)) e.setAttribute(k, attrs[k]);
  if (text !== undefined && text !== null) e.textContent = String(text);
  return e;
}

function isNum(v) { return typeof v === 'number' && isFinite(v); }

function fmt(v, digits) {
  if (!isNum(v)) return v === null || v === undefined ? '-' : String(v);
  if (digits === undefined) digits = 3;
  if (Number.isInteger(v)) return String(v);
  return v.toFixed(digits);
}

// A plot that drew: `colours` = [[hex, min_pixels], ...] painted solidly inside `element`, or
// inside `box` ({x, y, w, h} in the element's CSS pixels) when given.
function registerPanel(name, element, colours, box) {
  MCT.pending.push([name, element, colours, box]);
}

function showPanelError(section, name, err) {
  const msg = name + ': ' + (err && err.stack ? err.stack : String(err));
  MCT.status.errors.push(msg);
  const box = el('div', { class: 'panel-error' }, 'This part of the report failed: ' + msg);
  const s = document.getElementById(section);
  if (s) s.appendChild(box);
}

function runPanel(section, name, fn) {
  try {
    fn();
  } catch (err) {
    showPanelError(section, name, err);
  }
}

// Perceptual colour ramp (viridis, 9 stops), t in [0, 1] -> '#rrggbb'.
const RAMP = ['#440154', '#472d7b', '#3b528b', '#2c728e', '#21918c', '#28ae80', '#5ec962',
              '#addc30', '#fde725'];
function hexToRgb(h) {
  return [parseInt(h.slice(1, 3), 16), parseInt(h.slice(3, 5), 16), parseInt(h.slice(5, 7), 16)];
}
function rgbToHex(c) {
  return '#' + c.map((v) => Math.round(v).toString(16).padStart(2, '0')).join('');
}
function ramp(t) {
  if (!isNum(t)) t = 0;
  t = Math.min(1, Math.max(0, t));
  const x = t * (RAMP.length - 1);
  const i = Math.min(RAMP.length - 2, Math.floor(x));
  const a = hexToRgb(RAMP[i]), b = hexToRgb(RAMP[i + 1]);
  const f = x - i;
  return rgbToHex([0, 1, 2].map((k) => a[k] + (b[k] - a[k]) * f));
}

// Distinct colours for cameras and objects (Tableau 10).
const PALETTE = ['#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2',
                 '#7f7f7f', '#bcbd22', '#17becf'];
function paletteColour(i) { return PALETTE[i % PALETTE.length]; }
// The objects' markers: the light tones of Tableau 20, none of them a camera's or a path's.
const OBJECT_PALETTE = ['#ff9896', '#c5b0d5', '#9edae5', '#dbdb8d', '#f7b6d2', '#c49c94'];
function objectColour(i) { return OBJECT_PALETTE[i % OBJECT_PALETTE.length]; }

// Quaternion [w, x, y, z] rotation of v, and pose {q, t} application / composition.
function qrot(q, v) {
  const w = q[0], x = q[1], y = q[2], z = q[3];
  const tx = 2 * (y * v[2] - z * v[1]), ty = 2 * (z * v[0] - x * v[2]),
        tz = 2 * (x * v[1] - y * v[0]);
  return [v[0] + w * tx + (y * tz - z * ty), v[1] + w * ty + (z * tx - x * tz),
          v[2] + w * tz + (x * ty - y * tx)];
}
function qmul(a, b) {
  return [a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
          a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
          a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]];
}
function applyPose(p, v) {
  const r = qrot(p.q, v);
  return [r[0] + p.t[0], r[1] + p.t[1], r[2] + p.t[2]];
}
function composePose(a, b) { return { q: qmul(a.q, b.q), t: applyPose(a, b.t) }; }

// A canvas sized in CSS pixels (device pixel ratio 1 keeps the screenshot check simple).
function canvasContext(canvas, w, h) {
  canvas.width = Math.round(w);
  canvas.height = Math.round(h);
  const g = canvas.getContext('2d');
  g.fillStyle = '#ffffff';
  g.fillRect(0, 0, canvas.width, canvas.height);
  return g;
}

function finish() {
  const st = MCT.status;
  for (const [name, element, colours, box] of MCT.pending) {
    const r = element.getBoundingClientRect();
    // Canvas content starts inside its border.
    const x0 = r.left + window.scrollX + (element.clientLeft || 0);
    const y0 = r.top + window.scrollY + (element.clientTop || 0);
    const b = box || { x: 0, y: 0, w: element.clientWidth || r.width, h: element.clientHeight || r.height };
    st.panels.push({ name: name, x: x0 + b.x, y: y0 + b.y, w: b.w, h: b.h,
                     colours: colours.map((c) => ({ colour: c[0], min: c[1] })) });
  }
  st.page = { w: document.documentElement.scrollWidth, h: document.documentElement.scrollHeight };
  st.state = st.errors.length ? 'error' : 'ok';
  const footer = document.getElementById('status');
  footer.dataset.state = st.state;
  footer.textContent = st.errors.length
    ? 'report drawn with ' + st.errors.length + ' error(s): ' + st.errors.join(' | ')
    : 'report drawn: ' + st.panels.length + ' plots';
  console.log('MCT-REPORT-STATUS ' + JSON.stringify(st));
}

function main() {
  try {
    MCT.data = JSON.parse(document.getElementById('mct-data').textContent);
  } catch (err) {
    showPanelError('notes', 'data', err);
    finish();
    return;
  }
  const d = MCT.data;
  runPanel('notes', 'header', () => drawHeader(d));
  runPanel('sec-view3d', 'view3d', () => drawView3d(d));
  runPanel('sec-residuals', 'residuals', () => drawResiduals(d));
  runPanel('sec-covis', 'covisibility', () => drawCovisibility(d));
  runPanel('sec-trajectory', 'trajectory', () => drawTrajectory(d));
  runPanel('sec-moved', 'moved', () => drawMoved(d));
  runPanel('sec-certificate', 'certificate', () => drawCertificate(d));
  finish();
}

// After the whole script (the other parts define the panels) and the document are in.
if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', main);
else setTimeout(main, 0);
