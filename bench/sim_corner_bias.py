#!/usr/bin/env python3
# Systematic corner bias of a session recorded from mctrackd's sim backend (rendered images,
# the daemon's detector) against the exact projections of the same scene frames:
#   mctrack simulate --preset P --seed S --frames K --no-images --corners exact --corner-noise 0 --out REF
#   python3 bench/sim_corner_bias.py SESSION REF/detections.jsonl
# (P, S, K those of the sim backend's params: preset, seed, preload_frames). SESSION/frames.csv
# maps each recorded frame set to its scene frame (source_frame). Per camera: the mean relative
# difference of the marker side length (a +0.2 % larger side puts the camera 0.2 % of its working
# distance closer in a calibration, which no residual shows: docs/benchmarks.md), the mean
# centre offset and the median largest corner difference. A camera moved after the reference
# (the bump hook) differs by its move, not by bias.
import csv
import json
import math
import statistics as st
import sys


def frames(path):
    lines = open(path).read().splitlines()
    return [json.loads(line) for line in lines[1:] if line.strip()]


def side(c):
    return sum(math.dist(c[i], c[(i + 1) % 4]) for i in range(4)) / 4


session, ref_path = sys.argv[1], sys.argv[2]
ref = {f["frame"]: f for f in frames(ref_path)}
source = {int(r["frame"]): int(r["source_frame"]) for r in csv.DictReader(open(session + "/frames.csv"))}
stats = {}
for f in frames(session + "/detections.jsonl"):
    r = ref.get(source.get(f["frame"], -1))
    if not r:
        continue
    for cam, dets in f["cameras"].items():
        exact = {d["id"]: d["corners"] for d in r["cameras"].get(cam, [])}
        for d in dets:
            if d["id"] not in exact:
                continue
            a, b = d["corners"], exact[d["id"]]
            s = stats.setdefault(cam, {"side": [], "dx": [], "dy": [], "max": []})
            s["side"].append(side(a) / side(b) - 1)
            s["dx"].append(sum(p[0] for p in a) / 4 - sum(p[0] for p in b) / 4)
            s["dy"].append(sum(p[1] for p in a) / 4 - sum(p[1] for p in b) / 4)
            s["max"].append(max(math.dist(p, q) for p, q in zip(a, b)))
for cam, s in sorted(stats.items()):
    n = len(s["side"])
    se = st.stdev(s["side"]) / math.sqrt(n) if n > 1 else float("nan")
    print("%s: %d detections, side %+.3f %% (standard error %.3f %%), centre %+.3f, %+.3f px, "
          "largest corner difference median %.3f px" % (cam, n, 100 * st.mean(s["side"]), 100 * se,
                                                       st.mean(s["dx"]), st.mean(s["dy"]),
                                                       st.median(s["max"])))
