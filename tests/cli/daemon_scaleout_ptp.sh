# Scale-out clocks and calibration installs (docs/scale-out.md), in network namespaces:
# (Sim cameras on the realtime grid: the two nodes share trigger times and scene frames.)
# 1. Each node reports its PTP offset. A ptp4l grandmaster in its own network namespace and a
#    ptp4l slave in this one, joined by a veth pair (layer 2, software time stamps; both share
#    the machine's one system clock, so the slave runs `free_running 1` and never adjusts it).
#    Detection node det-a reads the slave's management socket (node.ptp_socket) and publishes
#    node_clock_t; det-b reports 25 ms through the test hook. The fusion node must show both in
#    its status line and node_clock_t, flag det-b (beyond the 16.7 ms frame-set tolerance at
#    15 Hz), and det-a's figures must be ptp4l's (gmIdentity as pmc reads it, offset near 0).
#    The fusion node reads the same ptp4l (one machine): det-b's report disagrees with the
#    fusion node's one-way measurement, det-a's agrees.
# 2. A new calibration installed on the fusion node (file replaced, SIGHUP): the detection nodes
#    see its id differ, reload the same file (node.follow_calibration_s: 1), are accepted again,
#    and poses continue, matching the ground truth; each detection node's own journal and status
#    line say it is refused (with the reason) and then accepted.
# 3. lcm.predictions_per_node: det-a and det-b receive their predictions on ports of their own;
#    det-b's port carries its camera's predictions only. ~12 s.
source "$(dirname "$0")/lib.bash"
daemon_lcm_python
# Without linuxptp: skipped, but a failure when CI is set (tools/setup installs it there).
if ! command -v ptp4l >/dev/null || ! command -v pmc >/dev/null; then
  [ -n "${CI:-}" ] && fail "CI=$CI but linuxptp (ptp4l, pmc) is not installed (tools/setup installs it)"
  echo "SKIP: linuxptp (ptp4l, pmc) not installed (tools/setup installs it)"
  exit 77
fi
SLOW=1
[ -n "${MCT_SANITIZER:-}" ] && SLOW=5
FPS=15
K=30
"$MCTRACK" simulate --preset rig3 --seed 1 --frames $K --no-images --corners exact \
  --out "$WORK/s" >/dev/null
CAL=$WORK/calibration.yaml  # the one file every node reads (a shared path, or rsync'd)
cp "$WORK/s/gt/calibration.yaml" "$CAL"
node_config() {  # id ptp_socket cameras...
  local id=$1 sock=$2; shift 2
  echo "calibration: $CAL"
  echo "role: detect"
  echo "node: {id: $id, follow_calibration_s: 1${sock:+, ptp_socket: $sock}}"
  echo "lcm: {predictions_per_node: true}"  # each node's predictions on a port of its own
  echo "log_level: debug"  # its status line: what the fusion node says of it
  echo "cameras:"
  for c in "$@"; do
    echo "  - {id: $c, backend: sim, params: {preset: rig3, fps: $FPS, preload_frames: $K, seed: 1, realtime_grid: true}}"
  done
}
node_config det-a "$WORK/ptp4l.sock" cam0 cam1 > "$WORK/det_a.yaml"
node_config det-b "" cam2 > "$WORK/det_b.yaml"
cat > "$WORK/fuse.yaml" <<EOF2
calibration: $CAL
role: fuse
node: {id: fusion, ptp_socket: $WORK/ptp4l.sock}
cameras: []
fuse: {cameras: [cam0, cam1, cam2], fps: $FPS, node_timeout_ms: 300}
lcm: {predictions_per_node: true}
log_level: debug
EOF2
# Fast PTP intervals (the defaults take ~8 s to select a master): announce 4/s, sync 8/s.
ptp_cfg() {  # uds_address, extra lines
  printf '[global]\nuds_address %s\nlogAnnounceInterval -2\nannounceReceiptTimeout 2\n' "$1"
  printf 'logSyncInterval -3\nlogMinDelayReqInterval -3\n%s\n' "$2"
}
ptp_cfg "$WORK/gm.sock" "priority1 10" > "$WORK/gm.cfg"
ptp_cfg "$WORK/ptp4l.sock" "slaveOnly 1
free_running 1" > "$WORK/slave.cfg"
export PY D GEN WORK SRC SLOW CAL
timeout $((90 * SLOW)) unshare -n bash -c '
  set -euo pipefail
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
  unshare -n sleep 120 &  # the grandmaster host: a network namespace of its own
  gmns=$!
  sleep 0.2
  ip link add ptp0 type veth peer name ptp1
  ip link set ptp1 netns $gmns
  ip link set ptp0 up
  nsenter -t $gmns -n ip link set ptp1 up
  nsenter -t $gmns -n ptp4l -i ptp1 -S -2 -f "$WORK/gm.cfg" -m > "$WORK/gm.log" 2>&1 &
  gm=$!
  ptp4l -i ptp0 -S -2 -f "$WORK/slave.cfg" -m > "$WORK/slave.log" 2>&1 &
  slave=$!
  "$PY" "$SRC/tests/lcm/pose_recorder.py" --types "$GEN" --csv "$WORK/poses.csv" \
    --timeout $((60 * SLOW)) --ready "$WORK/ready" &
  rec=$!
  "$PY" "$SRC/tests/lcm/node_clock_listen.py" --types "$GEN" --out "$WORK/clock.jsonl" \
    --timeout $((60 * SLOW)) &
  clk=$!
  for _ in $(seq 100); do [ -f "$WORK/ready" ] && break; sleep 0.1; done
  [ -f "$WORK/ready" ] || { echo "FAIL: python subscriber did not start" >&2; exit 1; }
  "$D" --config "$WORK/fuse.yaml" 2>"$WORK/fuse.log" &
  fuse=$!
  "$D" --config "$WORK/det_a.yaml" 2>"$WORK/det_a.log" &
  deta=$!
  MCTRACKD_TEST_PTP_OFFSET_NS=25000000 "$D" --config "$WORK/det_b.yaml" 2>"$WORK/det_b.log" &
  detb=$!
  # det-a reports a ptp4l reading once the slave has selected the grandmaster.
  for _ in $(seq $((100 * SLOW))); do
    grep -q "status: .*clock det-a: ptp [-+]" "$WORK/fuse.log" && break; sleep 0.1; done
  pmc -u -b 0 -s "$WORK/ptp4l.sock" -i "$WORK/pmc.sock" "GET TIME_STATUS_NP" > "$WORK/pmc.txt"
  # For 1 s, what reaches det-b'"'"'s predictions port: the channels and their counts.
  burl=$(sed -n "s/.*predictions for this node on \([^ ]*\) .*/\1/p" "$WORK/det_b.log" | head -1)
  "$PY" - "$GEN" "$burl" > "$WORK/det_b_port.txt" <<"PY"
import collections, select, sys, time
sys.path.insert(0, sys.argv[1])
import lcm
lc, seen = lcm.LCM(sys.argv[2]), collections.Counter()
lc.subscribe(".*", lambda ch, data: seen.update([ch]))
end = time.time() + 1.0
while time.time() < end:
    if select.select([lc.fileno()], [], [], 0.05)[0]:
        lc.handle()
print(sys.argv[2], dict(seen))
PY
  # Install a new calibration on the fusion node: the same rig, another file content (id).
  cp "$CAL" "$WORK/new.yaml"; echo "# recalibrated" >> "$WORK/new.yaml"
  mv "$WORK/new.yaml" "$CAL"
  date +%s.%N > "$WORK/install_t"
  kill -HUP $fuse
  for _ in $(seq $((100 * SLOW))); do
    [ "$(grep -c "node det-.: calibration [0-9a-f]* matches again" "$WORK/fuse.log")" -ge 2 ] &&
      break; sleep 0.1; done
  sleep $((2 * SLOW))
  kill -TERM $deta $detb; wait $deta; wait $detb
  kill -TERM $fuse; wait $fuse || true
  sleep 0.3; kill -INT $rec $clk; wait $rec || true; wait $clk || true
  kill $gm $slave $gmns; wait $gm $slave $gmns || true
' || fail "a node, ptp4l or a subscriber failed: $(tail -3 "$WORK/fuse.log" "$WORK/slave.log" 2>/dev/null)"
grep -E "node det-|clock det-|PTP offset" "$WORK/fuse.log" | grep -v "status:" || true
grep "status: " "$WORK/fuse.log" | tail -1
cat "$WORK/pmc.txt"
# 1. Clocks.
grep -q "status: .*clock det-a: ptp [-+][0-9.]* [nu]s" "$WORK/fuse.log" ||
  fail "the fusion node's status never showed det-a's PTP offset: $(tail -2 "$WORK/slave.log")"
grep -q "status: .*clock det-b: test +25.00 ms BEYOND TOLERANCE" "$WORK/fuse.log" ||
  fail "det-b's 25 ms offset not flagged in the status line"
grep -q "node det-b: reports a PTP offset of +25.00 ms .* beyond the frame-set tolerance of 16.7 ms" \
  "$WORK/fuse.log" || fail "det-b's offset beyond the tolerance not journaled"
! grep -q "node det-a: reports a PTP offset" "$WORK/fuse.log" || fail "det-a flagged"
# The fusion node reads the same ptp4l (one machine): det-b's +25 ms report disagrees with what
# it measures (~0), det-a's agrees.
grep -q "node det-b: PTP puts its clock +25.00 ms from this node's, this node measures" \
  "$WORK/fuse.log" || fail "det-b's report not compared with the one-way measurement"
! grep -q "node det-a: PTP puts its clock" "$WORK/fuse.log" || fail "det-a's report disagrees"
"$PY" - "$WORK/clock.jsonl" "$WORK/pmc.txt" <<'PY' || fail "node_clock_t does not carry ptp4l's figures"
import json, re, sys
msgs = [json.loads(l) for l in open(sys.argv[1])]
gm = re.search(r"gmIdentity\s+(\S+)", open(sys.argv[2]).read()).group(1)
a = [m for m in msgs if m["node"] == "det-a" and m["valid"]]
assert a, "no valid node_clock_t from det-a: %s" % [m for m in msgs if m["node"] == "det-a"][-1:]
last = a[-1]
print("det-a: %d valid reports; last offset %d ns, path delay %d ns, port state %d, gm %s, "
      "reading %.0f ms, sync %.0f ms old" % (len(a), last["offset_ns"], last["path_delay_ns"],
      last["port_state"], last["gm_identity"], last["reading_age_ms"], last["sync_age_ms"]))
assert last["source"] == 1 and last["gm_present"] and last["gm_identity"] == gm, (last, gm)
assert last["port_state"] in (8, 9), last  # UNCALIBRATED (free_running) or SLAVE
assert max(abs(m["offset_ns"]) for m in a) < 1_000_000, "one system clock, yet >= 1 ms off"
assert last["path_delay_ns"] > 0 and last["sync_age_ms"] < 1500, last
f = [m for m in msgs if m["node"] == "fusion" and m["role"] == 2]
assert f and f[-1]["source"] == 1 and f[-1]["valid"], "the fusion node's own reading: %s" % f[-1:]
peers = {p["id"]: p for p in f[-1]["peers"]}
pa, pb = peers["det-a"], peers["det-b"]
assert pa["valid"] and not pa["beyond"] and abs(pa["offset_ns"]) < 1_000_000, pa
assert abs(pa["estimate_ms"]) < 16.7, pa  # the one-way estimate agrees: same clock
assert pb["valid"] and pb["beyond"] and pb["offset_ns"] == 25_000_000, pb
print("fusion: det-a %+d ns reported, one-way estimate %+.3f ms; det-b %+d ns flagged" %
      (pa["offset_ns"], pa["estimate_ms"], pb["offset_ns"]))
PY
# 2. The install: refused while the ids differ, each node reloads and is accepted again; the
# nodes' own journal and status line say so too (they showed only "cameras streaming" before).
for n in det-a det-b; do
  grep -q "the fusion node fusion refuses this node's detections (calibration [0-9a-f]* is not its [0-9a-f]*" \
    "$WORK/${n/-/_}.log" || fail "$n: its own journal does not say that it is refused"
  grep -q "status: detection node $n: .*; fusion node fusion: REFUSED (calibration [0-9a-f]* is not its" \
    "$WORK/${n/-/_}.log" || fail "$n: its status line never said REFUSED"
  grep -q "the fusion node fusion accepts this node's detections again" "$WORK/${n/-/_}.log" ||
    fail "$n: its journal does not say it is accepted again"
  grep -q "status: detection node $n: .*; fusion node fusion: accepted" "$WORK/${n/-/_}.log" ||
    fail "$n: its status line never said accepted"
  grep -q "node $n: calibration [0-9a-f]* is not this node's" "$WORK/fuse.log" ||
    fail "$n not refused after the install (was the new calibration loaded?)"
  grep -q "node $n: calibration [0-9a-f]* matches again" "$WORK/fuse.log" ||
    fail "$n not accepted again after the install: $(grep -i calibration "$WORK/${n/-/_}.log")"
  grep -q "the fusion node fusion uses calibration [0-9a-f]*, this node [0-9a-f]* for .*: reloading the calibration" \
    "$WORK/${n/-/_}.log" || fail "$n did not reload on its own"
done
"$PY" - "$WORK/fuse.log" "$WORK/poses.csv" "$(cat "$WORK/install_t")" $((5 * SLOW)) <<'PY' || fail "poses did not continue"
import csv, datetime, sys
log, poses, t0, limit = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
back = [datetime.datetime.strptime(l[:23], "%Y-%m-%d %H:%M:%S.%f").timestamp()
        for l in open(log) if "matches again" in l]
t = max(back)
after = [r for r in csv.DictReader(open(poses))
         if r["state"] == "TRACKING" and int(r["utime"]) * 1e-6 > t]
print("every node accepted again %.2f s after the install (limit %.0f s); %d poses since" %
      (t - t0, limit, len(after)))
sys.exit(0 if t - t0 <= limit and len(after) >= 10 else 1)
PY
# 3. lcm.predictions_per_node: each node on a port of its own, and det-b's port carries det-b's
# camera's predictions only (one URL for all: cam0 and cam1 too).
cat "$WORK/det_b_port.txt"
pa=$(sed -n "s/.*predictions for this node on udpm:[^:]*:\([0-9]*\).*/\1/p" "$WORK/det_a.log" | head -1)
pb=$(sed -n "s/.*predictions for this node on udpm:[^:]*:\([0-9]*\).*/\1/p" "$WORK/det_b.log" | head -1)
[ -n "$pa" ] && [ -n "$pb" ] && [ "$pa" != "$pb" ] || fail "det-a and det-b not on ports of their own: $pa $pb"
grep -q "'MCTRACK_PREDICTIONS_cam2': [1-9]" "$WORK/det_b_port.txt" || fail "no cam2 predictions on det-b's port"
! grep -q "MCTRACK_PREDICTIONS_cam[01]" "$WORK/det_b_port.txt" || fail "det-a's predictions reach det-b's port"
for n in det_a det_b; do
  grep -q "[1-9][0-9]* prediction messages used" "$WORK/$n.log" || fail "$n used no predictions"
done
"$PY" "$SRC/tests/lcm/compare_trajectory.py" "$WORK/poses.csv" "$WORK/s/gt/trajectory.csv" \
  --period-frames $K --max-median-mm 0.5 --max-median-deg 0.2 --min-poses $((25 / SLOW)) \
  --json "$WORK/cmp.json" || fail "fused trajectory does not match the ground truth"
echo PASS
