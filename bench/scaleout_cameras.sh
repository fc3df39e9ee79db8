#!/usr/bin/env bash
# Scale-out figures for 8, 16, 32 and 64 cameras at 60 Hz (issue 13, docs/benchmarks.md) over a
# virtual network: one fusion namespace and 4 detection namespaces on veth pairs to one bridge
# (10.77.0.0/24, multicast ttl=1, no routing: nothing leaves the machine). The scene: N cameras
# on rings around the paper-r0.9 object (bench/ring_scene.py). Namespace 1 runs real detection
# (mctrackd role detect, sim cameras cam0-cam7 rendering the scene, triggers on the realtime grid
# `realtime_grid`, ROI tracking from the fusion node's predictions); namespaces 2-4 replay the
# recorded detections of the other cameras of the same scene on the same grid
# (tests/lcm/replay_detections.py), split evenly. Per N: fusion node CPU, last detection arrival
# -> publish and exposure -> publish p50/p99 (independent subscriber; all namespaces share one
# clock), frame sets incomplete, bytes per camera on the wire (the bridge ports' rx counters:
# Ethernet + IP + UDP + LCM), the per-node counts.
# --replay-only: namespace 1 replays cam0-cam7 too (the fusion side and the network alone, without
# real detection's CPU on the shared cores).
# URLs: the detections on lcm.node_detections_url (port 7668), the predictions on
# lcm.predictions_url (port 7669), poses and status on lcm.url (7667), so no process receives
# datagrams it does not use; --one-url puts everything on lcm.url (as before). --recv-buf BYTES
# adds recv_buf_size=BYTES to the receiving URLs (default: mctrackd adds 2 MB, docs/scale-out.md).
# At the end: every LCM socket's buffer and kernel drops per namespace (ss -uanpm), the interfaces'
# dropped counters and the softnet backlog drops (where a datagram can be lost on the way).
# Usage: scaleout_cameras.sh [--build DIR] [--cameras "8 16 32 64"] [--duration S] [--fps F]
#        [--replay-only] [--deadline-ms MS]   (frame_sets.deadline_ms of the fusion node, default 50)
#        [--one-url] [--recv-buf BYTES] [--per-node] [--rt P] [--set-phases]
#        [--velocity-restart F]   (the fusion node's tracker.velocity_restart_factor; 0: off)
# --set-phases: which stage made each frame set late (bench/set_phases.py: every camera's
# node_detections_t joined with the poses; with MCTRACKD_TEST_TRACE the nodes' own sent /
# received stamps too, daemon/trace.h).
# --per-node: lcm.predictions_per_node (each detection node's predictions on a port of its own).
# --rt P: the nodes' threads on a frame's path at SCHED_FIFO P (docs/scale-out.md "Real-time
# threads": node.rt_priority and cameras[i].rt_priority on the real node, node.rt_priority and
# tracker.rt_priority on the fusion node) and the replayers (which stand for other hosts' nodes)
# under chrt -f P; the probes (pose recorder, node_phases.py) stay SCHED_OTHER. Each node's
# SCHED_FIFO threads are printed.
# With real detection: the real node's phases from its node_detections_t stamps
# (bench/node_phases.py) and the UDP datagrams delivered in its namespace (/proc/net/snmp).
set -euo pipefail
SRC=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${MCT_BUILD_DIR:-$SRC/build/ci}
COUNTS="8 16 32 64"
DURATION=10
FPS=60
REAL=1
DEADLINE=50
SPLIT=1
RECV_BUF=
PER_NODE=false
RT=
SETS=0
VRESTART=
while [ $# -gt 0 ]; do
  case $1 in
    --build) BUILD=$2; shift 2 ;;
    --cameras) COUNTS=$2; shift 2 ;;
    --duration) DURATION=$2; shift 2 ;;
    --fps) FPS=$2; shift 2 ;;
    --replay-only) REAL=0; shift ;;
    --deadline-ms) DEADLINE=$2; shift 2 ;;
    --one-url) SPLIT=0; shift ;;
    --recv-buf) RECV_BUF=$2; shift 2 ;;
    --per-node) PER_NODE=true; shift ;;
    --rt) RT=$2; shift 2 ;;
    --set-phases) SETS=1; shift ;;
    --velocity-restart) VRESTART=$2; shift 2 ;;
    *) echo "usage: $0 [--build DIR] [--cameras \"8 16 32 64\"] [--duration S] [--fps F]" >&2; exit 2 ;;
  esac
done
D=${MCTRACKD:-$BUILD/daemon/mctrackd}  # MCTRACKD: another build of it (A/B runs)
GEN=$BUILD/lcmtypes/python
PY=$BUILD/lcmtypes/pyvenv/bin/python
MCTRACK=$BUILD/tools/mctrack
[ -x "$PY" ] || { echo "no PyPI lcm venv at $PY: run tests/cli/lcm_python.sh once" >&2; exit 2; }
WORK=$(mktemp -d /tmp/mct-scaleout-cameras.XXXXXX)
K=30  # scene frames cycled (the sim's preload and the replayed file)
"$MCTRACK" simulate --preset paper-r0.9 --frames 2 --no-images --corners exact --out "$WORK/p" \
  >/dev/null 2>&1
URL="udpm://239.255.76.67:7667?ttl=1"
NURL=$URL PURL=$URL
[ "$SPLIT" = 0 ] || { NURL="udpm://239.255.76.67:7668?ttl=1"; PURL="udpm://239.255.76.67:7669?ttl=1"; }
# Who receives on which URL: the fusion node on NURL, the detection node on PURL.
RNURL=$NURL RPURL=$PURL
[ -z "$RECV_BUF" ] || { RNURL="$NURL&recv_buf_size=$RECV_BUF"; RPURL="$PURL&recv_buf_size=$RECV_BUF"; }
PN=""
[ "$PER_NODE" = false ] || PN=", predictions_per_node: true"
LCM_FUSE="{url: \"$URL\", node_detections_url: \"$RNURL\", predictions_url: \"$PURL\"$PN}"
LCM_DETECT="{url: \"$URL\", node_detections_url: \"$NURL\", predictions_url: \"$RPURL\"$PN}"
if [ "$SPLIT" = 0 ]; then  # the keys a build without them does not know (MCTRACKD=...)
  LCM_FUSE="{url: \"$RNURL\"}"
  LCM_DETECT="{url: \"$RPURL\"}"
fi
NODE_RT="" CAM_RT="" CHRT=""
[ -z "$RT" ] || { NODE_RT=", rt_priority: $RT"; CAM_RT=", rt_priority: $RT"; CHRT="chrt -f $RT"; }
export D GEN PY WORK SRC DURATION FPS URL NURL PURL K REAL CHRT SETS
for N in $COUNTS; do
  R=$WORK/n$N
  mkdir -p "$R"
  python3 "$SRC/bench/ring_scene.py" --base "$WORK/p/scene.yaml" --cameras "$N" --out "$R/scene.yaml"
  "$MCTRACK" simulate --scene "$R/scene.yaml" --seed 1 --frames $K --no-images --corners exact \
    --out "$R/s" >/dev/null 2>&1
  all=$(seq -s, 0 $((N - 1)) | sed 's/\([0-9]*\)/cam\1/g')
  {
    echo "calibration: $R/s/gt/calibration.yaml"
    echo "role: detect"
    echo "node: {id: det-real$NODE_RT}"
    echo "lcm: $LCM_DETECT"
    echo "cameras:"
    for c in $(seq 0 7); do
      echo "  - {id: cam$c, backend: sim, params: {scene: $R/scene.yaml, fps: $FPS, preload_frames: $K, seed: 1, realtime_grid: true}$CAM_RT}"
    done
  } > "$R/detect.yaml"
  cat > "$R/fuse.yaml" <<EOF2
calibration: $R/s/gt/calibration.yaml
role: fuse
node: {id: fusion$NODE_RT}
cameras: []
fuse: {cameras: [$all], fps: $FPS, node_timeout_ms: 300}
frame_sets: {deadline_ms: $DEADLINE}
lcm: $LCM_FUSE
EOF2
  TRK=""
  [ -z "$RT" ] || TRK="rt_priority: $RT"
  [ -z "$VRESTART" ] || TRK="${TRK:+$TRK, }velocity_restart_factor: $VRESTART"
  [ -z "$TRK" ] || echo "tracker: {$TRK}" >> "$R/fuse.yaml"
  # The replayed cameras cam8.. split over namespaces 2-4.
  rest=$((N - 8))
  groups=("" "" "")
  for ((c = 8; c < N; c++)); do
    g=$(( (c - 8) * 3 / (rest > 0 ? rest : 1) ))
    groups[$g]="${groups[$g]:+${groups[$g]},}cam$c"
  done
  # The nodes' per-message stamps (daemon/trace.h), for set_phases.py.
  mkdir -p "$R/trace"
  [ "$SETS" = 0 ] || export MCTRACKD_TEST_TRACE=$R/trace
  N=$N R=$R G1=${groups[0]} G2=${groups[1]} G3=${groups[2]} \
    timeout $((DURATION + 180)) unshare -n bash -c '
    set -euo pipefail
    trap "kill \$(jobs -p) 2>/dev/null || true" EXIT  # nothing of this run outlives it
    source "$SRC/tests/cli/scaleout.bash"
    netns_bridge 4 $((DURATION + 170))
    start_pose_recorder "$R/poses.csv" "$R/ready" $((DURATION + 150)) --url "$URL"
    start_fusion "$R/fuse.yaml" "$R/log"
    pids=()
    if [ "$REAL" = 1 ]; then
      nsenter -t ${kids[0]} -n "$D" --config "$R/detect.yaml" 2>"$R/detect.log" &
      det=$!
      # The real node pre-renders its frames first: the replays start once it sends.
      for _ in $(seq 1200); do grep -q "ready:" "$R/detect.log" && break; sleep 0.1; done
      # Its predictions URL (its own with lcm.predictions_per_node): the phases listen there.
      u=$(sed -n "s/.*predictions for this node on \([^ ]*\) .*/\1/p" "$R/detect.log" | head -1)
      echo "${u:-$PURL}" > "$R/purl"
    else
      nsenter -t ${kids[0]} -n $CHRT "$PY" "$SRC/tests/lcm/replay_detections.py" --types "$GEN" \
        --url "$NURL" --detections "$R/s/detections.jsonl" --calibration-id "$cal" --fps "$FPS" \
        --node-id replay-1 --cameras cam0,cam1,cam2,cam3,cam4,cam5,cam6,cam7 \
        --duration $((DURATION + 60)) >>"$R/nodes.log" 2>&1 &
      pids+=($!)
      det=
      : > "$R/detect.log"
    fi
    i=1
    for g in "$G1" "$G2" "$G3"; do
      i=$((i + 1))
      [ -n "$g" ] || continue
      nsenter -t ${kids[$((i - 1))]} -n $CHRT "$PY" "$SRC/tests/lcm/replay_detections.py" --types "$GEN" \
        --url "$NURL" --detections "$R/s/detections.jsonl" --calibration-id "$cal" --fps "$FPS" \
        --node-id replay-$i --cameras "$g" --duration $((DURATION + 60)) >>"$R/nodes.log" 2>&1 &
      pids+=($!)
    done
    phases=
    udp_in() { nsenter -t ${kids[0]} -n awk "/^Udp: [0-9]/ {print \$2, \$3}" /proc/net/snmp; }
    if [ "$REAL" = 1 ]; then
      "$PY" "$SRC/bench/node_phases.py" --types "$GEN" --url "$NURL" --after 2 \
        --predictions-url "$(cat "$R/purl")" \
        --seconds $DURATION --cameras cam0,cam1,cam2,cam3,cam4,cam5,cam6,cam7 > "$R/phases" 2>&1 &
      phases=$!
    fi
    sets=
    if [ "$SETS" = 1 ]; then
      "$PY" "$SRC/bench/set_phases.py" --types "$GEN" --url "$NURL" --after 2 \
        --seconds $DURATION --messages "$R/sets.json" > "$R/sets" 2>&1 &
      sets=$!
    fi
    sleep 2
    # CPU accounting per process over the window (utime + stime ticks, /proc/PID/stat).
    cpu_of() { for p in "$@"; do awk "{printf \"%s \", \$14 + \$15}" /proc/$p/stat 2>/dev/null || printf "0 "; done; echo; }
    procs="$fuse $rec ${det:-} ${pids[*]} ${phases:-} ${sets:-}"
    # Over DURATION - 1 s from here (the Python processes end soon after the window).
    cpu_window=$((DURATION - 1))
    ( c0=$(cpu_of $procs); sleep $cpu_window; c1=$(cpu_of $procs); echo "$c0" > "$R/c0"; echo "$c1" > "$R/c1" ) &
    cpusampler=$!
    u0=$(udp_in)
    sd0=$(python3 -c "print(sum(int(l.split()[1], 16) for l in open(\"/proc/net/softnet_stat\")))")
    # /proc/net/dev of this netns: bytes the nodes sent into the bridge (rx of its ports), and
    # what the bridge sent to each node (tx, per port: the multicast is flooded to every port).
    rxb() { awk -F"[: ]+" "/ vf[1-4]:/ {s += \$3; t += \$11} END {print s, t / 4}" /proc/net/dev; }
    rx0=$(rxb)
    python3 "$SRC/tests/lcm/latency_stats.py" cpu --pid $fuse --log "$R/log" --json "$R/cpu.json" \
      --pattern "calibration" --settle 0 --window $DURATION >/dev/null 2>&1 || true
    rx1=$(rxb)
    u1=$(udp_in)
    wait $cpusampler || true
    {  # after the window: which threads ran SCHED_FIFO (thread_policies: name, policy 1 = FIFO, priority)
      echo "  SCHED_FIFO threads: fusion node: $(thread_policies $fuse | awk "\$2 == 1 {printf \"%s \", \$1}")"
      [ -z "$det" ] || echo "  real node: $(thread_policies $det | awk "\$2 == 1 {printf \"%s \", \$1}")"
      [ ${#pids[@]} -eq 0 ] || echo "  replayers: $(for p in "${pids[@]}"; do chrt -p $p | sed -n "s/.*policy: //p" | head -1; done | sort | uniq -c | tr "\n" " ")"
    } > "$R/threads" 2>&1 || true
    python3 - "$procs" "$(cat "$R/c0")" "$(cat "$R/c1")" $cpu_window $(getconf CLK_TCK) "${det:-}" "${phases:-}" > "$R/cpu_procs" <<"PYC" || true
import sys
procs, c0, c1 = sys.argv[1].split(), sys.argv[2].split(), sys.argv[3].split()
dur, hz, det, ph = float(sys.argv[4]), float(sys.argv[5]), sys.argv[6], sys.argv[7]
names = {procs[0]: "fusion node", procs[1]: "pose recorder (python)", det: "real detection node",
         ph: "node_phases.py (the benchmark probe)"}
total = 0.0
parts = []
for p, a, b in zip(procs, c0, c1):
    pct = (float(b) - float(a)) / hz / dur * 100.0 / 2.0
    total += pct
    parts.append("%s %.1f" % (names.get(p, "replayer (python) " + p), pct))
print("  CPU %% of 2 cores over the window: %s; sum %.1f %%" % ("; ".join(parts), total))
PYC
    echo "$u0 $u1" | awk -v d=$DURATION "{printf \"  namespace 1 (the real node): %.0f UDP datagrams/s delivered to its sockets, %.0f/s to no socket\\n\", (\$3 - \$1) / d, (\$4 - \$2) / d}" > "$R/udp_in"
    echo "$rx0 $rx1" > "$R/rx_bytes"
    # The replayers send until here (their --duration is far beyond the window: under load the
    # window starts seconds after them, and a window reaching past their end measured sets
    # waiting for the deadline for cameras no longer sent).
    [ ${#pids[@]} -eq 0 ] || { kill -TERM "${pids[@]}" 2>/dev/null; wait "${pids[@]}" || true; }
    sleep 2
    {
      echo "softnet backlog drops (all CPUs, the whole machine) during the run: $(($(python3 -c \
        "print(sum(int(l.split()[1], 16) for l in open(\"/proc/net/softnet_stat\")))") - sd0))"
      echo "fusion namespace: UDP sockets"; udp_drops | sed "s/^/  /"
      for k in "${kids[@]}"; do
        echo "node namespace $k: UDP sockets"; nsenter -t $k -n bash -c "source $SRC/tests/cli/scaleout.bash; udp_drops" | sed "s/^/  /"
      done
      echo "interfaces with drops (rx/tx dropped):"
      awk -F"[: ]+" "NR > 2 && (\$6 + \$14 > 0) {print \"  \" \$2, \$6, \$14}" /proc/net/dev
      for k in "${kids[@]}"; do
        nsenter -t $k -n awk -F"[: ]+" "NR > 2 && (\$6 + \$14 > 0) {print \"  \" \$2, \$6, \$14}" /proc/net/dev
      done
    } > "$R/drops"
    [ -z "$det" ] || { kill -TERM $det; wait $det || true; }
    kill -TERM $fuse; wait $fuse || true
    sleep 0.3; kill -INT $rec; wait $rec || true
    kill "${kids[@]}" 2>/dev/null || true
  ' >"$R/out" 2>&1 || echo "(the namespace script failed for $N cameras: $R/out)"
  echo "== $N cameras at $FPS Hz, real detection $REAL, deadline $DEADLINE ms, split URLs $SPLIT, per-node predictions $PER_NODE, recv_buf ${RECV_BUF:-default}, SCHED_FIFO ${RT:-off}, velocity restart ${VRESTART:-default} (load $(cut -d' ' -f1 /proc/loadavg))"
  cat "$R/threads" 2>/dev/null || true
  sed 's/^/  /' "$R/drops" 2>/dev/null || true
  cat "$R/cpu_procs" "$R/udp_in" "$R/phases" 2>/dev/null || true
  grep -hE "node [a-z0-9-]+: [0-9]+ detections|stopped after|latency over" "$R/log" |
    sed 's/^[0-9-]* [0-9:.]* mctrackd info: /  /' | cut -c1-200
  grep -hE " cam[0-7]: .* frames|detections searched|stopped after" "$R/detect.log" |
    sed 's/^[0-9-]* [0-9:.]* mctrackd info: /  real node: /' | cut -c1-160 | head -4 || true
  [ "$SETS" = 0 ] || "$PY" "$SRC/bench/set_phases.py" --types "$GEN" --report \
    --messages "$R/sets.json" --poses "$R/poses.csv" --trace "$R/trace" --period-frames $K 2>&1 || true
  "$PY" "$SRC/tests/lcm/compare_trajectory.py" "$R/poses.csv" "$R/s/gt/trajectory.csv" \
    --period-frames $K 2>&1 | sed 's/^/  /' || true
  python3 - "$R" "$N" "$DURATION" <<'PY'
import csv, json, math, os, sys
r, n, dur = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
def pct(v, q):
    v = sorted(v)
    return v[max(0, math.ceil(q * len(v)) - 1)] if v else float("nan")
try:
    cpu = json.load(open(os.path.join(r, "cpu.json")))
except OSError:
    cpu = None
rows = list(csv.DictReader(open(os.path.join(r, "poses.csv"))))
if cpu:
    rows = [x for x in rows if cpu["t0_ns"] <= int(x["publish_mono_ns"]) <= cpu["t1_ns"]]
    print("  fusion node CPU %.2f %% of 2 cores over %.1f s (load at start %s)" % (
        cpu["cpu_pct_of_2_cores"], cpu["window_s"], cpu["loadavg_start"][0]))
dd = [(int(x["publish_mono_ns"]) - int(x["detection_done_mono_ns"])) * 1e-6 for x in rows]
ex = [(int(x["publish_mono_ns"]) - int(x["exposure_mono_ns"])) * 1e-6 for x in rows]
# The nodes' and the network's part: exposure -> the set's last detection received (its
# detection_done stamp is the fusion node's reception).
ea = [(int(x["detection_done_mono_ns"]) - int(x["exposure_mono_ns"])) * 1e-6 for x in rows]
print("  last detection arrival -> publish p50 %.2f p99 %.2f ms; exposure -> publish p50 %.2f "
      "p99 %.2f ms (%d poses in the window)" % (pct(dd, .5), pct(dd, .99), pct(ex, .5),
                                                pct(ex, .99), len(rows)))
print("  exposure -> last detection arrival (nodes + network) p50 %.2f p99 %.2f ms" % (
    pct(ea, .5), pct(ea, .99)))
try:
    rx0, tx0, rx1, tx1 = map(float, open(os.path.join(r, "rx_bytes")).read().split())
    w = cpu["window_s"] if cpu else dur
    print("  wire: %.1f kB/s per camera from the nodes (all nodes' bytes into the bridge / %d "
          "cameras); %.1f kB/s per camera to each node (bridge port tx / %d)" % (
              (rx1 - rx0) / w / n / 1e3, n, (tx1 - tx0) / w / n / 1e3, n))
except (OSError, ValueError):
    pass
PY
done
echo "work dir: $WORK"
