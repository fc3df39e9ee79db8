#!/bin/bash
# Issue 9, item 4 from rendered images: the paper prism scaled by 0.5 (2 cm markers) at 0.9 m,
# rendered under several imaging chains, detected by our own detector, recalibrated and compared
# with the truth. Prints one line per run with the
# item's figures (tools: bench/small_markers_eval.py). Figures in docs/benchmarks.md ("Small
# markers from rendered images (issue 9, item 4)").
# Usage: bench/small_markers_rendered.sh [MCTRACK] [WORKDIR]; FRAMES (300), CHAINS, SEED,
# THREADS (2), MODES ("tracking default"; tracking: the tracking service's detector, `--no-rescue
# --no-model-fit`, the "default" of the tables before session 20; rescue: `--no-model-fit`, the
# rescue with edge-line corners; default: `mctrack detect`'s defaults since session 20, the rescue
# and the model fit), DETECT_FLAGS (more `mctrack detect` flags for every mode). NO_RENDER=1 keeps WORKDIR's
# renders and detections (re-runs the mapper only).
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
  [ -n "${NO_RENDER:-}" ] || "$MCTRACK" simulate --scene "$d/scene.yaml" --frames "$FRAMES" \
    --seed "$SEED" --threads "$THREADS" --out "$d/sim" --overwrite > /dev/null
  for mode in ${MODES:-tracking default}; do
    flags="${DETECT_FLAGS:-}"
    [ $mode = tracking ] && flags="$flags --no-rescue --no-model-fit"
    [ $mode = rescue ] && flags="$flags --no-model-fit"
    [ -n "${NO_RENDER:-}" ] || "$MCTRACK" detect "$d/sim/images" --dictionary DICT_4X4_50 \
      --marker-size 0.02 $flags --threads "$THREADS" --out "$d/$mode.jsonl" --overwrite 2> /dev/null
    # The mapper's defaults, and frame sets dropped unless their rotation is known to ~1 deg
    # at 2 sigma (--max-frame-rotation-std 0.5).
    for std in 5 0.5; do
      r=$d/$mode-std$std
      rc=0
      "$MCTRACK" recalibrate "$d/$mode.jsonl" --out "$r" --overwrite --max-frame-rotation-std $std \
        > "$r.txt" 2> "$r.err" || rc=$?
      "$MCTRACK" report "$r" --truth "$d/sim/gt" --json > "$r-acc.json" 2> /dev/null ||
        echo null > "$r-acc.json"
      python3 "$SRC/bench/small_markers_eval.py" eval --name "$name/$mode/std$std" --exit "$rc" \
        --detections "$d/$mode.jsonl" --summary "$r/summary.json" --accuracy "$r-acc.json"
    done
  done
done
