#!/bin/bash
# Recall, false positives and speed of our detector vs PyPI OpenCV 5.x's ArucoDetector (defaults
# and set up for small markers), by marker-size bin, on simulated rigs and on ../shared/data.
# Also by view angle and dictionary family. Our detector at its defaults and with --rescue-rejected.
# Usage: bench/recall_vs_opencv5.sh [MCTRACK] [WORKDIR]. Installs the pinned OpenCV in a venv
# under WORKDIR (a benchmark tool, never a product dependency). Prints one JSON line per set and
# a table; the figures are in docs/benchmarks.md ("Detector recall vs OpenCV 5.x").
set -euo pipefail
SRC=$(cd "$(dirname "$0")/.." && pwd)
MCTRACK=${1:-$SRC/build/ci/tools/mctrack}
WORK=${2:-/tmp/mct_recall_bench}
FRAMES=${FRAMES:-30}       # frame sets per simulated set (x 5 cameras)
PRESETS=${PRESETS:-"paper-r0.9 paper-r1.3"}
SCALES=${SCALES:-"1.0 0.5"} # marker size factor (1.0: the preset's 4 cm, 0.5: 2 cm)
# Dictionary families, e.g. "DICT_4X4_50 DICT_6X6_250 DICT_APRILTAG_36h11 DICT_APRILTAG_16h5";
# the scene's markers are drawn in that family (ids 0-7).
DICTS=${DICTS:-DICT_4X4_50}
# Gaussian blur widths px (the scene's render.blur_sigma_px), e.g. "1.1 1.3 1.5"; empty: the
# preset's 0.8. Each width is its own set, named ...-b<sigma>.
BLURS=${BLURS:-}
RESCUE=${RESCUE:-1}        # also score `mctrack detect --rescue-rejected`
REAL=${REAL:-1}            # also the real caliscope-4cam set
VENV=${VENV:-$WORK/venv}
OPENCV_PIN="opencv-contrib-python-headless==5.0.0.93"
mkdir -p "$WORK"
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import cv2" 2>/dev/null; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q "$OPENCV_PIN" numpy
fi
PY="$VENV/bin/python $SRC/bench/recall_vs_opencv5.py"
: > "$WORK/results.jsonl"

# Detects with our detector single-threaded: detect_ours NAME IMAGES OUT [ARGS]; appends
# NAME=<CPU seconds> to $cpu. "ours" is the tracking service's detector (`--no-rescue
# --no-model-fit`), "ours_rescue" with the rescue (`--no-model-fit`; the offline default since
# session 20 also fits the marker model, which moves corners only, at ~24 ms per marker).
OURS=(--no-rescue --no-model-fit)
RESCUED=(--no-model-fit)
cpu=""
detect_ours() {
  local name=$1 images=$2 out=$3
  shift 3
  /usr/bin/time -f "%U %S" -o "$WORK/time.txt" "$MCTRACK" detect "$images" "$@" --threads 1 \
    --out "$out" --overwrite 2> /dev/null
  cpu="$cpu${cpu:+,}$name=$(awk '{print $1 + $2}' "$WORK/time.txt")"
}

# Simulated: the paper's prism at 0.9 and 1.3 m, markers 4 cm (preset) and 2 cm (scaled prism).
for dict in $DICTS; do
for preset in $PRESETS; do
  "$MCTRACK" simulate --preset $preset --frames 1 --no-images --out "$WORK/$preset-base" --overwrite > /dev/null
  for scale in $SCALES; do
  for blur in ${BLURS:-preset}; do
    name=$preset-s$scale
    [ "$dict" = DICT_4X4_50 ] || name=$name-${dict#DICT_}
    [ "$blur" = preset ] || name=$name-b$blur
    python3 - "$WORK/$preset-base/scene.yaml" "$WORK/$name.yaml" $scale $dict $blur <<'PY'
import sys, yaml
s = yaml.safe_load(open(sys.argv[1]))
k = float(sys.argv[3])
s["dictionary"] = sys.argv[4]
if sys.argv[5] != "preset":
    s.setdefault("render", {})["blur_sigma_px"] = float(sys.argv[5])
for o in s["objects"]:
    for m in o["markers"]:
        m["size"] *= k
        m["object_from_marker"]["t"] = [k * v for v in m["object_from_marker"]["t"]]
yaml.safe_dump(s, open(sys.argv[2], "w"))
PY
    "$MCTRACK" simulate --scene "$WORK/$name.yaml" --frames $FRAMES --out "$WORK/$name" --overwrite > /dev/null
    "$MCTRACK" simulate --scene "$WORK/$name.yaml" --frames $FRAMES --corners exact --corner-noise 0 \
      --max-view-angle 85 --no-images --out "$WORK/$name-truth" --overwrite > /dev/null
    cpu=""
    detect_ours ours "$WORK/$name/images" "$WORK/$name-ours.jsonl" --dictionary $dict --marker-size 0.04 \
      "${OURS[@]}"
    rescue=()
    if [ "$RESCUE" = 1 ]; then
      detect_ours ours_rescue "$WORK/$name/images" "$WORK/$name-rescue.jsonl" --dictionary $dict \
        --marker-size 0.04 "${RESCUED[@]}"
      rescue=(--ours-rescue "$WORK/$name-rescue.jsonl")
    fi
    $PY --name $name --images "$WORK/$name/images" --ours "$WORK/$name-ours.jsonl" "${rescue[@]}" \
      --ours-cpu "$cpu" --truth "$WORK/$name-truth/detections.jsonl" --dictionary $dict \
      >> "$WORK/results.jsonl"
  done
  done
done
done

# Real: caliscope-4cam (inverted DICT_4X4_1000 board, ids 0-9), every 3rd frame of 4 webcams.
DATA=$SRC/../shared/data
if [ "$REAL" = 1 ] && [ -d "$DATA/caliscope-4cam" ]; then
  [ -d "$WORK/cs" ] || "$MCTRACK" import caliscope "$DATA/caliscope-4cam" --out "$WORK/cs" > /dev/null 2>&1
  cs=(--dictionary DICT_4X4_1000 --marker-size 0.0405 --inverted)
  cpu=""
  detect_ours ours "$WORK/cs" "$WORK/cs-ours.jsonl" "${cs[@]}" "${OURS[@]}"
  rescue=()
  if [ "$RESCUE" = 1 ]; then
    detect_ours ours_rescue "$WORK/cs" "$WORK/cs-rescue.jsonl" "${cs[@]}" "${RESCUED[@]}"
    rescue=(--ours-rescue "$WORK/cs-rescue.jsonl")
  fi
  $PY --name caliscope-4cam --images "$WORK/cs" --ours "$WORK/cs-ours.jsonl" "${rescue[@]}" \
    --ours-cpu "$cpu" --true-ids 0-9 --dictionary DICT_4X4_1000 --inverted --every 3 \
    >> "$WORK/results.jsonl"
fi
python3 - "$WORK/results.jsonl" <<'PY'
import json, sys
for line in open(sys.argv[1]):
    r = json.loads(line)
    print(f"\n{r['name']} ({r['images']} images, {r.get('dictionary')}, OpenCV {r['opencv']}); "
          f"size bins {r['bins']}, angle bins {r.get('angle_bins')}")
    for n, s in r["stats"].items():
        ms = f"{s['ms_per_image']:.2f} ms" if s["ms_per_image"] else ""
        vis = f" visible {s['visible']} {s.get('visible_angle')}" if n == "ours" and sum(s["visible"]) else ""
        ang = f" {s['tp_angle']}" if sum(s.get("visible_angle", [])) else ""
        print(f"  {n:16s} tp {s['tp_total']:5d} {s['tp']}{ang}  fp {s['fp_total']:4d} {s['fp']} {ms}{vis}")
    print(f"  (PNG decoding {r.get('png_decode_ms_per_image', 0):.2f} ms per image, in ours' ms)")
PY
