#!/usr/bin/env bash
# Two detection "nodes" replaying recorded detections (tests/lcm/replay_detections.py: triggers
# on an absolute CLOCK_REALTIME grid, so the nodes agree on trigger times as PTP-synchronised
# hosts do) and one fusion node (role fuse, no cameras) in a network namespace over udpm on lo:
# node A sends cam0 and cam1 of the sim rig3, node B cam2 with its clock off by each of
# --offsets ms (not told to the fusion node). Expected (docs/scale-out.md): within the
# tolerance (frame_sets.tolerance_fraction 0.25 x period: 8.3 ms at 30 Hz) the sets assemble
# complete; beyond it B's frames make sets of their own or are counted late, never joined to
# another trigger's set, so the poses stay right. Prints per offset: complete / incomplete sets,
# B's late count and the poses against the ground truth.
# Usage: scaleout_replay.sh [--build DIR] [--offsets "0 3 20"] [--duration S] [--jitter-ms J]
set -euo pipefail
SRC=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${MCT_BUILD_DIR:-$SRC/build/ci}
OFFSETS="0 3 20"
DURATION=6
JITTER=0
while [ $# -gt 0 ]; do
  case $1 in
    --build) BUILD=$2; shift 2 ;;
    --offsets) OFFSETS=$2; shift 2 ;;
    --duration) DURATION=$2; shift 2 ;;
    --jitter-ms) JITTER=$2; shift 2 ;;
    *) echo "usage: $0 [--build DIR] [--offsets \"0 3 20\"] [--duration S] [--jitter-ms J]" >&2; exit 2 ;;
  esac
done
D=$BUILD/daemon/mctrackd
GEN=$BUILD/lcmtypes/python
PY=$BUILD/lcmtypes/pyvenv/bin/python
[ -x "$PY" ] || { echo "no PyPI lcm venv at $PY: run tests/cli/lcm_python.sh once" >&2; exit 2; }
WORK=$(mktemp -d /tmp/mct-scaleout-replay.XXXXXX)
K=30
"$BUILD/tools/mctrack" simulate --preset rig3 --seed 1 --frames $K --no-images --corners exact \
  --out "$WORK/s" >/dev/null 2>&1
cat > "$WORK/fuse.yaml" <<EOF2
calibration: $WORK/s/gt/calibration.yaml
role: fuse
node: {id: fusion}
cameras: []
fuse: {cameras: [cam0, cam1, cam2], fps: 30}
EOF2
export D GEN PY WORK SRC DURATION JITTER
for off in $OFFSETS; do
  dir=$WORK/off$off
  mkdir -p "$dir"
  OFF=$off DIR=$dir unshare -n bash -c '
    set -euo pipefail
    source "$SRC/tests/cli/scaleout.bash"
    netns_lo
    start_pose_recorder "$DIR/poses.csv" "$DIR/ready" $((DURATION + 20))
    start_fusion "$WORK/fuse.yaml" "$DIR/log" --run-for $((DURATION + 3))
    common=(--types "$GEN" --detections "$WORK/s/detections.jsonl" --calibration-id "$cal" \
            --duration "$DURATION")
    "$PY" "$SRC/tests/lcm/replay_detections.py" "${common[@]}" --cameras cam0,cam1 --node-id A &
    "$PY" "$SRC/tests/lcm/replay_detections.py" "${common[@]}" --cameras cam2 --node-id B \
      --clock-offset-ms "$OFF" --jitter-ms "$JITTER" &
    wait $fuse
    sleep 0.3; kill -INT $rec; wait || true
  ' >"$dir/out" 2>&1 || true
  echo "== node B clock offset $off ms (jitter +-$JITTER ms)"
  grep -hE "node [AB]: [0-9]+ detections|stopped after" "$dir/log" | sed 's/.*info: /  /' | cut -c1-150
  "$PY" "$SRC/tests/lcm/compare_trajectory.py" "$dir/poses.csv" "$WORK/s/gt/trajectory.csv" \
    --period-frames $K 2>&1 | sed 's/^/  /' || true
done
echo "work dir: $WORK"
