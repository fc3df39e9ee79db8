# Scale-out clocks (issue 13, docs/scale-out.md "Clocks"), in a fresh network namespace (multicast
# on lo, ttl=0): six detection-node stand-ins (tests/lcm/replay_detections.py: recorded
# detections of an 8-camera ring scene, triggers on one absolute realtime grid at 30 Hz, frame-set
# tolerance 8.3 ms) send to one fusion node (role fuse, no camera); each node's clock is offset
# by the test hook (not told to the fusion node): A 0 ms (cam0, cam3, cam5), B +3 ms with +-1 ms
# jitter (cam6), C -30 ms = one period behind (cam1), D +30 ms (cam2), E -20 ms (cam4), F +20 ms
# (cam7). Expected: A and B assemble (nothing refused), every detection of C-F is refused and
# the journal says whose clock is ahead or behind (before: C's frames joined the previous
# trigger's sets, silently); the sets do not wait frame_sets.deadline_ms for the refused nodes'
# cameras (complete once A's and B's came); the poses match the ground truth. ~8 s.
source "$(dirname "$0")/lib.bash"
daemon_lcm_python
SLOW=1
[ -n "${MCT_SANITIZER:-}" ] && SLOW=5
K=30
DURATION=$((3 * SLOW))
"$MCTRACK" simulate --preset paper-r0.9 --frames 2 --no-images --corners exact --out "$WORK/p" \
  >/dev/null
python3 "$SRC/bench/ring_scene.py" --base "$WORK/p/scene.yaml" --cameras 8 --out "$WORK/ring.yaml"
"$MCTRACK" simulate --scene "$WORK/ring.yaml" --seed 1 --frames $K --no-images --corners exact \
  --out "$WORK/s" >/dev/null
cat > "$WORK/fuse.yaml" <<EOF2
calibration: $WORK/s/gt/calibration.yaml
role: fuse
node: {id: fusion}
cameras: []
fuse: {cameras: [cam0, cam1, cam2, cam3, cam4, cam5, cam6, cam7], fps: 30}
EOF2
export PY D GEN WORK SRC DURATION
timeout $((60 * SLOW)) unshare -n bash -c '
  set -euo pipefail
  source "$SRC/tests/cli/scaleout.bash"
  netns_lo
  start_pose_recorder "$WORK/poses.csv" "$WORK/ready" $((DURATION + 30))
  start_fusion "$WORK/fuse.yaml" "$WORK/fuse.log"
  # The nodes outlive the fusion node: no set at the end waits for a node that just stopped.
  common=(--types "$GEN" --detections "$WORK/s/detections.jsonl" --calibration-id "$cal"
          --duration $((DURATION + 2)) --fps 30)
  r="$SRC/tests/lcm/replay_detections.py"
  pids=()
  "$PY" "$r" "${common[@]}" --node-id A --cameras cam0,cam3,cam5 >"$WORK/A.out" &
  pids+=($!)
  "$PY" "$r" "${common[@]}" --node-id B --cameras cam6 --clock-offset-ms 3 --jitter-ms 1 >"$WORK/B.out" &
  pids+=($!)
  "$PY" "$r" "${common[@]}" --node-id C --cameras cam1 --clock-offset-ms -30 >"$WORK/C.out" &
  pids+=($!)
  "$PY" "$r" "${common[@]}" --node-id D --cameras cam2 --clock-offset-ms 30 >"$WORK/D.out" &
  pids+=($!)
  "$PY" "$r" "${common[@]}" --node-id E --cameras cam4 --clock-offset-ms -20 >"$WORK/E.out" &
  pids+=($!)
  "$PY" "$r" "${common[@]}" --node-id F --cameras cam7 --clock-offset-ms 20 >"$WORK/F.out" &
  pids+=($!)
  sleep $((DURATION + 1))
  kill -TERM $fuse; wait $fuse || true
  wait "${pids[@]}"
  sleep 0.3; kill -INT $rec; wait $rec || true
' || fail "a node or the subscriber failed: $(tail -3 "$WORK/fuse.log" 2>/dev/null)"
grep -E "node [A-F]|stopped after|latency over" "$WORK/fuse.log" | sed 's/.*\] //' | cut -c1-220
node_line() { grep "node $1: [0-9]* detections received" "$WORK/fuse.log"; }
count() { node_line "$1" | sed "s/.* \([0-9]*\) $2.*/\1/"; }
for n in A B; do
  [ "$(count $n 'detections received')" -gt $((40 / SLOW)) ] || fail "node $n: too little received: $(node_line $n)"
  [ "$(count $n refused)" = 0 ] || fail "node $n within the tolerance was refused: $(node_line $n)"
done
for n in C D E F; do
  rx=$(count $n 'detections received')
  [ "$rx" -gt $((40 / SLOW)) ] && [ "$(count $n refused)" = "$rx" ] ||
    fail "node $n's clock is off beyond the tolerance, not all its detections refused: $(node_line $n)"
done
for n in C E; do
  grep -q "node $n: its clock is about [0-9.]* ms behind this node's.*refused" "$WORK/fuse.log" ||
    fail "node $n's clock behind not reported"
done
for n in D F; do
  grep -q "node $n: its clock is at least [0-9.]* ms ahead of this node's.*refused" "$WORK/fuse.log" ||
    fail "node $n's clock ahead not reported"
done
# The refused cameras are not waited for: (nearly) every set complete once A's and B's frames
# came (kComplete), none held for the 50 ms deadline but at the start (nodes starting one after
# the other).
read -r poses complete p99 < <(sed -n 's/.*latency over \([0-9]*\) poses.*in the \([0-9]*\) complete sets, last frame arrival -> publish p50 [0-9.]* \/ p99 \([0-9.]*\).*/\1 \2 \3/p' "$WORK/fuse.log")
echo "poses $poses, not held for the deadline $complete, their last arrival -> publish p99 $p99 ms"
[ "$poses" -gt $((40 / SLOW)) ] && [ $((complete * 10)) -ge $((poses * 9)) ] ||
  fail "the sets waited for the refused nodes' cameras: $complete of $poses not held"
"$PY" "$SRC/tests/lcm/compare_trajectory.py" "$WORK/poses.csv" "$WORK/s/gt/trajectory.csv" \
  --period-frames $K --max-median-mm 0.5 --max-median-deg 0.2 --min-poses $((40 / SLOW)) \
  --json "$WORK/cmp.json" || fail "fused trajectory does not match the ground truth"
echo PASS
