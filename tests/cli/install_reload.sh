# mctrack recalibrate --install and rollback with a running mctrackd (sim backend, rig3, LCM over
# UDP multicast inside `unshare -n`, a fresh network namespace: no packet leaves the machine):
# the tool finds the service by its --config, sends SIGHUP and waits until the 1 Hz status
# reports the installed file's calibration id; rollback the same with the restored id; a
# signal that reaches no service (--pid of another process) ends in exit 4 with the id still
# running named. The install itself: tests/cli/install.sh.
source "$(dirname "$0")/lib.bash"
if [ -z "${MCT_INSTALL_NETNS:-}" ]; then
  daemon_rig3  # D, $WORK/s (rig3, seed 1), CAL = $WORK/calibration.yaml: its ground truth
  "$MCTRACK" simulate --preset rig3 --seed 1 --frames 240 --no-images --corners exact \
    --out "$WORK/rec" >/dev/null
  export D CAL WORK_PARENT=$WORK
  MCT_INSTALL_NETNS=1 timeout 120 unshare -n bash "$0" "$MCTRACK" "$SRC" ||
    fail "network-namespace part failed (see above)"
  echo PASS
  exit 0
fi
W=$WORK_PARENT  # the outer run's work dir (this run's own $WORK stays empty)
ip link set lo up multicast on
ip route add 224.0.0.0/4 dev lo
SLOW=1
[ -z "${MCT_SANITIZER:-}" ] || SLOW=5
{
  echo "calibration: calibration.yaml"
  echo "lcm: {url: \"udpm://239.255.76.67:7667?ttl=0\"}"
  echo "cameras:"
  for c in cam0 cam1 cam2; do
    echo "  - {id: $c, backend: sim, params: {preset: rig3, fps: 30, preload_frames: 8, seed: 1}}"
  done
} >"$W/mctrackd.yaml"
cp "$CAL" "$W/v1.yaml"
# A relative --config from its own folder: the tool must resolve it through /proc/PID/cwd.
(cd "$W" && exec "$D" --config mctrackd.yaml) 2>"$W/log" &
PID=$!
trap 'kill -9 $PID 2>/dev/null || true; rm -rf "$WORK"' EXIT
for ((i = 0; i < 300 * SLOW; i++)); do
  grep -qs "ready: every camera streams" "$W/log" && break
  kill -0 $PID 2>/dev/null || fail "mctrackd died: $(tail -3 "$W/log")"
  sleep 0.1
done
grep -q "ready: every camera streams" "$W/log" || fail "mctrackd not ready: $(tail -3 "$W/log")"

t0=$(date +%s%N)
"$MCTRACK" recalibrate "$W/rec/detections.jsonl" --install --config "$W/mctrackd.yaml" \
  --no-held-out --reload-timeout $((10 * SLOW)) >"$W/inst.txt" 2>"$W/inst.err" ||
  fail "install with a running service: $(tail -3 "$W/inst.err") $(tail -3 "$W/inst.txt")"
ms=$(( ($(date +%s%N) - t0) / 1000000 ))
id=$(grep -o "installed $W/calibration.yaml (calibration [0-9a-f]\{16\}" "$W/inst.txt" | grep -o "[0-9a-f]\{16\}$")
[ -n "$id" ] || fail "no installed id: $(cat "$W/inst.txt")"
grep -q "asked mctrackd (pid $PID) to reload (SIGHUP)" "$W/inst.txt" || fail "not signalled: $(cat "$W/inst.txt")"
grep -q "mctrackd reports calibration $id (after" "$W/inst.txt" || fail "id not confirmed: $(tail -3 "$W/inst.txt")"
grep -q "calibration $id in use from the next frame set" "$W/log" || fail "the service log lacks $id"
echo "ok: installed $id, the service reports it ($(grep -o 'reports calibration .*' "$W/inst.txt")), $ms ms in all"

# Rollback: the previous file again, its id reported.
v1_id=$(python3 -c 'import sys
h = 1469598103934665603
for c in open(sys.argv[1], "rb").read(): h = ((h ^ c) * 1099511628211) % (1 << 64)
print("%016x" % h)' "$W/v1.yaml")
"$MCTRACK" rollback --config "$W/mctrackd.yaml" --reload-timeout $((10 * SLOW)) >"$W/rb.txt" 2>&1 ||
  fail "rollback: $(tail -3 "$W/rb.txt")"
cmp -s "$W/calibration.yaml" "$W/v1.yaml" || fail "rollback did not restore the file"
grep -q "mctrackd reports calibration $v1_id" "$W/rb.txt" || fail "rollback id $v1_id not confirmed: $(tail -3 "$W/rb.txt")"
echo "ok: rolled back, the service reports $v1_id"

# The signal reaches another process: the id does not come, exit 4, what runs is named.
sleep 60 &
other=$!  # SIGHUP ends it
rc=0
"$MCTRACK" rollback --config "$W/mctrackd.yaml" --pid $other --reload-timeout 2.5 >"$W/no.txt" 2>"$W/no.err" || rc=$?
[ $rc -eq 4 ] || fail "unconfirmed reload: exit $rc, want 4: $(cat "$W/no.err")"
tail -n 1 "$W/no.err" | grep -q "mctrack rollback: error: restored, but mctrackd did not report calibration $id within 2.5 s (it still runs $v1_id" ||
  fail "message: $(tail -1 "$W/no.err")"
grep -q "waiting for mctrackd to report calibration $id" "$W/no.err" || fail "no progress shown"
echo "ok: $(tail -n 1 "$W/no.err")"
kill -TERM $PID
wait $PID || fail "mctrackd exit after SIGTERM"
