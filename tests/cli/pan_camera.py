#!/usr/bin/env python3
"""Pans one camera of a calibration or simulated scene about the point it looks at: its
rig_from_camera becomes rig_from_camera * T(c) * R * T(-c), R a turn of DEG degrees about the
camera's own y axis (a pan) and c the point on its optical axis nearest to the other cameras'
optical axes (the rig's cameras all look at one place), so that point stays where it was and
only the turn shows. Usage: pan_camera.py IN OUT CAMERA_INDEX DEG"""
import math
import re
import sys

from move_camera import qmul, rotate


def main():
    src, dst, index, deg = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
    lines = open(src).read().split("\n")
    pose_re = re.compile(r"^(\s*rig_from_camera: )\{q: \[([^\]]*)\], t: \[([^\]]*)\]\}(.*)$")
    poses = []  # (line, q, t)
    for i, line in enumerate(lines):
        m = pose_re.match(line)
        if m:
            poses.append((i, [float(v) for v in m.group(2).split(",")], [float(v) for v in m.group(3).split(",")]))
    if index >= len(poses) or len(poses) < 2:
        sys.exit("no camera %d among %d" % (index, len(poses)))
    _, q, t = poses[index]
    axis = rotate(q, [0.0, 0.0, 1.0])
    # The distance d along this camera's axis nearest (least squares) to the others' axes.
    num = den = 0.0
    for j, (_, qo, to) in enumerate(poses):
        if j == index:
            continue
        u = rotate(qo, [0.0, 0.0, 1.0])
        w = [a - b for a, b in zip(t, to)]
        b = sum(x * y for x, y in zip(axis, u))
        dw, uw = sum(x * y for x, y in zip(axis, w)), sum(x * y for x, y in zip(u, w))
        # Closest points t + d axis, to + e u: d = (b uw - dw) / (1 - b^2).
        if 1.0 - b * b > 1e-6:
            num += (b * uw - dw) / (1.0 - b * b)
            den += 1.0
    d = num / den
    half = math.radians(deg) / 2
    r = [math.cos(half), 0.0, math.sin(half), 0.0]
    c = [0.0, 0.0, d]
    shift = [a - b for a, b in zip(c, rotate(r, c))]  # T(c) R T(-c) = (R, c - R c)
    nq = qmul(q, r)
    nt = [a + b for a, b in zip(t, rotate(q, shift))]
    i, _, _ = poses[index]
    m = pose_re.match(lines[i])
    lines[i] = "%s{q: [%s], t: [%s]}%s" % (m.group(1), ", ".join(repr(v) for v in nq),
                                          ", ".join(repr(v) for v in nt), m.group(4))
    open(dst, "w").write("\n".join(lines))
    print("camera %d panned %.3f deg about the point %.3f m along its axis" % (index, deg, d))


if __name__ == "__main__":
    main()
