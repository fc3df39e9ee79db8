# mctrackd's aravis backend in hardware-trigger mode against our fake GigE camera (in a fresh
# network namespace on 127.0.0.1): the FrameStart trigger registers it wrote are read back from
# the fake at its exit (TriggerMode=On, TriggerSource=Line0, TriggerActivation=RisingEdge); the
# fake never fires Line0, so no frame arrives.
# Usage (ctest aravis.hardware_trigger): hardware_trigger.sh MCTRACK SRC.
source "$2/tests/cli/lib.bash"
D=${MCT_BUILD_DIR:?}/daemon/mctrackd
FAKE=$MCT_BUILD_DIR/tests/aravis/mct_fake_gige
[ -x "$D" ] && [ -x "$FAKE" ] || fail "mctrackd or mct_fake_gige not built"
"$MCTRACK" simulate --preset paper-r0.9 --seed 1 --frames 1 --no-images --corners exact \
  --out "$WORK/s" >/dev/null
cat > "$WORK/mctrackd.yaml" <<YAML
calibration: $WORK/s/gt/calibration.yaml
cameras:
  - id: cam0
    backend: aravis
    params: {device: 127.0.0.1, trigger: hardware, trigger_source: Line0,
             trigger_activation: RisingEdge, fps: 30}
YAML
export D FAKE WORK
timeout 60 unshare -n bash -c '
  set -euo pipefail
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
  "$FAKE" --iface 127.0.0.1 --ready "$WORK/ready" 2>"$WORK/fake.log" &
  cam=$!
  for _ in $(seq 100); do [ -f "$WORK/ready" ] && break; sleep 0.05; done
  rc=0; "$D" --config "$WORK/mctrackd.yaml" --run-for 2 2>"$WORK/log" || rc=$?
  kill $cam; wait $cam || true
  exit $rc
' || fail "mctrackd failed in hardware-trigger mode: $(tail -3 "$WORK/log")"
grep -q "FrameStart TriggerMode=On TriggerSource=Line0 TriggerActivation=RisingEdge" \
  "$WORK/fake.log" || fail "trigger registers not as written: $(tail -1 "$WORK/fake.log")"
grep -q "cam0: 0 frames," "$WORK/log" || fail "frames arrived without a trigger: $(grep cam0: "$WORK/log")"
echo "PASS: $(tail -1 "$WORK/fake.log")"
