# mctrackd's aravis backend against Debian's own fake GigE Vision camera program
# (arv-fake-gv-camera-0.8 of aravis-tools: another program than our mct_fake_gige), free-running
# at 30 Hz in a fresh network namespace: the camera is found by its serial through discovery and
# streams at its rate (its default ramp image holds no marker: no pose is expected); an unknown
# serial is refused at start naming the camera and what was found.
# Usage (ctest aravis.stock_fake): stock_fake.sh MCTRACK SRC.
source "$2/tests/cli/lib.bash"
D=${MCT_BUILD_DIR:?}/daemon/mctrackd
STOCK=$(command -v arv-fake-gv-camera-0.8) || fail "arv-fake-gv-camera-0.8 missing (tools/setup installs aravis-tools)"
"$MCTRACK" simulate --preset paper-r0.9 --seed 1 --frames 1 --no-images --corners exact \
  --out "$WORK/s" >/dev/null
RUN_S=4
FPS=30
cat > "$WORK/mctrackd.yaml" <<YAML
calibration: $WORK/s/gt/calibration.yaml
cameras:
  - {id: cam0, backend: aravis, params: {serial: GV01, trigger: freerun, fps: $FPS}}
YAML
export D STOCK WORK RUN_S
timeout 60 unshare -n bash -c '
  set -euo pipefail
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
  "$STOCK" -i 127.0.0.1 -s GV01 2>"$WORK/stock.log" &
  cam=$!
  sleep 1
  # An unknown serial stops the start with one error naming the camera.
  sed "s/serial: GV01/serial: NOPE/" "$WORK/mctrackd.yaml" > "$WORK/bad.yaml"
  if "$D" --config "$WORK/bad.yaml" --run-for 1 2>"$WORK/bad.log"; then
    echo "FAIL: mctrackd started with an unknown serial" >&2; exit 1
  fi
  grep -q "camera .cam0.: no Aravis device with serial .NOPE. (found: GV01)" "$WORK/bad.log" ||
    { echo "FAIL: unclear error: $(tail -1 "$WORK/bad.log")" >&2; exit 1; }
  rc=0; "$D" --config "$WORK/mctrackd.yaml" --run-for "$RUN_S" 2>"$WORK/log" || rc=$?
  kill $cam; wait $cam || true
  exit $rc
' || fail "mctrackd failed against arv-fake-gv-camera-0.8: $(tail -3 "$WORK/log")"
grep -E "cam0:" "$WORK/log" | cut -c1-160
frames=$(sed -n "s/.*cam0: \([0-9]*\) frames,.*/\1/p" "$WORK/log")
[ "${frames:-0}" -ge $((RUN_S * FPS * 70 / 100)) ] || fail "cam0 delivered ${frames:-0} frames in $RUN_S s at $FPS Hz"
echo "PASS ($frames frames in $RUN_S s at $FPS Hz)"
