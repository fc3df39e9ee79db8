// 2D plots: per-camera residual histogram and residual map, the co-visibility matrix, the
// trajectory over time.

const HIST_COLOUR = '#4c72b0';
const OVERFLOW_COLOUR = '#c44e52';
const EMPTY_CELL = '#e6e6e6';
const XYZ = ['#d62728', '#2ca02c', '#1f77b4'];
const RMS_COLOUR = '#9467bd';

function axisText(g, text, x, y, align) {
  g.fillStyle = '#333333';
  g.font = '11px sans-serif';
  g.textAlign = align || 'left';
  g.fillText(text, x, y);
  g.textAlign = 'left';
}

// Histogram of corner residual lengths over the shared range [0, max) px; the last bar (red)
// counts the residuals beyond it.
function drawHistogram(canvas, cam, maxPx) {
  const W = 276, H = 150, L = 34, R = 26, T = 8, B = 22;
  const g = canvasContext(canvas, W, H);
  const bins = cam.histogram;
  const top = Math.max(1, ...bins, cam.overflow);
  const pw = W - L - R, ph = H - T - B;
  const bw = pw / bins.length;
  g.fillStyle = HIST_COLOUR;
  bins.forEach((n, i) => {
    const h = Math.round(ph * n / top);
    if (h > 0) g.fillRect(Math.round(L + i * bw), T + ph - h, Math.max(1, Math.round(bw) - 1), h);
  });
  if (cam.overflow > 0) {
    const h = Math.max(1, Math.round(ph * cam.overflow / top));
    g.fillStyle = OVERFLOW_COLOUR;
    g.fillRect(L + pw + 6, T + ph - h, 12, h);
  }
  g.strokeStyle = '#888888';
  g.lineWidth = 1;
  g.strokeRect(L - 0.5, T - 0.5, pw + 1, ph + 1);
  if (isNum(cam.stats.median_px) && cam.stats.count > 0) {
    const x = L + pw * Math.min(1, cam.stats.median_px / maxPx);
    g.setLineDash([3, 3]);
    g.strokeStyle = '#000000';
    g.beginPath();
    g.moveTo(x, T);
    g.lineTo(x, T + ph);
    g.stroke();
    g.setLineDash([]);
  }
  axisText(g, '0', L, H - 8, 'center');
  axisText(g, fmt(maxPx / 2, 2), L + pw / 2, H - 8, 'center');
  axisText(g, fmt(maxPx, 2) + ' px', L + pw, H - 8, 'center');
  axisText(g, String(top), L + 4, T + 11);
  if (cam.overflow > 0) axisText(g, 'more', L + pw + 12, T + ph - Math.max(1, Math.round(ph * cam.overflow / top)) - 3, 'center');
  return bins.some((n) => Math.round(ph * n / top) > 0);
}

// Mean residual length per image cell (colour, shared scale) and the mean residual vector
// (arrow; a residual of the histogram's range is drawn one cell long). Grey: no corner there.
function drawResidualMap(canvas, cam, maxPx) {
  const W = 276, s = W / cam.width;
  const mapH = Math.max(20, Math.round(cam.height * s));
  const g = canvasContext(canvas, W, mapH + 34);
  g.fillStyle = EMPTY_CELL;
  g.fillRect(0, 0, W, mapH);
  const cell = cam.map_cell_px * s;
  let best = -1, bestColour = null;
  for (let r = 0; r < cam.map_rows; ++r) {
    for (let c = 0; c < cam.map_columns; ++c) {
      const k = r * cam.map_columns + c;
      if (!cam.map_count[k]) continue;
      const colour = ramp(cam.map_mean_px[k] / maxPx);
      g.fillStyle = colour;
      g.fillRect(c * cell, r * cell, cell + 0.5, cell + 0.5);
      if (cam.map_count[k] > best) { best = cam.map_count[k]; bestColour = colour; }
    }
  }
  g.strokeStyle = '#000000';
  g.lineWidth = 1;
  for (let r = 0; r < cam.map_rows; ++r) {
    for (let c = 0; c < cam.map_columns; ++c) {
      const k = r * cam.map_columns + c;
      if (!cam.map_count[k]) continue;
      const v = cam.map_mean[k];
      const cx = (c + 0.5) * cell, cy = (r + 0.5) * cell;
      g.beginPath();
      g.moveTo(cx, cy);
      g.lineTo(cx + cell * v[0] / maxPx, cy + cell * v[1] / maxPx);
      g.stroke();
    }
  }
  // Colour bar.
  for (let x = 0; x < W - 90; ++x) {
    g.fillStyle = ramp(x / (W - 91));
    g.fillRect(x + 30, mapH + 6, 1, 10);
  }
  axisText(g, '0', 26, mapH + 15, 'right');
  axisText(g, fmt(maxPx, 2) + ' px', W - 56, mapH + 15, 'left');
  axisText(g, 'mean residual per cell; line = mean vector', 30, mapH + 29);
  return bestColour ? { colour: bestColour, box: { x: 0, y: 0, w: W, h: mapH } } : null;
}

function drawResiduals(d) {
  const grid = document.getElementById('residual-grid');
  const about = document.getElementById('residuals-about');
  const r = d.residuals;
  if (!r) {
    about.textContent = 'No session given: pass --session S (the detections the calibration was ' +
      'made from) for residuals and co-visibility. The fit RMS per camera from summary.json is ' +
      'under "Certificate and fit".';
    return;
  }
  about.textContent = 'Corner residual = detected - projected (px) under the calibration and the ' +
    'trajectory pose of that frame set, from ' + d.session + ': ' + r.detections_used + ' of ' +
    r.detections + ' detections in ' + r.rows_matched + ' of ' + r.trajectory_rows +
    ' trajectory rows (' + r.detections_unmapped + ' of unmapped markers, ' +
    r.detections_unposed + ' in frame sets without a pose). Dashed line: median.';
  r.cameras.forEach((cam) => {
    const card = el('div', { class: 'card' });
    card.appendChild(el('div', { class: 'title' }, cam.id));
    const s = cam.stats;
    card.appendChild(el('div', { class: 'sub' }, s.count
      ? s.count + ' corners: median ' + fmt(s.median_px) + ' px, p90 ' + fmt(s.p90_px) +
        ' px, max ' + fmt(s.max_px) + ' px'
      : 'no residual (no posed detection in this camera)'));
    const hist = el('canvas');
    const map = el('canvas');
    card.appendChild(hist);
    card.appendChild(map);
    grid.appendChild(card);
    if (drawHistogram(hist, cam, r.histogram_max_px))
      registerPanel('histogram:' + cam.id, hist, [[HIST_COLOUR, 20]]);
    const drawn = drawResidualMap(map, cam, r.histogram_max_px);
    if (drawn) registerPanel('map:' + cam.id, map, [[drawn.colour, 20]], drawn.box);
  });
}

// counts[i][j]: (frame set, marker) pairs seen by both cameras; colour on a log scale.
function drawCovisibility(d) {
  const about = document.getElementById('covis-about');
  const canvas = document.getElementById('covis');
  if (!d.residuals) {
    about.textContent = 'No session given (--session S): the co-visibility needs the detections.';
    canvas.style.display = 'none';
    return;
  }
  about.textContent = 'Number of (frame set, marker) that both cameras detected; the diagonal ' +
    'is each camera\'s detections. An empty row means that camera shares no marker with another.';
  const ids = d.calibration.cameras.map((c) => c.id);
  const m = d.residuals.covisibility;
  const n = ids.length;
  const cell = Math.max(16, Math.min(64, Math.floor(560 / n)));
  const left = 110, top = 90;
  const g = canvasContext(canvas, left + n * cell + 20, top + n * cell + 20);
  let max = 1;
  for (const row of m) for (const v of row) max = Math.max(max, v);
  const colourOf = (v) => (v > 0 ? ramp(Math.log1p(v) / Math.log1p(max)) : '#f4f4f4');
  for (let i = 0; i < n; ++i) {
    for (let j = 0; j < n; ++j) {
      g.fillStyle = colourOf(m[i][j]);
      g.fillRect(left + j * cell, top + i * cell, cell - 1, cell - 1);
      if (cell >= 34) {
        g.fillStyle = m[i][j] / max > 0.6 ? '#000000' : '#ffffff';
        if (!m[i][j]) g.fillStyle = '#999999';
        g.font = '11px sans-serif';
        g.textAlign = 'center';
        g.fillText(String(m[i][j]), left + (j + 0.5) * cell, top + (i + 0.5) * cell + 4);
        g.textAlign = 'left';
      }
    }
    axisText(g, ids[i], left - 6, top + (i + 0.5) * cell + 4, 'right');
    g.save();
    g.translate(left + (i + 0.5) * cell + 4, top - 6);
    g.rotate(-Math.PI / 3);
    axisText(g, ids[i], 0, 0);
    g.restore();
  }
  registerPanel('covisibility', canvas, [[colourOf(max), 20]]);
}

// Position of the chosen object's origin (x, y, z in the rig frame, each on its own scale) and
// the per-frame reprojection RMS over time, as four strips sharing the time axis.
function plotTrajectory(canvas, o) {
  const W = 1160, H = 400, L = 70, R = 20, T = 8, B = 26, gap = 6;
  const g = canvasContext(canvas, W, H);
  const t0 = o.t_ns.length ? o.t_ns[0] : 0;
  const ts = o.t_ns.map((t) => (t - t0) * 1e-9);
  const tmax = Math.max(1e-9, ts[ts.length - 1] || 0);
  const X = (t) => L + (W - L - R) * t / tmax;
  const sh = (H - T - B - 3 * gap) / 4;
  const strip = (k, values, colour, unit, bars) => {
    const top = T + k * (sh + gap);
    const finite = values.filter(isNum);
    let lo = Math.min(...finite), hi = Math.max(...finite);
    if (bars) lo = 0;
    if (!(hi > lo)) { lo -= 0.5e-3; hi += 0.5e-3; }
    const Y = (v) => top + sh * (hi - v) / (hi - lo);
    g.strokeStyle = '#888888';
    g.lineWidth = 1;
    g.strokeRect(L - 0.5, top - 0.5, W - L - R + 1, sh + 1);
    g.fillStyle = colour;
    g.strokeStyle = colour;
    g.lineWidth = 2.5;
    g.beginPath();
    let open = false;
    values.forEach((v, i) => {
      if (!isNum(v)) { open = false; return; }
      if (bars) {
        const h = Math.max(1, Math.round(Y(lo) - Y(v)));
        g.fillRect(Math.round(X(ts[i])) - 1, Math.round(Y(lo)) - h, 3, h);
      } else if (open) {
        g.lineTo(X(ts[i]), Y(v));
      } else {
        g.moveTo(X(ts[i]), Y(v));
        open = true;
      }
    });
    if (!bars) g.stroke();
    axisText(g, unit, L - 6, top + sh / 2 + 4, 'right');
    axisText(g, fmt(hi, 3), L - 6, top + 10, 'right');
    axisText(g, fmt(lo, 3), L - 6, top + sh - 2, 'right');
    return finite.length > 0;
  };
  const colours = [];
  for (let k = 0; k < 3; ++k)
    if (strip(k, o.pose.map((p) => p.t[k]), XYZ[k], ['x', 'y', 'z'][k] + ' (m)', false))
      colours.push([XYZ[k], 60]);
  if (strip(3, o.rms_px, RMS_COLOUR, 'rms (px)', true)) colours.push([RMS_COLOUR, 20]);
  axisText(g, '0 s', L, H - 8, 'center');
  axisText(g, fmt(tmax, 2) + ' s', W - R, H - 8, 'right');
  return colours;
}

function drawTrajectory(d) {
  const canvas = document.getElementById('trajectory');
  const about = document.getElementById('trajectory-about');
  const select = document.getElementById('object-select');
  const objs = d.trajectory.objects || {};
  const ids = Object.keys(objs);
  if (!ids.length) {
    about.textContent = 'trajectory.csv has no rows.';
    canvas.style.display = 'none';
    return;
  }
  for (const id of ids) select.appendChild(el('option', { value: id }, id));
  const show = () => {
    const o = objs[select.value];
    about.textContent = o.rows + ' poses of ' + select.value +
      (o.stride > 1 ? ' (every ' + o.stride + 'th shown)' : '') +
      ': origin of the object frame in the rig frame, and the reprojection RMS of each pose.';
    return plotTrajectory(canvas, o);
  };
  select.addEventListener('change', show);
  registerPanel('trajectory', canvas, show());
}
