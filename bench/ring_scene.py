#!/usr/bin/env python3
"""A simulator scene (mctrack simulate --scene) with N cameras on rings around the object, for
the scale-out benchmarks (docs/benchmarks.md, "Scale-out over LCM"): the presets have at most 5
cameras. Takes a preset's scene.yaml (render settings, object, trajectory; e.g. written by
`mctrack simulate --preset paper-r0.9 --out DIR`) and replaces its cameras with N copies of its
first camera's intrinsics, placed on rings (ring r at elevation +-15, +-35 deg ... alternating,
cameras spread in azimuth and staggered between rings) at --radius m from the trajectory's
centre, each looking at it. Rig frame: the preset's (camera 0 of the preset at the origin); the
cameras are named cam0..camN-1. Plain text in and out (no YAML module: the file's layout is
the simulator's own, capture/sim/scene_io.cc): everything but the cameras block is kept.

Usage: ring_scene.py --base scene.yaml --cameras N [--radius R] [--per-ring M] --out scene.yaml
"""
import argparse
import math
import re
import sys


def quat_from_matrix(m):
    """[w, x, y, z] of a rotation matrix (rows)."""
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        return [0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s,
                (m[1][0] - m[0][1]) / s]
    i = max(range(3), key=lambda k: m[k][k])
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1.0 + m[i][i] - m[j][j] - m[k][k]) * 2
    q = [0.0] * 4
    q[0] = (m[k][j] - m[j][k]) / s
    q[1 + i] = 0.25 * s
    q[1 + j] = (m[j][i] + m[i][j]) / s
    q[1 + k] = (m[k][i] + m[i][k]) / s
    return q


def norm(v):
    n = math.sqrt(sum(x * x for x in v))
    return [x / n for x in v]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--base", required=True)
    p.add_argument("--cameras", type=int, required=True)
    p.add_argument("--radius", type=float, default=0.94)
    p.add_argument("--per-ring", type=int, default=8)
    p.add_argument("--out", required=True)
    a = p.parse_args()
    if a.cameras < 1 or a.per_ring < 1 or a.radius <= 0:
        print("ring_scene: --cameras, --per-ring and --radius must be > 0", file=sys.stderr)
        return 2
    text = open(a.base).read()
    m = re.search(r"^cameras:\n(.*?)^objects:", text, re.S | re.M)
    if not m:
        print("ring_scene: no cameras block in %s" % a.base, file=sys.stderr)
        return 2
    first = m.group(1).split("\n  - id: ")[0]
    proto = [l.strip() for l in first.splitlines()[1:]
             if l.strip().split(":")[0] in ("width", "height", "model", "K", "dist")]
    # The object's centre in the rig frame: rig_from_world's translation (the presets centre
    # the trajectory at the world origin).
    t = re.search(r"rig_from_world: \{q: \[[^]]*\], t: \[([^]]*)\]", text)
    centre = [float(v) for v in t.group(1).split(",")]
    up = [0.0, -1.0, 0.0]
    rings = (a.cameras + a.per_ring - 1) // a.per_ring
    cams = []
    for i in range(a.cameras):
        r, k = divmod(i, a.per_ring)
        n_here = min(a.per_ring, a.cameras - r * a.per_ring)
        elev = math.radians((15 + 20 * (r // 2)) * (1 if r % 2 == 0 else -1)) if rings > 1 \
            else math.radians(15)
        az = 2 * math.pi * k / n_here + (math.pi / n_here) * (r % 2)
        # Position: centre + radius * (cos(elev) * horizontal direction + sin(elev) * up).
        hx, hz = math.sin(az), -math.cos(az)  # az 0: the preset's camera 0 side (-z of centre)
        pos = [centre[0] + a.radius * math.cos(elev) * hx + a.radius * math.sin(elev) * up[0],
               centre[1] + a.radius * math.sin(elev) * up[1],
               centre[2] + a.radius * math.cos(elev) * hz]
        z = norm([centre[j] - pos[j] for j in range(3)])  # optical axis to the centre
        x = norm(cross(z, up))  # image x: horizontal
        y = cross(z, x)  # image y: down
        rot = [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]]  # columns: axes
        q = quat_from_matrix(rot)
        cams.append("  - id: cam%d\n" % i + "".join("    %s\n" % l for l in proto) +
                    "    rig_from_camera: {q: [%s], t: [%s]}\n" %
                    (", ".join("%.17g" % v for v in q), ", ".join("%.17g" % v for v in pos)))
    out = text[:m.start(1)] + "".join(cams) + text[m.end(1):]
    out = re.sub(r"^name: (.*)$", lambda n: "name: %s-ring%d" % (n.group(1), a.cameras), out,
                 count=1, flags=re.M)
    open(a.out, "w").write(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
