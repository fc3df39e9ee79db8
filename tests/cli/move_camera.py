#!/usr/bin/env python3
"""Moves one camera of a simulated scene (mctrack simulate's OUT/scene.yaml): its
rig_from_camera becomes rig_from_camera * bump, the bump a rotation of DEG degrees about the
camera's axis (1, 1, 0)/sqrt(2) and a translation of MM millimetres along its (1, -1, 1)/sqrt(3)
(both in the camera's own frame). Usage: move_camera.py SCENE_IN SCENE_OUT CAMERA_INDEX MM DEG"""
import math
import re
import sys


def qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return [aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw]


def rotate(q, v):
    w, x, y, z = qmul(qmul(q, [0.0] + v), [q[0], -q[1], -q[2], -q[3]])
    return [x, y, z]


def main():
    src, dst, index, mm, deg = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5])
    lines = open(src).read().split("\n")
    pose_re = re.compile(r"^(\s*rig_from_camera: )\{q: \[([^\]]*)\], t: \[([^\]]*)\]\}(.*)$")
    seen = -1
    for i, line in enumerate(lines):
        m = pose_re.match(line)
        if not m:
            continue
        seen += 1
        if seen != index:
            continue
        q = [float(v) for v in m.group(2).split(",")]
        t = [float(v) for v in m.group(3).split(",")]
        half = math.radians(deg) / 2
        s = math.sin(half) / math.sqrt(2)
        bq = [math.cos(half), s, s, 0.0]
        bt = [mm * 1e-3 / math.sqrt(3) * c for c in (1.0, -1.0, 1.0)]
        nq = qmul(q, bq)
        nt = [a + b for a, b in zip(rotate(q, bt), t)]
        lines[i] = "%s{q: [%s], t: [%s]}%s" % (m.group(1), ", ".join(repr(v) for v in nq),
                                              ", ".join(repr(v) for v in nt), m.group(4))
        break
    else:
        sys.exit("camera %d: no rig_from_camera line in %s" % (index, src))
    open(dst, "w").write("\n".join(lines))


if __name__ == "__main__":
    main()
