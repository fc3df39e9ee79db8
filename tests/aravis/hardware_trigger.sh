# mctrackd's aravis backend in hardware-trigger mode against our fake GigE camera (in a fresh
# network namespace on 127.0.0.1), under the sd_notify harness (tests/systemd/notify_harness.py,
# WatchdogSec=2 as in the unit). The fake never fires Line0, so no frame arrives, which is
# legitimate (the trigger generator is off, the cell idle):
#  - READY=1 comes ("waits for its hardware trigger"), WATCHDOG=1 keeps coming and the status
#    says "1/1 cameras streaming ... cam0 waiting for trigger on Line0" for 4 s (4 stall
#    periods): no error / re-arm flapping on frame silence, no systemd restart;
#  - then the fake is killed: the control channel no longer answers, the camera goes to error
#    ("gone ... no answer on its control channel") within a few s and is re-armed in the
#    background, while the status (STATUS= about 1/s) and the watchdog go on;
#  - SIGTERM at the end, while the gone camera's re-arm blocks inside Aravis: STOPPING=1 and
#    exit 0 within 2 s (the stop abandons the re-arm; it took 3-7 s, over TimeoutStopSec=5);
#  - the FrameStart trigger registers written are read back from the fake at its exit
#    (TriggerMode=On, TriggerSource=Line0, TriggerActivation=RisingEdge).
# Usage (ctest aravis.hardware_trigger): hardware_trigger.sh MCTRACK SRC.
source "$2/tests/cli/lib.bash"
D=${MCT_BUILD_DIR:?}/daemon/mctrackd
FAKE=$MCT_BUILD_DIR/tests/aravis/mct_fake_gige
[ -x "$D" ] && [ -x "$FAKE" ] || fail "mctrackd or mct_fake_gige not built"
"$MCTRACK" simulate --preset paper-r0.9 --seed 1 --frames 1 --no-images --corners exact \
  --out "$WORK/s" >/dev/null
cat > "$WORK/mctrackd.yaml" <<YAML
calibration: $WORK/s/gt/calibration.yaml
lcm: {url: "memq://"}
cameras:
  - id: cam0
    backend: aravis
    params: {device: 127.0.0.1, trigger: hardware, trigger_source: Line0,
             trigger_activation: RisingEdge, fps: 30}
YAML
IDLE_S=4  # no pulses, camera there: several 1 s stall periods
GONE_S=9  # after the kill: error seen, background re-arms, status and watchdog going on
export D FAKE WORK SRC IDLE_S GONE_S
timeout 90 unshare -n bash -c '
  set -euo pipefail
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
  "$FAKE" --iface 127.0.0.1 --ready "$WORK/ready" 2>"$WORK/fake.log" &
  cam=$!
  for _ in $(seq 100); do [ -f "$WORK/ready" ] && break; sleep 0.05; done
  (  # the killer: IDLE_S after READY=1 (the harness logs the daemon to $WORK/log)
    for _ in $(seq 600); do grep -q "ready:" "$WORK/log" 2>/dev/null && break; sleep 0.05; done
    sleep "$IDLE_S".2
    kill $cam
  ) &
  killer=$!
  rc=0
  python3 "$SRC/tests/systemd/notify_harness.py" --watchdog-sec 2 --main-pid-only \
    --log "$WORK/log" --record "$WORK/notify.jsonl" \
    --plan ready:30 healthy:$IDLE_S healthy:$GONE_S term:2 -- "$D" --config "$WORK/mctrackd.yaml" \
    >"$WORK/harness.out" 2>&1 || rc=$?
  wait $killer || true
  kill $cam 2>/dev/null || true
  wait $cam || true
  exit $rc
' || fail "hardware-trigger run: $(grep FAIL "$WORK/harness.out"; tail -5 "$WORK/log")"
cat "$WORK/harness.out"
# Shown, not required: whether the SIGTERM found the re-arm inside Aravis (it nearly always does:
# a gone camera's re-arm takes 5-9 s and the next starts 2 s after the last began).
grep -o "the cameras' stop .* abandoned" "$WORK/log" || echo "(no camera call was abandoned)"
grep -q "FrameStart TriggerMode=On TriggerSource=Line0 TriggerActivation=RisingEdge" \
  "$WORK/fake.log" || fail "trigger registers not as written: $(tail -1 "$WORK/fake.log")"
grep -q "ready: every camera streams and waits for its hardware trigger" "$WORK/log" ||
  fail "no READY for a camera waiting for its trigger"
grep -q "camera 'cam0': waiting for trigger on Line0: no frame for" "$WORK/log" ||
  fail "no 'waiting for trigger' notice"
gone="cam0: camera 'cam0': Aravis device '127.0.0.1' gone: .*no answer on its control channel"
grep -q "$gone.*re-arming" "$WORK/log" ||
  fail "the killed camera was not seen gone: $(grep cam0 "$WORK/log" | tail -3)"
grep -q "cam0: 0 frames," "$WORK/log" || fail "frames arrived without a trigger: $(grep cam0: "$WORK/log")"
# From the STATUS= texts: waiting (streaming) until the kill, never an error before it, and the
# error within 8 s of it (the kill is IDLE_S + 0.2 s after READY=1).
python3 - "$WORK/notify.jsonl" "$IDLE_S" <<'PY' || fail "status before / after the kill (above)"
import json, sys
msgs = [json.loads(l) for l in open(sys.argv[1])]
idle = float(sys.argv[2])
ready = min(m["t"] for m in msgs if "READY=1" in m["fields"])
status = [(m["t"], f[7:]) for m in msgs for f in m["fields"] if f.startswith("STATUS=")]
kill = ready + idle + 0.2
before = [s for t, s in status if ready <= t < kill - 0.3]
after = [(t, s) for t, s in status if t >= kill]
print("READY=1 at %.2f s; %d status texts before the kill, e.g.: %s" % (
    ready, len(before), before[-1] if before else None))
assert len(before) >= idle - 1, "status texts before the kill: %d" % len(before)
for s in before:
    assert "1/1 cameras streaming" in s and "cam0 waiting for trigger on Line0" in s, s
err = [t for t, s in after if "0/1 cameras streaming" in s]
assert err, "the status never showed cam0 not streaming after the kill"
print("status shows cam0 down %.2f s after the kill" % (err[0] - kill))
assert err[0] - kill <= 8.0, "cam0 seen down %.2f s after the kill" % (err[0] - kill)
PY
echo "PASS: $(tail -1 "$WORK/fake.log")"
