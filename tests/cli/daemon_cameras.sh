# mctrackd with the v4l2 and libcamera backends on a machine without such cameras (memq:// LCM,
# no packets): every example config of config/examples passes --check-config (which needs no
# device), a sim skew without `trigger: freerun` is refused, and a start
# fails at once with one line naming the camera and the device (a missing node; an unknown
# libcamera camera, listing the cameras present).
source "$(dirname "$0")/lib.bash"
D=${MCT_BUILD_DIR:?}/daemon/mctrackd
[ -x "$D" ] || fail "mctrackd not built: $D"
SRC=$2
cp "$SRC/tests/data/config/calibration_good.yaml" "$WORK/calibration.yaml"
# The examples against the simulated paper rig's calibration (cam0..cam4: aravis.yaml names
# four cameras, sim.yaml the preset's cam0 and cam1).
mkdir -p "$WORK/ex/recording"  # replay.yaml's session folder (--check-config: it must exist)
"$MCTRACK" simulate --preset paper-r0.9 --seed 1 --frames 2 --no-images --out "$WORK/s" >/dev/null
cp "$WORK/s/gt/calibration.yaml" "$WORK/ex/calibration.yaml"
n=0
for f in "$SRC"/config/examples/*.yaml; do  # one per backend: sim, replay, aravis, v4l2, libcamera
  b=$(basename "$f" .yaml)
  cp "$f" "$WORK/ex/$b.yaml"
  out=$("$D" --check-config "$WORK/ex/$b.yaml") || fail "--check-config $b: $out"
  case "$out" in *": OK: "*) ;; *) fail "--check-config $b: $out" ;; esac
  echo "$b: $out"
  n=$((n + 1))
done
[ "$n" -ge 5 ] || fail "expected an example config per backend (5), found $n"
# A skew without free-running sim cameras is refused, naming the key.
sed 's/trigger: freerun, //' "$WORK/ex/sim.yaml" > "$WORK/ex/sim_bad.yaml"
out=$("$D" --check-config "$WORK/ex/sim_bad.yaml" 2>&1) && fail "--check-config accepted sim_bad.yaml"
case "$out" in *"params.trigger: time_offset_ms and rate_ppm need trigger: freerun"*) ;;
  *) fail "--check-config sim_bad: $out" ;; esac
# start_fails "last stderr line" CONFIG: mctrackd exits non-zero within 20 s with that line.
start_fails() {
  local err rc=0
  err=$(timeout 20 "$D" --config "$2" --run-for 2 2>&1 >/dev/null) || rc=$?
  [ "$rc" -ne 0 ] && [ "$rc" -ne 124 ] || fail "mctrackd --config $2: exit $rc, expected an error"
  printf '%s\n' "$err" | tail -n 1 | grep -qF -- "$1" || fail "last stderr line lacks '$1': $err"
  echo "ok (exit $rc): $(printf '%s\n' "$err" | tail -n 1)"
}
v4l2_config() {  # $1 = device node
  printf 'calibration: calibration.yaml\nlcm: {url: "memq://"}\ncameras:\n  - {id: cam0, backend: v4l2, params: {device: %s}}\n' "$1"
}
v4l2_config /dev/video97 > "$WORK/missing.yaml"
start_fails "mctrackd: error: camera 'cam0': /dev/video97: cannot open: No such file or directory" \
  "$WORK/missing.yaml"
printf 'calibration: calibration.yaml\nlcm: {url: "memq://"}\ncameras:\n  - {id: cam0, backend: libcamera, params: {camera: nosuch}}\n' > "$WORK/lc.yaml"
# An mctrackd built without libcamera-dev says so instead (capture/libcamera is optional).
if "$D" --config "$WORK/lc.yaml" --run-for 1 2>&1 | grep -F "built without libcamera" >/dev/null; then
  echo "daemon_cameras: this mctrackd has no libcamera backend; its start error is checked"
else
  start_fails "mctrackd: error: camera 'cam0': libcamera camera 'nosuch': not found (available cameras: " \
    "$WORK/lc.yaml"
fi
echo "daemon_cameras: OK"
