#!/bin/bash
# Recall, false positives and speed of our detector vs PyPI OpenCV 5.x's ArucoDetector (defaults
# and set up for small markers), by marker-size bin, on simulated rigs and on ../shared/data.
# Usage: bench/recall_vs_opencv5.sh [MCTRACK] [WORKDIR]. Installs the pinned OpenCV in a venv
# under WORKDIR (a benchmark tool, never a product dependency). Prints one JSON line per set and
# a table; the figures are in docs/benchmarks.md ("Detector recall vs OpenCV 5.x").
set -euo pipefail
SRC=$(cd "$(dirname "$0")/.." && pwd)
MCTRACK=${1:-$SRC/build/ci/tools/mctrack}
WORK=${2:-/tmp/mct_recall_bench}
FRAMES=${FRAMES:-30}       # frame sets per simulated set (x 5 cameras)
VENV=${VENV:-$WORK/venv}
OPENCV_PIN="opencv-contrib-python-headless==5.0.0.93"
mkdir -p "$WORK"
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import cv2" 2>/dev/null; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q "$OPENCV_PIN" numpy
fi
PY="$VENV/bin/python $SRC/bench/recall_vs_opencv5.py"
: > "$WORK/results.jsonl"

# Simulated: the paper's prism at 0.9 and 1.3 m, markers 4 cm (preset) and 2 cm (scaled prism).
for preset in paper-r0.9 paper-r1.3; do
  "$MCTRACK" simulate --preset $preset --frames 1 --no-images --out "$WORK/$preset-base" --overwrite > /dev/null
  for scale in 1.0 0.5; do
    name=$preset-s$scale
    python3 - "$WORK/$preset-base/scene.yaml" "$WORK/$name.yaml" $scale <<'PY'
import sys, yaml
s = yaml.safe_load(open(sys.argv[1]))
k = float(sys.argv[3])
for o in s["objects"]:
    for m in o["markers"]:
        m["size"] *= k
        m["object_from_marker"]["t"] = [k * v for v in m["object_from_marker"]["t"]]
yaml.safe_dump(s, open(sys.argv[2], "w"))
PY
    "$MCTRACK" simulate --scene "$WORK/$name.yaml" --frames $FRAMES --out "$WORK/$name" --overwrite > /dev/null
    "$MCTRACK" simulate --scene "$WORK/$name.yaml" --frames $FRAMES --corners exact --corner-noise 0 \
      --max-view-angle 85 --no-images --out "$WORK/$name-truth" --overwrite > /dev/null
    "$MCTRACK" detect "$WORK/$name/images" --dictionary DICT_4X4_50 --marker-size 0.04 \
      --threads 1 --out "$WORK/$name-ours.jsonl" --overwrite 2> /dev/null
    $PY --name $name --images "$WORK/$name/images" --ours "$WORK/$name-ours.jsonl" \
      --truth "$WORK/$name-truth/detections.jsonl" --dictionary DICT_4X4_50 >> "$WORK/results.jsonl"
  done
done

# Real: caliscope-4cam (inverted DICT_4X4_1000 board, ids 0-9), every 3rd frame of 4 webcams.
DATA=$SRC/../shared/data
if [ -d "$DATA/caliscope-4cam" ]; then
  [ -d "$WORK/cs" ] || "$MCTRACK" import caliscope "$DATA/caliscope-4cam" --out "$WORK/cs" > /dev/null 2>&1
  "$MCTRACK" detect "$WORK/cs" --dictionary DICT_4X4_1000 --marker-size 0.0405 --inverted \
    --threads 1 --out "$WORK/cs-ours.jsonl" --overwrite 2> /dev/null
  $PY --name caliscope-4cam --images "$WORK/cs" --ours "$WORK/cs-ours.jsonl" --true-ids 0-9 \
    --dictionary DICT_4X4_1000 --inverted --every 3 >> "$WORK/results.jsonl"
fi
python3 - "$WORK/results.jsonl" <<'PY'
import json, sys
for line in open(sys.argv[1]):
    r = json.loads(line)
    print(f"\n{r['name']} ({r['images']} images, OpenCV {r['opencv']}); bins {r['bins']}")
    for n, s in r["stats"].items():
        ms = f"{s['ms_per_image']:.2f} ms" if s["ms_per_image"] else ""
        vis = f" visible {s['visible']}" if n == "ours" and sum(s["visible"]) else ""
        print(f"  {n:16s} tp {s['tp_total']:5d} {s['tp']}  fp {s['fp_total']:4d} {s['fp']} {ms}{vis}")
PY
