# Scale-out over LCM (docs/scale-out.md), on one host in a fresh network namespace (multicast on
# lo, ttl=0): a detection node (mctrackd role detect, the sim rig3's three cameras) sends
# node_detections_t, a fusion node (role fuse, no camera of its own) tracks from them; a Python
# subscriber (PyPI lcm) records the poses, which must match the simulator's ground truth with
# the single-host bounds (daemon_e2e: median <= 0.5 mm, <= 0.2 deg). The detection node is then
# stopped and started again: the fusion node must report its cameras gone (journal), and back
# within 2 s of the restart; its sequence restart is not counted as loss. The fusion node's
# predictions keep the detection node in ROI tracking mode. A node detecting with
# another calibration file is refused and reported, by the fusion node and in its own journal.
# Where SCHED_FIFO may be set (root, CAP_SYS_NICE): both nodes run their threads on a frame's
# path real-time (node.rt_priority, tracker.rt_priority, cameras[i].rt_priority; docs/cameras.md
# "Real-time threads"), and each such thread, LCM's receive threads included, must be SCHED_FIFO
# at that priority (/proc/PID/task/*/stat). ~9 s.
source "$(dirname "$0")/lib.bash"
daemon_lcm_python
SLOW=1
[ -n "${MCT_SANITIZER:-}" ] && SLOW=5
FPS=15  # CI budget: 3 cameras detected and 3 tracked on 2 shared cores
K=30  # preloaded frames the sim cycles: scene frame = seq mod K
RT=0
chrt -f 1 true 2>/dev/null && RT=1
NODE_RT="" CAM_RT=""
[ "$RT" = 0 ] || { NODE_RT=", rt_priority: 7"; CAM_RT=", rt_priority: 6"; }
"$MCTRACK" simulate --preset rig3 --seed 1 --frames $K --no-images --corners exact \
  --out "$WORK/s" >/dev/null
{
  echo "calibration: $WORK/s/gt/calibration.yaml"
  echo "role: detect"
  echo "node: {id: det-a$NODE_RT}"
  echo "cameras:"
  for c in cam0 cam1 cam2; do
    echo "  - {id: $c, backend: sim, params: {preset: rig3, fps: $FPS, preload_frames: $K, seed: 1}$CAM_RT}"
  done
} > "$WORK/detect.yaml"
# A second detection node with another calibration: the same file plus a comment, so another
# content id (a node that missed an install). Its detections must be refused, and said so.
cp "$WORK/s/gt/calibration.yaml" "$WORK/other_calibration.yaml"
echo "# an older copy" >> "$WORK/other_calibration.yaml"
{  # one camera: it only has to be heard (and costs the shared cores little)
  echo "calibration: $WORK/other_calibration.yaml"
  echo "role: detect"
  echo "node: {id: det-b}"
  echo "cameras:"
  echo "  - {id: cam0, backend: sim, params: {preset: rig3, fps: $FPS, preload_frames: $K, seed: 1}}"
} > "$WORK/detect_other.yaml"
cat > "$WORK/fuse.yaml" <<EOF2
calibration: $WORK/s/gt/calibration.yaml
role: fuse
node: {id: fusion$NODE_RT}
cameras: []
fuse: {cameras: [cam0, cam1, cam2], fps: $FPS, node_timeout_ms: 300}
EOF2
[ "$RT" = 0 ] || echo "tracker: {rt_priority: 8}" >> "$WORK/fuse.yaml"
export PY D GEN WORK SRC SLOW RT
timeout $((90 * SLOW)) unshare -n bash -c '
  set -euo pipefail
  source "$SRC/tests/cli/scaleout.bash"
  netns_lo
  start_pose_recorder "$WORK/poses.csv" "$WORK/ready" $((40 * SLOW))
  start_fusion "$WORK/fuse.yaml" "$WORK/fuse.log"
  "$D" --config "$WORK/detect.yaml" 2>"$WORK/detect1.log" &
  det=$!
  for _ in $(seq $((100 * SLOW))); do grep -q "node det-a: joined" "$WORK/fuse.log" && break; sleep 0.1; done
  sleep $SLOW
  if [ "$RT" = 1 ]; then
    thread_policies $fuse > "$WORK/fuse.threads"
    thread_policies $det > "$WORK/detect.threads"
  fi
  kill -TERM $det; wait $det
  for _ in $(seq $((50 * SLOW))); do grep -q "node det-a: not heard" "$WORK/fuse.log" && break; sleep 0.1; done
  sleep 0.2
  date +%s.%N > "$WORK/restart_t"
  "$D" --config "$WORK/detect.yaml" 2>"$WORK/detect2.log" &
  det=$!
  for _ in $(seq $((50 * SLOW))); do grep -q "node det-a: back" "$WORK/fuse.log" && break; sleep 0.1; done
  # 2 s: at least one of the fusion node'"'"'s 1 Hz node_status_t after its first refused message.
  "$D" --config "$WORK/detect_other.yaml" --run-for $((2 * SLOW)) 2>"$WORK/detect_other.log"
  kill -TERM $det; wait $det || true
  kill -TERM $fuse; wait $fuse || true
  sleep 0.3; kill -INT $rec; wait $rec || true
' || fail "a node or the subscriber failed: $(tail -3 "$WORK/fuse.log" 2>/dev/null)"
grep -E "node det-|stopped after" "$WORK/fuse.log" || true
if [ "$RT" = 1 ]; then
  source "$SRC/tests/cli/scaleout.bash"
  ! grep -i "cannot set SCHED_FIFO\|cannot make" "$WORK/fuse.log" "$WORK/detect1.log" ||
    fail "a real-time setting was refused"
  # The fusion node: the receiver thread and LCM's under it (node.rt_priority), the tracker
  # thread (frame sets, solve, poses and predictions sent: tracker.rt_priority).
  expect_fifo "$WORK/fuse.threads" 7 mct-node-rx mct-node-lcm ||
    fail "fusion node: $(cat "$WORK/fuse.threads" | tr '\n' ';')"
  expect_fifo "$WORK/fuse.threads" 8 mct-tracker || fail "fusion node's tracker thread"
  # The detection node: the sender and the predictions' receive threads (node.rt_priority);
  # each camera's detection and sim capture threads and the sim trigger thread (rt_priority).
  expect_fifo "$WORK/detect.threads" 7 mct-node-tx mct-pred-rx mct-pred-lcm ||
    fail "detection node: $(cat "$WORK/detect.threads" | tr '\n' ';')"
  expect_fifo "$WORK/detect.threads" 6 mct-det-cam0 mct-det-cam1 mct-det-cam2 mct-sim-cam0 \
    mct-sim-cam1 mct-sim-cam2 mct-sim-trigger ||
    fail "detection node's camera threads: $(cat "$WORK/detect.threads" | tr '\n' ';')"
  echo "ok: real-time threads $(awk '$2 == 1 {printf "%s ", $1}' "$WORK/fuse.threads" "$WORK/detect.threads")"
else
  echo "note: SCHED_FIFO not permitted here: the real-time threads were not checked"
fi
grep -q "node det-a: joined" "$WORK/fuse.log" || fail "the fusion node never heard the detection node"
grep -q "node det-a: not heard for .* cameras .*cam0.* gone" "$WORK/fuse.log" ||
  fail "the stopped detection node's cameras were not reported gone"
grep -q "node det-a: back" "$WORK/fuse.log" || fail "the restarted detection node was not reported back"
grep -q "node det-b: calibration [0-9a-f]* is not this node's [0-9a-f]*: its detections are refused" \
  "$WORK/fuse.log" || fail "the other calibration's detections were not reported refused"
# ... and det-b's own journal says so, with the reason (it said nothing before).
grep -q "the fusion node fusion refuses this node's detections (calibration [0-9a-f]* is not its [0-9a-f]*" \
  "$WORK/detect_other.log" || fail "det-b's journal does not say it is refused: $(tail -3 "$WORK/detect_other.log")"
grep -q "node det-b: 0 detections received\|node det-b: [0-9]* detections received, 0 late, [1-9][0-9]* refused" \
  "$WORK/fuse.log" || fail "det-b's detections not counted refused: $(grep 'node det-b' "$WORK/fuse.log")"
# Rejoin time: from starting the second detection process to the fusion node's "back" line.
python3 - "$WORK/fuse.log" "$(cat "$WORK/restart_t")" $((2 * SLOW)) <<'PY' || fail "rejoin took too long"
import datetime, re, sys
log, t0, limit = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
for line in open(log):
    if "node det-a: back" in line:
        stamp = datetime.datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S.%f").timestamp()
        print("rejoined %.2f s after the restart (limit %.0f s)" % (stamp - t0, limit))
        sys.exit(0 if stamp - t0 <= limit else 1)
sys.exit(1)
PY
# Counts: nothing refused; every message sent was received (loopback loses nothing); "lost" is
# the frame_seq gaps, i.e. frames the detection node itself dropped under load (its pool), and
# the restart (frame_seq from 0 again) is not one.
sent=$(cat "$WORK/detect1.log" "$WORK/detect2.log" |
  sed -n 's/.*stopped after .* s: \([0-9]*\) detection messages sent.*/\1/p' | awk "{s += \$1} END {print s + 0}")
line=$(grep "node det-a: [0-9]* detections received" "$WORK/fuse.log")
received=$(printf '%s' "$line" | sed 's/.*: \([0-9]*\) detections received.*/\1/')
in_text "$line" -q ", 0 refused, " || fail "detections refused: $line"
[ "$received" = "$sent" ] || fail "$sent detection messages sent, $received received: $line"
# The gaps are the node's own drops (under load): never more than its cameras dropped (its
# pools, and the frames older than frame_sets.deadline_ms it did not detect).
dropped=$({
  grep -ho " cam[0-9]: [0-9]* frames, [0-9]* dropped " "$WORK/detect1.log" "$WORK/detect2.log" |
    awk "{print \$4}" || true
  grep -ho "[0-9]* frames dropped as older than" "$WORK/detect1.log" "$WORK/detect2.log" |
    awk "{print \$1}" || true  # none: no such line
} | awk "{s += \$1} END {print s + 0}")
lost=$(printf '%s' "$line" | sed 's/.*, \([0-9]*\) lost;.*/\1/')
[ "$lost" -le "$dropped" ] || fail "$lost frames counted lost, the detection node dropped $dropped"
echo "ok: $sent sent, all received; $lost lost (the node dropped $dropped)"
# The fusion node's predictions reached the detection node: its threads searched regions
# (ROI tracking mode), the full frame only until the object was acquired (without them: all).
read -r full total < <(cat "$WORK/detect1.log" "$WORK/detect2.log" |
  sed -n 's/.* \([0-9]*\) of \([0-9]*\) detections searched the full frame.*/\1 \2/p' |
  awk '{f += $1; t += $2} END {print f + 0, t + 0}')
grep -q "[1-9][0-9]* prediction messages used, 0 refused" "$WORK/detect1.log" ||
  fail "the detection node used no predictions: $(grep 'prediction messages' "$WORK/detect1.log")"
[ "$total" -gt 0 ] && [ $((full * 3)) -le "$total" ] ||
  fail "$full of $total detections searched the full frame: predictions not used"
echo "ok: $full of $total detections on the detection node searched the full frame"
"$PY" "$SRC/tests/lcm/compare_trajectory.py" "$WORK/poses.csv" "$WORK/s/gt/trajectory.csv" \
  --period-frames $K --max-median-mm 0.5 --max-median-deg 0.2 --min-poses $((25 / SLOW)) \
  --json "$WORK/cmp.json" || fail "fused trajectory does not match the ground truth"
echo PASS
