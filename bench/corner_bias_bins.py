#!/usr/bin/env python3
# Bins the per-marker size errors of `bench_imaging PRESET FRAMES SEED markers ...` (CSV on
# stdout) by camera, view angle, marker size and side class, to see which factor carries the
# per-camera size bias (docs/benchmarks.md, "What carries the per-camera size bias"):
#   bench_imaging paper-r0.9 90 1 markers > A.csv   [B.csv: another chain or estimator setting]
#   python3 bench/corner_bias_bins.py A.csv [B.csv] [max_frame=90]
# With B, the markers detected in both are compared (the sets differ between renders).
# Side classes: "wide" = the sides at least 0.85 as wide across as the widest (a foreshortened
# marker's short sides), "narrow" = under 0.6 of it.
import csv
import statistics as st
import sys


def load(path, max_frame):
    sides = {}
    for r in csv.DictReader(open(path)):
        if int(r["frame"]) < max_frame:
            sides[(r["cam"], r["frame"], r["id"], r["side"])] = r
    return sides


def mean(v):
    return 100 * st.mean(v) if v else float("nan")


args = [a for a in sys.argv[1:] if not a.isdigit()]
max_frame = int(next((a for a in sys.argv[1:] if a.isdigit()), 90))
runs = [load(a, max_frame) for a in args]
common = set(runs[0])
for r in runs[1:]:
    common &= set(r)
markers = sorted({k[:3] for k in common})
f = lambda run, m, key: float(run[m + ("0",)][key])
print("markers in all runs: %d (max frame %d)" % (len(markers), max_frame))
print("\n| camera | markers | " + " | ".join("size %% %s" % a for a in args) + " |")
print("|---|---|" + "---|" * len(args))
for cam in sorted({m[0] for m in markers}):
    ms = [m for m in markers if m[0] == cam]
    print("| cam%s | %d | " % (cam, len(ms)) +
          " | ".join("%+.3f" % mean([f(r, m, "size_err") for m in ms]) for r in runs) + " |")
print("\n| view angle deg | markers | " + " | ".join("size %% %s" % a for a in args) + " |")
print("|---|---|" + "---|" * len(args))
for lo, hi in [(0, 35), (35, 50), (50, 60), (60, 71)]:
    ms = [m for m in markers if lo <= f(runs[0], m, "angle") < hi]
    print("| %d-%d | %d | " % (lo, hi, len(ms)) +
          " | ".join("%+.3f" % mean([f(r, m, "size_err") for m in ms]) for r in runs) + " |")
print("\n| side px | markers | " + " | ".join("size %% %s" % a for a in args) + " |")
print("|---|---|" + "---|" * len(args))
for lo, hi in [(0, 18), (18, 21), (21, 24), (24, 99)]:
    ms = [m for m in markers if lo <= f(runs[0], m, "side_px") < hi]
    if ms:
        print("| %d-%d | %d | " % (lo, hi, len(ms)) +
              " | ".join("%+.3f" % mean([f(r, m, "size_err") for m in ms]) for r in runs) + " |")
print("\nPer camera, views >= 50 deg: share of the camera's markers, size % (first run)")
for cam in sorted({m[0] for m in markers}):
    ms = [m for m in markers if m[0] == cam]
    steep = [m for m in ms if f(runs[0], m, "angle") >= 50]
    print("  cam%s: %.2f, %+.3f %%; under 50 deg %+.3f %%" % (
        cam, len(steep) / len(ms), mean([f(runs[0], m, "size_err") for m in steep]),
        mean([f(runs[0], m, "size_err") for m in ms if m not in steep])))
widest = {}
for k in common:
    widest[k[:3]] = max(widest.get(k[:3], 0.0), float(runs[0][k]["module_px"]))
print("\nViews >= 55 deg, mean inward side offset px (+ = inwards):")
for name, test in [("wide (short) sides", lambda k: float(runs[0][k]["module_px"]) >= 0.85 * widest[k[:3]]),
                   ("narrow (long) sides", lambda k: float(runs[0][k]["module_px"]) < 0.6 * widest[k[:3]])]:
    ks = [k for k in common if float(runs[0][k]["angle"]) >= 55 and test(k)]
    print("  %s (%d): " % (name, len(ks)) +
          "  ".join("%s %+.4f" % (a, st.mean(float(r[k]["offset"]) for k in ks)) for a, r in zip(args, runs)))
