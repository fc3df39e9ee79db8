// Header, notes, what moved (table + bars) and the certificate / fit tables.

const MOVED_COLOUR = '#c44e52';
const STILL_COLOUR = '#4c72b0';

function table(headers, rows, numeric) {
  const t = el('table');
  const tr = el('tr');
  for (const h of headers) tr.appendChild(el('th', null, h));
  t.appendChild(tr);
  for (const row of rows) {
    const r = el('tr');
    row.forEach((v, i) => {
      const td = el('td', numeric && numeric[i] ? { class: 'num' } : null,
                    typeof v === 'object' && v !== null && v.text !== undefined ? v.text : fmt(v));
      if (v && v.cls) td.className += ' ' + v.cls;
      r.appendChild(td);
    });
    t.appendChild(r);
  }
  return t;
}

// As in page.css.
const VERDICT_COLOURS = { ok: '#2e7d32', suspect: '#c77700', failed: '#c62828', other: '#555555' };
function verdictBadge(v) {
  const kind = ['ok', 'suspect', 'failed'].includes(v) ? v : 'other';
  const b = el('span', { class: 'badge ' + kind }, 'verdict: ' + v);
  b.dataset.kind = kind;
  return b;
}

function drawHeader(d) {
  const s = d.summary || {};
  const cal = d.calibration;
  const markers = cal.objects.reduce((n, o) => n + o.markers.length, 0);
  const parts = [d.calibration_dir, cal.cameras.length + ' cameras (reference ' +
    cal.reference_camera + ')', cal.objects.length + ' object(s), ' + markers + ' markers'];
  if (isNum(s.frames_posed)) parts.push(s.frames_posed + ' of ' + s.frames_total + ' frame sets posed');
  if (isNum(s.final_rms_px)) parts.push('final RMS ' + fmt(s.final_rms_px) + ' px');
  document.getElementById('subtitle').textContent = parts.join(' | ');
  document.title = 'mctrack report: ' + d.calibration_dir;
  const cert = s.certificate;
  if (cert && typeof cert === 'object' && cert.verdict !== undefined) {
    const badge = verdictBadge(String(cert.verdict));
    document.getElementById('verdict').appendChild(badge);
    registerPanel('verdict', badge, [[VERDICT_COLOURS[badge.dataset.kind], 100]]);
  }
  const notes = document.getElementById('notes');
  for (const n of d.notes || []) notes.appendChild(el('div', { class: 'note' }, n));
}

// Horizontal bars per item: change after alignment, translation (mm) left, rotation (deg) right.
function movedBars(items, limits) {
  const canvas = el('canvas');
  const row = 22, W = 1160, top = 24, half = W / 2, label = 90;
  const g = canvasContext(canvas, W, top + row * items.length + 8);
  const tmax = Math.max(limits.mm * 2, ...items.map((c) => c.aligned_mm));
  const rmax = Math.max(limits.deg * 2, ...items.map((c) => c.aligned_deg));
  axisText(g, 'translation after alignment (0 - ' + fmt(tmax, 2) + ' mm)', label, 14);
  axisText(g, 'rotation after alignment (0 - ' + fmt(rmax, 3) + ' deg)', half + label, 14);
  const used = new Set();
  items.forEach((c, i) => {
    const y = top + i * row;
    axisText(g, c.id, label - 6, y + 14, 'right');
    axisText(g, c.id, half + label - 6, y + 14, 'right');
    const bars = [[c.aligned_mm, tmax, limits.mm, label], [c.aligned_deg, rmax, limits.deg, half + label]];
    for (const [v, vmax, lim, x0] of bars) {
      const w = Math.round((half - label - 30) * v / vmax);
      const colour = v > lim ? MOVED_COLOUR : STILL_COLOUR;
      if (w >= 1) {
        g.fillStyle = colour;
        g.fillRect(x0, y + 4, w, row - 8);
        if (w >= 3) used.add(colour);
      }
      // The limit as a tick.
      const xl = x0 + Math.round((half - label - 30) * lim / vmax);
      g.fillStyle = '#000000';
      g.fillRect(xl, y + 1, 1, row - 2);
    }
  });
  return { canvas: canvas, colours: [...used].map((c) => [c, 20]) };
}

function changeRows(items, limits) {
  return items.map((c) => {
    const moved = c.aligned_mm > limits.mm || c.aligned_deg > limits.deg;
    return [c.id, c.written_mm, c.written_deg, c.aligned_mm, c.aligned_deg,
            c.in_alignment ? 'yes' : '', moved ? { text: 'moved', cls: 'moved' } : ''];
  });
}

const CHANGE_HEADERS = ['id', 'as written (mm)', 'as written (deg)', 'aligned (mm)',
                        'aligned (deg)', 'aligned on', ''];

function drawMoved(d) {
  const box = document.getElementById('moved');
  const c = d.comparison;
  if (!c) {
    box.appendChild(el('p', { class: 'empty' }, 'No previous calibration: pass --previous ' +
      'CAL_DIR or FILE (without it, CALIBRATION.prev, the set `recalibrate --overwrite` keeps, ' +
      'is used when it exists).'));
    return;
  }
  const lim = d.moved_limits;
  const cams = c.cameras;
  box.appendChild(el('p', { class: 'hint' }, 'Previous: ' + d.previous + '. "As written": each ' +
    'file in its own rig frame (the reference camera). "Aligned": the previous rig frame mapped ' +
    'onto this one on the cameras that agree on one alignment within 1 mm and 0.1 deg (consensus: ' +
    (cams.items.filter((i) => i.in_alignment).map((i) => i.id).join(', ') || '-') + '). Moved: ' +
    'more than ' + fmt(lim.mm, 2) + ' mm or ' + fmt(lim.deg, 2) + ' deg after alignment.'));
  if (cams.items.length) {
    const bars = movedBars(cams.items, lim);
    box.appendChild(bars.canvas);
    if (bars.colours.length) registerPanel('moved', bars.canvas, bars.colours);
  }
  box.appendChild(el('h3', null, 'Cameras (rig_from_camera)'));
  box.appendChild(table(CHANGE_HEADERS, changeRows(cams.items, lim), [0, 1, 1, 1, 1]));
  if (cams.only_previous.length)
    box.appendChild(el('p', null, 'Only in the previous calibration: ' + cams.only_previous.join(', ')));
  if (cams.only_current.length)
    box.appendChild(el('p', null, 'New cameras: ' + cams.only_current.join(', ')));
  box.appendChild(el('h3', null, 'Intrinsics (current - previous, px)'));
  box.appendChild(table(['camera', 'model', 'fx', 'fy', 'cx', 'cy'], c.intrinsics.map((i) =>
    [i.id, i.same_model ? 'same' : { text: 'changed', cls: 'moved' }, i.fx, i.fy, i.cx, i.cy]),
    [0, 0, 1, 1, 1, 1]));
  for (const o of c.objects) {
    box.appendChild(el('h3', null, 'Markers of ' + o.id + ' (object_from_marker)'));
    box.appendChild(table(CHANGE_HEADERS, changeRows(o.markers.items, lim), [0, 1, 1, 1, 1]));
  }
}

// Any JSON value as nested tables: objects as key/value rows, arrays of objects as a table with
// the union of their keys, other arrays as a list. The certificate's layout is not fixed here.
function jsonNode(v, depth) {
  if (v === null || typeof v !== 'object') return document.createTextNode(fmt(v));
  if (depth > 6) return document.createTextNode(JSON.stringify(v));
  if (Array.isArray(v)) {
    if (v.length && v.every((x) => x && typeof x === 'object' && !Array.isArray(x))) {
      const keys = [...new Set(v.flatMap((x) => Object.keys(x)))];
      const t = table(keys, []);
      for (const x of v) {
        const tr = el('tr');
        for (const k of keys) {
          const td = el('td');
          if (k in x) td.appendChild(jsonNode(x[k], depth + 1));
          tr.appendChild(td);
        }
        t.appendChild(tr);
      }
      return t;
    }
    return document.createTextNode(v.length ? v.map((x) => (typeof x === 'object' ?
      JSON.stringify(x) : fmt(x))).join(', ') : '(none)');
  }
  const t = el('table');
  for (const k of Object.keys(v)) {
    const tr = el('tr');
    tr.appendChild(el('th', null, k));
    const td = el('td');
    td.appendChild(jsonNode(v[k], depth + 1));
    tr.appendChild(td);
    t.appendChild(tr);
  }
  return t;
}

function drawCertificate(d) {
  const box = document.getElementById('certificate');
  const s = d.summary || {};
  box.appendChild(el('h3', null, 'Certificate'));
  if (s.certificate !== undefined && s.certificate !== null) {
    const c = s.certificate;
    if (c && typeof c === 'object' && c.verdict !== undefined) box.appendChild(verdictBadge(String(c.verdict)));
    // A real certificate's camera and marker tables are wider than the page: they scroll.
    const node = jsonNode(c, 0);
    const wide = el('div', { class: 'wide' });
    wide.appendChild(node);
    box.appendChild(wide);
    if (node.tagName === 'TABLE') registerPanel('certificate-object', wide, [['#dde3ee', 40]]);
  } else {
    box.appendChild(el('p', { class: 'empty' }, 'summary.json holds no certificate (this ' +
      'recalibration did not write one); the fit figures below are what it holds.'));
  }
  drawObjects(d, box);
  box.appendChild(el('h3', null, 'Fit (summary.json)'));
  const keys = ['input', 'frames_total', 'frames_posed', 'initial_rms_px', 'final_rms_px',
                'iterations', 'init_seconds', 'solve_seconds'];
  const fit = table(['figure', 'value'], keys.filter((k) => k in s).map((k) => [k, s[k]]), [0, 1]);
  box.appendChild(fit);
  registerPanel('certificate', fit, [['#dde3ee', 40]]);
  for (const part of ['cameras', 'markers']) {
    if (!Array.isArray(s[part])) continue;
    box.appendChild(el('h3', null, part));
    box.appendChild(jsonNode(s[part], 0));
  }
  for (const part of ['skipped', 'warnings', 'read']) {
    if (s[part] === undefined) continue;
    box.appendChild(el('h3', null, part));
    box.appendChild(jsonNode(s[part], 0));
  }
  if (Array.isArray(d.object_accuracy) && d.object_accuracy.length) {
    box.appendChild(el('h3', null, 'Against the ground truth (--truth), per object'));
    box.appendChild(table(['object', 'markers', 'configuration (mm)', 'frames',
                           'translation median (mm)', 'rotation median (deg)'],
      d.object_accuracy.map((o) => [o.object, o.accuracy.markers, o.accuracy.configuration_mm,
                                    o.accuracy.frames, o.accuracy.object_translation_median_mm,
                                    o.accuracy.object_rotation_median_deg]),
      [0, 1, 1, 1, 1, 1]));
    for (const o of d.object_accuracy) {
      box.appendChild(el('h3', null, 'Against the ground truth: ' + o.object));
      box.appendChild(jsonNode(o.accuracy, 0));
    }
  } else if (d.accuracy) {
    box.appendChild(el('h3', null, 'Against the ground truth (--truth)'));
    box.appendChild(jsonNode(d.accuracy, 0));
  }
}

// Several objects (summary.json `objects`): each object's markers, poses and its own certificate
// (the one above is the worst object's), a verdict badge per object.
function drawObjects(d, box) {
  const objs = (d.summary || {}).objects;
  if (!Array.isArray(objs) || !objs.length) return;
  box.appendChild(el('h3', null, 'Objects (' + objs.length + ')'));
  const verdictOf = (o) => (o.certificate && o.certificate.verdict !== undefined
    ? String(o.certificate.verdict) : 'not computed');
  box.appendChild(table(['object', 'markers', 'frames posed', 'RMS alone (px)', 'verdict'],
    objs.map((o) => [o.id, (o.markers || []).join(','), o.frames_posed, o.final_rms_px,
                     { text: verdictOf(o), cls: 'verdict-' + verdictOf(o) }]), [0, 0, 1, 1, 0]));
  // Each object's certificate folded under its verdict (open one to read it).
  for (const o of objs) {
    const details = el('details');
    const summary = el('summary', null, 'certificate of ' + o.id + ' ');
    const badge = verdictBadge(verdictOf(o));
    summary.appendChild(badge);
    details.appendChild(summary);
    const wide = el('div', { class: 'wide' });
    if (o.certificate) wide.appendChild(jsonNode(o.certificate, 0));
    details.appendChild(wide);
    box.appendChild(details);
    registerPanel('object:' + o.id, badge, [[VERDICT_COLOURS[badge.dataset.kind], 100]]);
  }
}
