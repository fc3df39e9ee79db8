#!/usr/bin/env python3
"""Where a frame set's time goes in bench/aravis.sh (stdlib only).

  aravis_phases.py --fps F --poses POSES.csv [--cpu CPU.json] FILL0.txt FILL1.txt ...

The fakes' side, from each mct_fake_gige --fill-log (one "begin end" CLOCK_MONOTONIC ns line per
frame; namespaces share that clock): trigger k of the grid k * P (P = int(1e9 / F), mctrackd's
software-trigger grid) -> the fake's fill begin (its thread took the trigger) and end (its
packets follow); per trigger that every fake served, the spread of the fill begins and ends
across the fakes (max - min). mctrackd's side, from the pose CSV (poses inside the cpu window
when --cpu is given): first frame arrival -> last camera's detection done -> solve done ->
publish; with --cameras N also first arrival -> publish of the sets fused from all N cameras
(the whole pipeline's latency when every frame comes). Prints one JSON object; percentiles nearest-rank.
"""
import argparse
import csv
import json
import math


def pct(v, q):
    s = sorted(v)
    return s[max(0, math.ceil(q * len(s)) - 1)] if s else float("nan")


def dist_ms(v):
    v = [x * 1e-6 for x in v]
    return {"n": len(v), "p50": round(pct(v, 0.5), 3), "p99": round(pct(v, 0.99), 3),
            "max": round(max(v), 3) if v else float("nan")}


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--fps", type=float, required=True)
    p.add_argument("--poses", required=True)
    p.add_argument("--cpu")
    p.add_argument("--cameras", type=int, default=0, help="N: also the sets fused from all N")
    p.add_argument("fills", nargs="*")
    a = p.parse_args()
    period = int(1e9 / a.fps)
    t0, t1 = -math.inf, math.inf
    if a.cpu:
        c = json.load(open(a.cpu))
        t0, t1 = c["t0_ns"], c["t1_ns"]
    out = {}
    per_fake = []
    for path in a.fills:
        by_k = {}
        for line in open(path):
            b, e = (int(x) for x in line.split())
            if t0 <= b <= t1:
                by_k.setdefault(b // period, (b, e))  # a second fill of one tick: a late one
        per_fake.append(by_k)
    if per_fake:
        common = set.intersection(*(set(f) for f in per_fake))
        out["fakes"] = {
            "triggers_all_served": len(common),
            "trigger_to_fill_begin": dist_ms([f[k][0] - k * period for f in per_fake
                                              for k in common]),
            "fill_duration": dist_ms([f[k][1] - f[k][0] for f in per_fake for k in common]),
            "fill_begin_spread": dist_ms([max(f[k][0] for f in per_fake) -
                                          min(f[k][0] for f in per_fake) for k in common]),
            "fill_end_spread": dist_ms([max(f[k][1] for f in per_fake) -
                                        min(f[k][1] for f in per_fake) for k in common]),
        }
    rows = []
    with open(a.poses, newline="") as f:
        for r in csv.DictReader(f):
            try:
                v = {k: int(r[k + "_mono_ns"]) for k in
                     ("exposure", "arrival", "detection_done", "solve_done", "publish")}
                v["cameras"] = int(r["num_cameras"])
            except (KeyError, ValueError):
                continue
            if t0 <= v["publish"] <= t1:
                rows.append(v)
    seen = {}
    for v in rows:  # one row per object: the set's stamps are the same
        seen.setdefault((v["exposure"], v["arrival"]), v)
    sets = list(seen.values())
    out["mctrackd"] = {
        "trigger_to_first_arrival": dist_ms([v["arrival"] - v["exposure"] for v in sets]),
        "first_arrival_to_detection_done": dist_ms([v["detection_done"] - v["arrival"]
                                                    for v in sets]),
        "detection_done_to_solve_done": dist_ms([v["solve_done"] - v["detection_done"]
                                                 for v in sets]),
        "solve_done_to_publish": dist_ms([v["publish"] - v["solve_done"] for v in sets]),
        "first_arrival_to_publish": dist_ms([v["publish"] - v["arrival"] for v in sets]),
    }
    if a.cameras:  # the sets fused from every camera (none published at the deadline)
        out["mctrackd"]["complete_sets_first_arrival_to_publish"] = dist_ms(
            [v["publish"] - v["arrival"] for v in sets if v["cameras"] >= a.cameras])
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
