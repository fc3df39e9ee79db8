// 3D view: camera frusta, the markers at one frame set's pose and the object paths, drawn with a
// small perspective projection of our own onto a 2D canvas. The view orbits the scene centre:
// it starts behind and above the reference camera, looking along its z axis (rig frame: x right,
// y down, z forward, as every camera frame here).

const VIEW_AXES = ['#e41a1c', '#4daf4a', '#377eb8'];

function sceneOf(d) {
  const cal = d.calibration;
  const pts = [];
  for (const c of cal.cameras) pts.push(c.rig_from_camera.t);
  const objs = d.trajectory.objects || {};
  for (const id of Object.keys(objs)) for (const p of objs[id].pose) pts.push(p.t);
  const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  for (const p of pts) for (let k = 0; k < 3; ++k) {
    lo[k] = Math.min(lo[k], p[k]);
    hi[k] = Math.max(hi[k], p[k]);
  }
  const centre = [0, 1, 2].map((k) => 0.5 * (lo[k] + hi[k]));
  const size = Math.max(0.2, Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]));
  return { centre: centre, size: size };
}

// Frustum of a camera in the rig frame: centre + 4 far corners at `depth` m, from the pixel
// corners through a pinhole with K (distortion left out; rays clamped to ~63 deg for fisheyes).
function frustum(cam, depth) {
  const K = cam.K;
  const corners = [[0, 0], [cam.width, 0], [cam.width, cam.height], [0, cam.height]];
  const far = corners.map(([u, v]) => {
    let x = (u - K[2]) / K[0], y = (v - K[3]) / K[1];
    const r = Math.hypot(x, y);
    if (r > 2) { x *= 2 / r; y *= 2 / r; }
    return applyPose(cam.rig_from_camera, [x * depth, y * depth, depth]);
  });
  return { apex: cam.rig_from_camera.t, far: far };
}

// The trajectory row of each object nearest to frame number `frame`.
function posesAt(d, frame) {
  const out = {};
  const objs = d.trajectory.objects || {};
  for (const id of Object.keys(objs)) {
    const f = objs[id].frame;
    if (!f.length) continue;
    let lo = 0, hi = f.length - 1;
    while (lo < hi) {
      const mid = (lo + hi) >> 1;
      if (f[mid] < frame) lo = mid + 1; else hi = mid;
    }
    if (lo > 0 && Math.abs(f[lo - 1] - frame) <= Math.abs(f[lo] - frame)) lo -= 1;
    out[id] = objs[id].pose[lo];
  }
  return out;
}

class View3d {
  constructor(canvas, d) {
    this.canvas = canvas;
    this.g = canvas.getContext('2d');
    this.d = d;
    this.scene = sceneOf(d);
    this.frame = 0;
    this.objectsDrawn = [];  // indices of the objects whose markers the last draw showed
    this.reset();
  }
  reset() {
    this.yaw = 0.35;
    this.pitch = 0.35;
    this.zoom = 1.0;
    this.fit();
  }
  // Zoom (a screen scale) at which the cameras and paths fill ~85 % of the canvas.
  fit() {
    const cal = this.d.calibration, objs = this.d.trajectory.objects || {};
    const pts = cal.cameras.map((c) => c.rig_from_camera.t);
    for (const id of Object.keys(objs)) for (const p of objs[id].pose) pts.push(p.t);
    let worst = 0;
    for (const p of pts) {
      const s = this.project(p);
      if (!s) continue;
      worst = Math.max(worst, Math.abs(s[0] - this.canvas.width / 2) / (this.canvas.width / 2),
                       Math.abs(s[1] - this.canvas.height / 2) / (this.canvas.height / 2));
    }
    if (worst > 1e-6) this.zoom *= 0.85 / worst;
  }
  // Rig point -> [screen x, screen y, depth] or null behind the viewer.
  project(p) {
    const c = this.scene.centre;
    // Display frame: right = x, up = -y, toward the viewer = -z.
    let x = p[0] - c[0], y = -(p[1] - c[1]), z = -(p[2] - c[2]);
    const cy = Math.cos(this.yaw), sy = Math.sin(this.yaw);
    [x, z] = [cy * x + sy * z, -sy * x + cy * z];
    const cp = Math.cos(this.pitch), sp = Math.sin(this.pitch);
    [y, z] = [cp * y - sp * z, sp * y + cp * z];
    const dist = 1.25 * this.scene.size;
    const depth = dist - z;
    if (depth < 1e-3 * this.scene.size) return null;
    const f = this.zoom * Math.min(this.canvas.width, this.canvas.height);
    return [this.canvas.width / 2 + f * x / depth, this.canvas.height / 2 - f * y / depth, depth];
  }
  line(a, b, colour, width) {
    const pa = this.project(a), pb = this.project(b);
    if (!pa || !pb) return;
    const g = this.g;
    g.strokeStyle = colour;
    g.lineWidth = width;
    g.beginPath();
    g.moveTo(pa[0], pa[1]);
    g.lineTo(pb[0], pb[1]);
    g.stroke();
  }
  label(p, text, colour) {
    const s = this.project(p);
    if (!s) return;
    this.g.fillStyle = colour;
    this.g.font = '12px sans-serif';
    this.g.fillText(text, s[0] + 6, s[1] - 6);
  }
  drawAxes() {
    const L = 0.15 * this.scene.size;
    for (let k = 0; k < 3; ++k) {
      const tip = [0, 0, 0];
      tip[k] = L;
      this.line([0, 0, 0], tip, VIEW_AXES[k], 2);
    }
  }
  drawPaths() {
    const objs = this.d.trajectory.objects || {};
    Object.keys(objs).forEach((id, i) => {
      const g = this.g;
      g.strokeStyle = paletteColour(i + 5);
      g.lineWidth = 1.5;
      g.beginPath();
      let open = false;
      for (const pose of objs[id].pose) {
        const s = this.project(pose.t);
        if (!s) { open = false; continue; }
        if (open) g.lineTo(s[0], s[1]); else g.moveTo(s[0], s[1]);
        open = true;
      }
      g.stroke();
    });
  }
  // Every marker square of every object at its pose, far ones first.
  drawMarkers() {
    const poses = posesAt(this.d, this.frame);
    const quads = [];
    this.d.calibration.objects.forEach((o, i) => {
      const pose = poses[o.id];
      if (!pose) return;
      for (const m of o.markers) {
        const h = m.size / 2;
        const rig_from_marker = composePose(pose, m.object_from_marker);
        const pts = [[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]].map(
          (c) => this.project(applyPose(rig_from_marker, c)));
        if (pts.some((p) => !p)) continue;
        quads.push({ pts: pts, depth: pts.reduce((s, p) => s + p[2], 0) / 4, object: i, id: m.id });
      }
    });
    quads.sort((a, b) => b.depth - a.depth);
    this.objectsDrawn = [...new Set(quads.map((q) => q.object))].sort((a, b) => a - b);
    const g = this.g;
    for (const q of quads) {
      g.fillStyle = objectColour(q.object);
      g.strokeStyle = '#222222';
      g.lineWidth = 1;
      g.beginPath();
      q.pts.forEach((p, k) => (k ? g.lineTo(p[0], p[1]) : g.moveTo(p[0], p[1])));
      g.closePath();
      g.fill();
      g.stroke();
    }
    return quads.length;
  }
  drawCameras() {
    const depth = 0.12 * this.scene.size;
    this.d.calibration.cameras.forEach((cam, i) => {
      const colour = paletteColour(i);
      const f = frustum(cam, depth);
      for (let k = 0; k < 4; ++k) {
        this.line(f.apex, f.far[k], colour, 2.5);
        this.line(f.far[k], f.far[(k + 1) % 4], colour, 2.5);
      }
      const s = this.project(f.apex);
      if (s) {
        this.g.fillStyle = colour;
        this.g.fillRect(Math.round(s[0]) - 4, Math.round(s[1]) - 4, 9, 9);
      }
      const ref = cam.id === this.d.calibration.reference_camera ? ' (reference)' : '';
      this.label(f.apex, cam.id + ref, '#111111');
    });
  }
  draw() {
    const g = this.g;
    g.fillStyle = '#fbfbfb';
    g.fillRect(0, 0, this.canvas.width, this.canvas.height);
    this.drawAxes();
    this.drawPaths();
    const n = this.drawMarkers();
    this.drawCameras();
    g.fillStyle = '#555555';
    g.font = '12px sans-serif';
    g.fillText('scene ' + fmt(this.scene.size, 2) + ' m across; ' + n + ' markers drawn', 10, 18);
    return n;
  }
  // Mouse: drag rotates, wheel zooms, double-click resets.
  attach() {
    const c = this.canvas;
    let last = null;
    c.addEventListener('pointerdown', (e) => {
      last = [e.clientX, e.clientY];
      try {
        c.setPointerCapture(e.pointerId);  // keeps the drag when the mouse leaves the canvas
      } catch (err) {
        // A synthetic event's pointer cannot be captured; the drag works without.
      }
    });
    c.addEventListener('pointerup', () => { last = null; });
    c.addEventListener('pointermove', (e) => {
      if (!last) return;
      this.yaw += 0.01 * (e.clientX - last[0]);
      this.pitch = Math.max(-1.55, Math.min(1.55, this.pitch + 0.01 * (e.clientY - last[1])));
      last = [e.clientX, e.clientY];
      this.draw();
    });
    c.addEventListener('wheel', (e) => {
      e.preventDefault();
      this.zoom = Math.max(0.01, Math.min(100, this.zoom * Math.exp(-0.0015 * e.deltaY)));
      this.draw();
    }, { passive: false });
    c.addEventListener('dblclick', () => { this.reset(); this.draw(); });
  }
}

function drawView3d(d) {
  const canvas = document.getElementById('view3d');
  const view = new View3d(canvas, d);
  const slider = document.getElementById('frame-slider');
  const label = document.getElementById('frame-label');
  const objs = d.trajectory.objects || {};
  const first = Object.keys(objs)[0];
  const frames = first ? objs[first].frame : [];
  slider.max = String(Math.max(0, frames.length - 1));
  slider.value = String(Math.floor(frames.length / 2));
  const update = () => {
    view.frame = frames.length ? frames[Number(slider.value)] : 0;
    label.textContent = frames.length ? 'frame ' + view.frame + ' (' + first + ')'
                                      : 'no trajectory rows: markers not placed';
    return view.draw();
  };
  slider.addEventListener('input', update);
  view.attach();
  update();
  const colours = d.calibration.cameras.map((c, i) => [paletteColour(i), 30]);
  // Each object whose markers are drawn: its colour (every object is shown, not the first only).
  for (const i of view.objectsDrawn) colours.push([objectColour(i), 30]);
  registerPanel('view3d', canvas, colours);
}
