# mctrack record's throughput on the sim backend: for each preset x fps, record D seconds and
# print the frame sets written, dropped (writer queue full), incomplete, camera-pool drops, the
# PNG rate and the load. Usage: bench/record_rate.sh MCTRACK [SECONDS] [PRESET:FPS ...]
# (default 10 s; rig3:10 rig3:20 rig3:30 box:10). Results: docs/benchmarks.md, "mctrack record".
set -euo pipefail
MCTRACK=$1
SECONDS_EACH=${2:-10}
shift $(($# >= 2 ? 2 : 1))
RUNS=("$@")
[ ${#RUNS[@]} -gt 0 ] || RUNS=(rig3:10 rig3:20 rig3:30 box:10)
WORK=$(mktemp -d /tmp/mctrack-record-bench.XXXXXX)
trap 'rm -rf "$WORK"' EXIT
for run in "${RUNS[@]}"; do
  preset=${run%%:*} fps=${run##*:}
  "$MCTRACK" simulate --preset "$preset" --frames 3 --no-images --corners exact --out "$WORK/$preset" >/dev/null 2>&1 || true
  cams=$(grep -oE '^  - id: cam[0-9]+|id: cam[0-9]+' "$WORK/$preset/gt/calibration.yaml" | grep -oE 'cam[0-9]+' | sort -u)
  {
    echo "calibration: $WORK/$preset/gt/calibration.yaml"
    echo "cameras:"
    for c in $cams; do
      echo "  - {id: $c, backend: sim, params: {preset: $preset, fps: $fps, preload_frames: 32, seed: 1}}"
    done
  } > "$WORK/c.yaml"
  rm -rf "$WORK/out"
  load=$(cut -d' ' -f1 /proc/loadavg)
  out=$("$MCTRACK" record --config "$WORK/c.yaml" --out "$WORK/out" --duration "$SECONDS_EACH" 2>/dev/null)
  echo "$preset ($(echo $cams | wc -w) cameras) at $fps Hz, load $load -> $(cut -d' ' -f1 /proc/loadavg): $(printf '%s\n' "$out" | grep -E '^(recorded|writer|[0-9]+ of the sets)' | tr '\n' ' ')"
done
