#!/usr/bin/env bash
# Scale-out over a (virtual) network (issue 13): one fusion namespace and 4 detection namespaces
# joined by veth pairs on one bridge (10.77.0.0/24, multicast ttl=1, no routing: nothing leaves
# the machine). The detection nodes replay the sim paper-r0.9 rig's recorded detections
# (tests/lcm/replay_detections.py; triggers on an absolute realtime grid, all namespaces share
# the host clock): A cam0+cam1, B cam2, C cam3 (its clock --offset-ms off), D cam4. The fusion
# node (role fuse, no cameras) drops --loss % of what it receives (MCTRACKD_TEST_RECEIVE_LOSS_PCT).
# Node B is stopped after a third of the run and restarted 1.5 s later. Prints the poses against
# the ground truth, the fusion node's CPU and latencies (last detection reception -> publish) and
# its per-node counts and journal lines.
# Usage: scaleout_netns.sh [--build DIR] [--duration S] [--offset-ms O] [--loss P] [--fps F]
set -euo pipefail
SRC=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${MCT_BUILD_DIR:-$SRC/build/ci}
DURATION=12
OFFSET=3
LOSS=2
FPS=30
while [ $# -gt 0 ]; do
  case $1 in
    --build) BUILD=$2; shift 2 ;;
    --duration) DURATION=$2; shift 2 ;;
    --offset-ms) OFFSET=$2; shift 2 ;;
    --loss) LOSS=$2; shift 2 ;;
    --fps) FPS=$2; shift 2 ;;
    *) echo "usage: $0 [--build DIR] [--duration S] [--offset-ms O] [--loss P] [--fps F]" >&2; exit 2 ;;
  esac
done
D=$BUILD/daemon/mctrackd
GEN=$BUILD/lcmtypes/python
PY=$BUILD/lcmtypes/pyvenv/bin/python
[ -x "$PY" ] || { echo "no PyPI lcm venv at $PY: run tests/cli/lcm_python.sh once" >&2; exit 2; }
WORK=$(mktemp -d /tmp/mct-scaleout-netns.XXXXXX)
K=60
"$BUILD/tools/mctrack" simulate --preset paper-r0.9 --seed 1 --frames $K --no-images \
  --corners exact --out "$WORK/s" >/dev/null 2>&1
URL="udpm://239.255.76.67:7667?ttl=1"
cat > "$WORK/fuse.yaml" <<EOF2
calibration: $WORK/s/gt/calibration.yaml
role: fuse
node: {id: fusion}
cameras: []
fuse: {cameras: [cam0, cam1, cam2, cam3, cam4], fps: $FPS, node_timeout_ms: 300}
lcm: {url: "$URL"}
EOF2
export D GEN PY WORK SRC DURATION OFFSET LOSS FPS URL
timeout $((DURATION + 120)) unshare -n bash -c '
  set -euo pipefail
  source "$SRC/tests/cli/scaleout.bash"
  netns_bridge 4 $((DURATION + 100))
  start_pose_recorder "$WORK/poses.csv" "$WORK/ready" $((DURATION + 30)) --url "$URL"
  MCTRACKD_TEST_RECEIVE_LOSS_PCT=$LOSS start_fusion "$WORK/fuse.yaml" "$WORK/log" \
    --run-for $((DURATION + 3))
  node() {  # node NS_INDEX ID CAMERAS DURATION [extra args]
    local k=${kids[$(($1 - 1))]} id=$2 cams=$3 dur=$4; shift 4
    nsenter -t $k -n "$PY" "$SRC/tests/lcm/replay_detections.py" --types "$GEN" --url "$URL" \
      --detections "$WORK/s/detections.jsonl" --calibration-id "$cal" --fps "$FPS" \
      --node-id $id --cameras $cams --duration $dur "$@" >>"$WORK/nodes.log" 2>&1
  }
  node 1 A cam0,cam1 $DURATION &
  node 3 C cam3 $DURATION --clock-offset-ms $OFFSET &
  node 4 D cam4 $DURATION &
  third=$((DURATION / 3))
  node 2 B cam2 $third
  sleep 1.5
  date +%s.%N > "$WORK/restart_t"
  node 2 B cam2 $((DURATION - third - 2)) &
  python3 "$SRC/tests/lcm/latency_stats.py" cpu --pid $fuse --log "$WORK/log" --json "$WORK/cpu.json" \
    --pattern "ready:" --settle 0 --window $((DURATION - 3)) >/dev/null 2>&1 || true
  wait $fuse
  sleep 0.3; kill -INT $rec; wait $rec || true
  kill "${kids[@]}" 2>/dev/null || true
' || echo "(the namespace script failed)"
grep -hE "node [A-D]:|stopped after|RECEIVE_LOSS" "$WORK/log" | sed 's/^[0-9-]* //' | cut -c1-170
cat "$WORK/nodes.log"
python3 - "$WORK/log" "$(cat "$WORK/restart_t" 2>/dev/null || echo 0)" <<'PY'
import datetime, sys
t0 = float(sys.argv[2])
for line in open(sys.argv[1]):
    if "node B: back" in line:
        t = datetime.datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S.%f").timestamp()
        print("node B back %.2f s after its restart" % (t - t0))
PY
"$PY" "$SRC/tests/lcm/compare_trajectory.py" "$WORK/poses.csv" "$WORK/s/gt/trajectory.csv" \
  --period-frames $K || true
python3 - "$WORK" <<'PY'
import csv, json, math, os, sys
w = sys.argv[1]
def pct(v, q):
    v = sorted(v)
    return v[max(0, math.ceil(q * len(v)) - 1)] if v else float("nan")
try:
    cpu = json.load(open(os.path.join(w, "cpu.json")))
except OSError:
    cpu = None
rows = list(csv.DictReader(open(os.path.join(w, "poses.csv"))))
if cpu:
    rows = [r for r in rows if cpu["t0_ns"] <= int(r["publish_mono_ns"]) <= cpu["t1_ns"]]
    print("fusion node CPU %.2f %% of 2 cores over %.1f s (load %s)" % (
        cpu["cpu_pct_of_2_cores"], cpu["window_s"], cpu["loadavg_start"][0]))
dd = [(int(r["publish_mono_ns"]) - int(r["detection_done_mono_ns"])) * 1e-6 for r in rows]
ex = [(int(r["publish_mono_ns"]) - int(r["exposure_mono_ns"])) * 1e-6 for r in rows]
print("last detection reception -> publish p50 %.2f p99 %.2f ms; trigger -> publish p50 %.2f "
      "p99 %.2f ms (%d poses)" % (pct(dd, .5), pct(dd, .99), pct(ex, .5), pct(ex, .99), len(rows)))
print("work dir:", w)
PY
