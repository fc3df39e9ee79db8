#!/bin/bash
# Issue 9, item 4 from rendered images: the paper prism scaled by 0.5 (2 cm markers) at 0.9 m,
# rendered under several imaging chains, detected by our own detector (default and
# --rescue-rejected), recalibrated and compared with the truth. Prints one line per run with the
# item's figures (tools: bench/small_markers_eval.py). Figures in docs/benchmarks.md ("Small
# markers from rendered images (issue 9, item 4)").
# Usage: bench/small_markers_rendered.sh [MCTRACK] [WORKDIR]; FRAMES (300), CHAINS, SEED.
set -euo pipefail
SRC=$(cd "$(dirname "$0")/.." && pwd)
MCTRACK=${1:-$SRC/build/ci/tools/mctrack}
WORK=${2:-/tmp/mct_small_bench}
FRAMES=${FRAMES:-300}
SEED=${SEED:-1}
THREADS=${THREADS:-2}
# name:blur_sigma_px:noise_sigma:gamma (the simulator's default chain is blur 0.8, noise 2, gamma 1)
CHAINS=${CHAINS:-"default:0.8:2:1 blur0.5:0.5:2:1 blur1.1:1.1:2:1 noise6:0.8:6:1"}
mkdir -p "$WORK"
"$MCTRACK" simulate --preset paper-r0.9 --frames 1 --no-images --out "$WORK/base" --overwrite > /dev/null
for chain in $CHAINS; do
  IFS=: read -r name blur noise gamma <<< "$chain"
  d=$WORK/$name
  mkdir -p "$d"
  python3 "$SRC/bench/small_markers_eval.py" scene "$WORK/base/scene.yaml" "$d/scene.yaml" \
    --scale 0.5 --blur "$blur" --noise "$noise" --gamma "$gamma"
  "$MCTRACK" simulate --scene "$d/scene.yaml" --frames "$FRAMES" --seed "$SEED" \
    --threads "$THREADS" --out "$d/sim" --overwrite > /dev/null
  for mode in default rescue; do
    flags=""
    [ $mode = rescue ] && flags=--rescue-rejected
    "$MCTRACK" detect "$d/sim/images" --dictionary DICT_4X4_50 --marker-size 0.02 $flags \
      --threads "$THREADS" --out "$d/$mode.jsonl" --overwrite 2> /dev/null
    rc=0
    "$MCTRACK" recalibrate "$d/$mode.jsonl" --out "$d/$mode" --overwrite > "$d/$mode.txt" \
      2> "$d/$mode.err" || rc=$?
    acc=$d/$mode-acc.json
    "$MCTRACK" report "$d/$mode" --truth "$d/sim/gt" --json > "$acc" 2> /dev/null || echo null > "$acc"
    python3 "$SRC/bench/small_markers_eval.py" eval --name "$name/$mode" --exit "$rc" \
      --detections "$d/$mode.jsonl" --summary "$d/$mode/summary.json" --accuracy "$acc"
  done
done
