# End to end over GigE Vision, nothing leaves the machine: N of our fake cameras (mct_fake_gige,
# libaravis's fake GVCP/GVSP stack serving the simulated rig's rendered images, one camera each),
# each in its own network namespace joined to mctrackd's namespace by a veth pair (10.77.k.1 <->
# 10.77.k.2); mctrackd with the aravis backend, software trigger at FPS Hz; a Python LCM
# subscriber (PyPI lcm) records the poses, which must match the scene's ground truth. The scene
# moves: the fakes play MCT_ARAVIS_SCENE_FRAMES (30) rendered frames back and forth on the
# trigger grid (mct_fake_gige --scene-fps), so the pose stamped k / FPS must be the frame of
# instant k, which a camera grouped into the wrong set would spoil. Then one fake is killed mid-run: the others keep
# the poses coming at the full rate without a gap > 0.5 s, the lost camera's LCM status goes to
# ERROR; it is restarted and must be back in the fused poses within 2 s (check_kill.py, from what
# the subscriber received).
# Camera 2 drops 0.05 % of its packets: its incomplete frames are counted, poses go on.
# Usage (ctest aravis.e2e): e2e.sh MCTRACK SRC; env MCT_ARAVIS_CAMERAS (default 4), MCT_ARAVIS_FPS.
source "$2/tests/cli/lib.bash"
D=${MCT_BUILD_DIR:?}/daemon/mctrackd
FAKE=$MCT_BUILD_DIR/tests/aravis/mct_fake_gige
GEN=$MCT_BUILD_DIR/lcmtypes/python
[ -x "$D" ] && [ -x "$FAKE" ] || fail "mctrackd or mct_fake_gige not built"
lcm_venv
N=${MCT_ARAVIS_CAMERAS:-4}
FPS=${MCT_ARAVIS_FPS:-60}
RUN_S=${MCT_ARAVIS_SECONDS:-14}
KILL_AT=4      # s after start: camera 1's fake is killed ...
RESTART_AT=8   # ... and started again
RIG_FRAMES=${MCT_ARAVIS_SCENE_FRAMES:-30}
SCENE_FPS=$FPS
source "$SRC/tests/aravis/fakes.bash"
aravis_rig "$N" "$FPS"
export PY D GEN WORK RUN_S SRC FAKE N KILL_AT RESTART_AT SCENE_FPS
timeout 120 unshare -n bash -c '
  set -euo pipefail
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
  source "$SRC/tests/aravis/fakes.bash"
  LOST=(0 0 0.0005)  # camera 2 loses 0.05 % of its packets (220 a frame: ~10 % of its frames)
  for k in $(seq 0 $((N - 1))); do start_fake $k "${LOST[$k]:-0}"; done
  "$PY" "$SRC/tests/lcm/pose_recorder.py" --types "$GEN" --csv "$WORK/poses.csv" \
    --timeout $((RUN_S + 30)) --ready "$WORK/ready" --status-csv "$WORK/status.csv" &
  rec=$!
  for _ in $(seq 100); do [ -f "$WORK/ready" ] && break; sleep 0.1; done
  [ -f "$WORK/ready" ] || { echo "FAIL: python subscriber did not start" >&2; exit 1; }
  "$D" --config "$WORK/mctrackd.yaml" --run-for "$RUN_S" 2>"$WORK/log" &
  d=$!
  sleep $KILL_AT
  kill ${FAKE_PID[1]}; wait ${FAKE_PID[1]} || true
  date +%s.%N > "$WORK/killed"
  sleep $((RESTART_AT - KILL_AT))
  start_fake 1
  date +%s.%N > "$WORK/restarted"  # the fake answers from here on (start_fake waited for it)
  rc=0; wait $d || rc=$?
  sleep 0.5; kill -INT $rec; wait $rec || true
  for k in $(seq 0 $((N - 1))); do kill ${FAKE_PID[$k]} 2>/dev/null || true; done
  wait
  exit $rc
' || fail "mctrackd, a fake camera or the subscriber failed: $(tail -5 "$WORK/log" 2>/dev/null)"
grep -E "stopped after|cam[0-9]:|re-arm" "$WORK/log" || true
"$PY" "$SRC/tests/lcm/compare_trajectory.py" "$WORK/poses.csv" "$WORK/s/gt/trajectory.csv" \
  --period-frames "$RIG_FRAMES" --scene-period-ns $((1000000000 / FPS)) \
  --max-median-mm 0.5 --max-median-deg 0.2 \
  --min-poses $((RUN_S * FPS * 80 / 100)) --json "$WORK/cmp.json" ||
  fail "tracked poses do not match the ground truth or came too slowly"
"$PY" "$SRC/tests/aravis/check_kill.py" "$WORK/poses.csv" "$WORK/status.csv" --camera cam1 \
  --cameras "$N" --fps "$FPS" --killed "$(cat "$WORK/killed")" \
  --restarted "$(cat "$WORK/restarted")" || fail "camera kill / restart not handled (above)"
# The killed camera: its source went to error (logged with the reason when re-armed) ...
grep -q "cam1: camera 'cam1': .*re-arming" "$WORK/log" || fail "cam1's loss was not seen"
# Camera 2's lost packets: incomplete frames counted as lost (the fake cannot resend), no error.
lost2=$(sed -n "s/.*cam2: .*lost by the camera link \([0-9]*\)).*/\1/p" "$WORK/log")
[ "${lost2:-0}" -gt 0 ] || fail "cam2's lost packets were not counted as lost frames"
grep -q "cam2: camera 'cam2'" "$WORK/log" && fail "cam2 went to error for lost packets"
echo "ok: cam2 lost $lost2 frames to lost packets"
echo PASS
