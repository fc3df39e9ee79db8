#!/usr/bin/env bash
# Aravis benchmark (issue 10): N of our fake GigE cameras (tests/aravis/mct_fake_gige, each in
# its own network namespace behind a veth pair, serving the simulated paper-r0.9 rig's rendered
# 640x480 images of a static scene, or at --size the same rig scaled, see fakes.bash) ->
# mctrackd with the aravis backend, software trigger at FPS -> LCM poses (tests/lcm/pose_recorder.py). Reports per run: poses per second, frames delivered
# and lost per camera (stop summary), the daemon's CPU over a steady window (utime+stime from
# /proc after 'ready:') and arrival -> publish latency percentiles (tests/lcm/latency_stats.py).
# The fakes run on the same machine and take CPU of their own (not counted in the daemon's);
# bench/aravis_phases.py then splits the window's frame sets: the fakes' own trigger -> fill
# times and their spread across the fakes (mct_fake_gige --fill-log), and mctrackd's phases.
# A benchmark: exits non-zero only on setup errors.
# --mtu M: both ends of each veth at MTU M and the cameras' packet_size M (GVSP packets of M
# bytes with their IP and UDP headers; 9000 = jumbo frames, docs/cameras.md). --rt P: the
# detection threads at SCHED_FIFO priority P (cameras[].rt_priority); --tracker-rt P: the tracker
# thread too (tracker.rt_priority). --fake-rt P: the fake cameras at SCHED_FIFO P (a test of
# where the arrival spread comes from, not a deployment setting).
# Usage: aravis.sh --build DIR [--cameras N] [--fps F] [--size WxH] [--duration S] [--settle S]
#        [--mtu M] [--rt P] [--tracker-rt P] [--fake-rt P] [--keep]
set -euo pipefail
SRC=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${MCT_BUILD_DIR:-}
N=4
FPS=60
DURATION=10
SETTLE=2
SIZE=640x480
while [ $# -gt 0 ]; do
  case $1 in
    --build) BUILD=${2:?}; shift 2 ;;
    --cameras) N=${2:?}; shift 2 ;;
    --fps) FPS=${2:?}; shift 2 ;;
    --duration) DURATION=${2:?}; shift 2 ;;
    --settle) SETTLE=${2:?}; shift 2 ;;
    --size) SIZE=${2:?}; shift 2 ;;
    --mtu) export FAKE_MTU=${2:?} ARAVIS_PARAMS="packet_size: ${2:?}"; shift 2 ;;
    --rt) export CAMERA_KEYS="rt_priority: ${2:?}"; shift 2 ;;
    --tracker-rt) TRACKER_RT=${2:?}; shift 2 ;;
    --fake-rt) export FAKE_RT=${2:?}; shift 2 ;;
    --keep) export KEEP_WORK=1; shift ;;
    *) sed -n "2,18p" "$0" >&2; exit 2 ;;
  esac
done
[ -n "$BUILD" ] || { echo "aravis.sh: give --build DIR" >&2; exit 2; }
export MCT_BUILD_DIR=$BUILD FILL_LOG=1
MCTRACK=${MCTRACK:-$BUILD/tools/mctrack}
set -- "$MCTRACK" "$SRC"
source "$SRC/tests/cli/lib.bash"
D=$BUILD/daemon/mctrackd
FAKE=$BUILD/tests/aravis/mct_fake_gige
GEN=$BUILD/lcmtypes/python
STATS=$SRC/tests/lcm/latency_stats.py
[ -x "$D" ] && [ -x "$FAKE" ] && [ -x "$MCTRACK" ] || fail "mctrackd, mct_fake_gige or mctrack not built"
lcm_venv
source "$SRC/tests/aravis/fakes.bash"
aravis_rig "$N" "$FPS" "$SIZE"
[ -z "${TRACKER_RT:-}" ] || echo "tracker: {rt_priority: $TRACKER_RT}" >>"$WORK/mctrackd.yaml"
dir=$WORK
export PY D GEN WORK SRC FAKE N STATS dir SETTLE DURATION
timeout $((SETTLE + DURATION + 120)) unshare -n bash -c '
  set -euo pipefail
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
  source "$SRC/tests/aravis/fakes.bash"
  for k in $(seq 0 $((N - 1))); do start_fake $k; done
  "$PY" "$(dirname "$STATS")/pose_recorder.py" --types "$GEN" --csv "$dir/poses.csv" \
    --timeout 600 --ready "$dir/ready.p" >/dev/null &
  rec=$!
  for _ in $(seq 100); do [ -f "$dir/ready.p" ] && break; sleep 0.1; done
  "$D" --config "$dir/mctrackd.yaml" --run-for $((SETTLE + DURATION + 3)) 2>"$dir/log" &
  dpid=$!
  python3 "$STATS" cpu --pid $dpid --log "$dir/log" --json "$dir/cpu.json" \
    --settle "$SETTLE" --window "$DURATION" || true
  wait $dpid
  sleep 0.3; kill -INT $rec; wait $rec || true
  for k in "${!FAKE_PID[@]}"; do kill ${FAKE_PID[$k]} 2>/dev/null || true; done
  wait
' || fail "run failed: $(tail -3 "$WORK/log" 2>/dev/null)"
python3 "$STATS" stats --csv "$WORK/poses.csv" --fps "$FPS" --cpu "$WORK/cpu.json" \
  --log "$WORK/log" --json "$WORK/stats.json" || fail "no usable poses"
echo "# aravis benchmark $(date -u +%FT%TZ): $N fake GigE cameras $SIZE at $FPS Hz, software trigger, MTU ${FAKE_MTU:-1500}${CAMERA_KEYS:+, $CAMERA_KEYS}${TRACKER_RT:+, tracker.rt_priority: $TRACKER_RT}${FAKE_RT:+, fakes SCHED_FIFO $FAKE_RT}"
echo "machine: $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) CPUs; load: $(uptime | sed 's/.*load/load/')"
grep -E "stopped after|cam[0-9]+: [0-9]+ frames|latency over" "$WORK/log" | sed 's/; [0-9]* of [0-9]* detections.*//' | cut -c25-
python3 - "$WORK/stats.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
print(json.dumps({k: v for k, v in j.items() if not isinstance(v, (list, dict))}, indent=1))
for k, v in j.items():
    if isinstance(v, dict) and k != "stop":
        print(k, json.dumps(v))
PY
fills=()
for k in $(seq 0 $((N - 1))); do [ -s "$WORK/fill$k.txt" ] && fills+=("$WORK/fill$k.txt"); done
python3 "$SRC/bench/aravis_phases.py" --fps "$FPS" --cameras "$N" --poses "$WORK/poses.csv" --cpu "$WORK/cpu.json" \
  "${fills[@]}" || true
