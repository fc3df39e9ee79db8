#!/usr/bin/env python3
"""Compares live poses (a CSV of `mctrack listen --csv` or pose_recorder.py) with a ground-truth
trajectory.csv (docs/formats.md, e.g. OUT/gt/trajectory.csv of `mctrack simulate`).

A pose with frame_set_seq n shows scene frame (first_frame + n) mod K (the sim backend cycles K =
preload_frames frames); with --scene-period-ns P it shows the frame of grid instant
k = exposure_mono_ns // P on a back-and-forth cycle instead, 0, 1, .., K-1, K-2, .., 1, 0, ..
(a scene on a clock: tests/aravis/mct_fake_gige --scene-fps). Only TRACKING poses are
compared, each with the ground-truth row of its frame and object. Position error = |p - p_gt| in
mm; rotation error = angle of q_gt^-1 * q in deg (both rig_from_object). p95 interpolates
linearly between order statistics.

Usage: compare_trajectory.py POSES.csv TRAJECTORY.csv [--first-frame F] [--period-frames K]
       [--scene-period-ns P] [--objects a,b] [--max-median-mm X] [--max-median-deg X]
       [--min-poses N] [--json OUT]
Exit 0 when every given threshold holds, 1 when one is violated, 2 on unreadable input.
"""
import argparse
import csv
import json
import math
import sys

POSE_COLUMNS = ["frame_set_seq", "object", "state", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz"]
TRAJ_HEADER = ["frame", "t_ns", "object", "qw", "qx", "qy", "qz", "tx", "ty", "tz", "rms_px",
               "cameras", "markers"]


def die(msg):
    print("compare_trajectory: error: " + msg, file=sys.stderr)
    sys.exit(2)


def read_truth(path):
    truth = {}
    with open(path, newline="") as f:
        rows = csv.reader(f)
        if next(rows, None) != TRAJ_HEADER:
            die("%s: header is not %s" % (path, ",".join(TRAJ_HEADER)))
        for line, r in enumerate(rows, start=2):
            try:
                q = [float(v) for v in r[3:7]]
                t = [float(v) for v in r[7:10]]
                truth[(int(r[0]), r[2])] = (t, q)
            except (ValueError, IndexError):
                die("%s:%d: bad row" % (path, line))
    if not truth:
        die(path + ": no rows")
    return truth


def read_poses(path):
    with open(path, newline="") as f:
        rows = csv.DictReader(f)
        missing = [c for c in POSE_COLUMNS if c not in (rows.fieldnames or [])]
        if missing:
            die("%s: missing columns %s" % (path, ",".join(missing)))
        try:
            return [dict(seq=int(r["frame_set_seq"]), object=r["object"], state=r["state"],
                         exposure_ns=int(r.get("exposure_mono_ns") or 0),
                         p=[float(r[c]) for c in ("x_m", "y_m", "z_m")],
                         q=[float(r[c]) for c in ("qw", "qx", "qy", "qz")]) for r in rows]
        except (ValueError, TypeError):
            die("%s: bad number" % path)


def rotation_error_deg(q, g):
    """Angle of g^-1 * q: 2 atan2(|vec|, |w|) of the product (robust near 0)."""
    n = math.sqrt(sum(v * v for v in q))
    q = [v / n for v in q]
    n = math.sqrt(sum(v * v for v in g))
    g = [v / n for v in g]
    w = g[0] * q[0] + g[1] * q[1] + g[2] * q[2] + g[3] * q[3]
    x = g[0] * q[1] - g[1] * q[0] - g[2] * q[3] + g[3] * q[2]
    y = g[0] * q[2] + g[1] * q[3] - g[2] * q[0] - g[3] * q[1]
    z = g[0] * q[3] - g[1] * q[2] + g[2] * q[1] - g[3] * q[0]
    return math.degrees(2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w)))


def percentile(values, f):
    if not values:
        return float("nan")
    s = sorted(values)
    k = f * (len(s) - 1)
    lo = math.floor(k)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (k - lo)


def seq_gaps(poses):
    """Frame sets missing between consecutive poses of each object, in file order."""
    last, gaps = {}, {}
    for p in poses:
        prev = last.get(p["object"])
        if prev is not None and p["seq"] - prev > 1:
            gaps[p["object"]] = gaps.get(p["object"], 0) + p["seq"] - prev - 1
        last[p["object"]] = p["seq"]
    return gaps


def scene_frame(k, n):
    """Grid instant k of a back-and-forth cycle over n frames (as mct_fake_gige's SceneFrame)."""
    if n < 2:
        return 0
    i = k % (2 * n - 2)
    return i if i < n else 2 * n - 2 - i


def compare(poses, truth, first, period, scene_period_ns=0):
    pos, rot, states, no_truth = [], [], {}, 0
    for p in poses:
        states[p["state"]] = states.get(p["state"], 0) + 1
        if p["state"] != "TRACKING":
            continue
        if scene_period_ns > 0:
            frame = scene_frame(first + p["exposure_ns"] // scene_period_ns, period)
        else:
            frame = (first + p["seq"]) % period
        g = truth.get((frame, p["object"]))
        if g is None:
            no_truth += 1
            continue
        pos.append(1e3 * math.dist(p["p"], g[0]))
        rot.append(rotation_error_deg(p["q"], g[1]))
    return pos, rot, states, no_truth


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("poses")
    ap.add_argument("trajectory")
    ap.add_argument("--first-frame", type=int, default=0)
    ap.add_argument("--period-frames", type=int, default=0,
                    help="K; default: the largest ground-truth frame + 1")
    ap.add_argument("--scene-period-ns", type=int, default=0,
                    help="P: a pose shows the back-and-forth frame of exposure_mono_ns // P")
    ap.add_argument("--objects", help="comma-separated object ids (default: all)")
    ap.add_argument("--max-median-mm", type=float)
    ap.add_argument("--max-median-deg", type=float)
    ap.add_argument("--min-poses", type=int, default=0, help="compared TRACKING poses")
    ap.add_argument("--json", help="also write the summary as JSON")
    a = ap.parse_args()
    truth = read_truth(a.trajectory)
    period = a.period_frames or max(f for f, _ in truth) + 1
    if period < 1:
        die("--period-frames must be >= 1")
    poses = read_poses(a.poses)
    if a.objects:
        keep = set(a.objects.split(","))
        poses = [p for p in poses if p["object"] in keep]
    pos, rot, states, no_truth = compare(poses, truth, a.first_frame, period, a.scene_period_ns)
    gaps = seq_gaps(poses)
    s = {"poses": len(poses), "states": states, "tracking": states.get("TRACKING", 0),
         "compared": len(pos), "no_truth": no_truth, "seq_gaps": sum(gaps.values()),
         "seq_gaps_per_object": gaps, "period_frames": period, "first_frame": a.first_frame,
         "position_mm": {"median": percentile(pos, 0.5), "p95": percentile(pos, 0.95),
                         "max": max(pos, default=float("nan"))},
         "rotation_deg": {"median": percentile(rot, 0.5), "p95": percentile(rot, 0.95),
                          "max": max(rot, default=float("nan"))}}
    print("poses %d (%s), TRACKING %d, compared %d, no ground truth %d, seq gaps %d"
          % (s["poses"], ", ".join("%s %d" % kv for kv in sorted(states.items())),
             s["tracking"], s["compared"], no_truth, s["seq_gaps"]))
    for key, unit in (("position_mm", "mm"), ("rotation_deg", "deg")):
        e = s[key]
        print("%s error %s: median %.3f p95 %.3f max %.3f"
              % (key.split("_")[0], unit, e["median"], e["p95"], e["max"]))
    bad = []
    if s["compared"] < a.min_poses:
        bad.append("compared %d poses < --min-poses %d" % (s["compared"], a.min_poses))
    for limit, key, name in ((a.max_median_mm, "position_mm", "--max-median-mm"),
                             (a.max_median_deg, "rotation_deg", "--max-median-deg")):
        m = s[key]["median"]
        if limit is not None and not m <= limit:  # nan (nothing compared) fails too
            bad.append("median %s %.3f > %s %g" % (key, m, name, limit))
    s["violations"] = bad
    if a.json:
        with open(a.json, "w") as f:
            json.dump(s, f, indent=2)
    for b in bad:
        print("FAIL: " + b)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
