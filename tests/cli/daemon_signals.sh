# mctrackd lifecycle on the sim backend (memq:// LCM, no packets): config errors exit 1 with one
# line naming the key, SIGTERM stops within 1 s with exit 0, SIGHUP reloads a good calibration
# and rejects a bad one while the old one keeps tracking, a silent camera is re-armed while
# the other cameras keep tracking.
# Under a sanitizer (MCT_SANITIZER set by the CI stage, code several times slower) the cameras run
# at MCT_DAEMON_FPS (default 10 Hz), waits and the SIGTERM limit are SLOW times longer, and the
# tracker-stall check (a real-time figure: predictions late by 5 frame periods) is skipped.
source "$(dirname "$0")/lib.bash"
SLOW=1
FPS=30
if [ -n "${MCT_SANITIZER:-}" ]; then
  SLOW=5
  FPS=${MCT_DAEMON_FPS:-10}
fi
daemon_rig3
write_config() {  # $1 = file, $2 = extra yaml appended
  {
    echo "calibration: $CAL"
    echo 'lcm: {url: "memq://"}'
    echo "cameras:"
    for c in cam0 cam1 cam2; do
      echo "  - {id: $c, backend: sim, params: {preset: rig3, fps: $FPS, preload_frames: 8, seed: 1}}"
    done
    printf '%s\n' "${2:-}"
  } > "$1"
}
daemon_fail() {  # daemon_fail "substring" config: exit 1, last stderr line names it
  local want=$1 rc=0 err
  err=$("$D" --config "$2" 2>&1 >/dev/null) || rc=$?
  [ "$rc" -eq 1 ] || fail "expected exit 1 for $2, got $rc: $err"
  local last; last=$(printf '%s\n' "$err" | tail -n 1)
  in_text "$last" -qE '^mctrackd: error: ' || fail "unclear error: $last"
  in_text "$last" -qF -- "$want" || fail "error lacks '$want': $last"
  echo "ok: $last"
}
# --- Bad configs: nothing starts, one clear line.
write_config "$WORK/unknown.yaml" "trackr: {loss: huber}"
daemon_fail "trackr" "$WORK/unknown.yaml"
write_config "$WORK/badcam.yaml" ""
sed -i 's/id: cam2/id: cam9/' "$WORK/badcam.yaml"
daemon_fail "cam9" "$WORK/badcam.yaml"
write_config "$WORK/nocal.yaml" ""
sed -i "s|^calibration: .*|calibration: $WORK/missing.yaml|" "$WORK/nocal.yaml"
daemon_fail "missing.yaml" "$WORK/nocal.yaml"
write_config "$WORK/badurl.yaml" ""
sed -i 's|memq://|udpm://999.1.1.1:7667|' "$WORK/badurl.yaml"
daemon_fail "lcm.url" "$WORK/badurl.yaml"
rc=0; "$D" --bogus 2>/dev/null || rc=$?; [ $rc -eq 2 ] || fail "usage error exit $rc"
write_config "$WORK/good.yaml" ""
"$D" --check-config "$WORK/good.yaml" | grep "OK: 3 cameras, 1 objects" >/dev/null || fail "--check-config"

# --- Run, wait for READY in the log.
wait_log() {  # wait_log "pattern" seconds
  local i
  for ((i = 0; i < $2 * 10 * SLOW; i++)); do
    grep -q -- "$1" "$WORK/log" && return 0
    kill -0 "$PID" 2>/dev/null || fail "mctrackd died waiting for '$1': $(tail -5 "$WORK/log")"
    sleep 0.1
  done
  fail "no '$1' in the log after $2 s: $(tail -5 "$WORK/log")"
}
sets_now() { grep -c "status: tracking 1/1 objects" "$WORK/log" || true; }
# tracks_on N TENTHS: a tracking status line beyond the N counted comes within TENTHS / 10 s
# (polled: what a fixed sleep of that long checked, without waiting out the rest).
tracks_on() {
  local i
  for ((i = 0; i < $2; i++)); do
    [ "$(sets_now)" -gt "$1" ] && return 0
    sleep 0.1
  done
  [ "$(sets_now)" -gt "$1" ]
}
MCTRACKD_TEST_SIM_STOP_CAMERA=2:40 "$D" --config "$WORK/good.yaml" --log-level debug 2>"$WORK/log" &
PID=$!
trap 'kill -9 $PID 2>/dev/null || true; [ -n "${KEEP_WORK:-}" ] || rm -rf "$WORK"' EXIT
wait_log "ready: every camera streams" 30
wait_log "status: tracking 1/1 objects; 3/3 cameras" 10
first_id=$(grep -o "calibration [0-9a-f]\{16\}" "$WORK/log" | head -1 | cut -d' ' -f2)
# Camera 2 goes silent after 40 frames: the watchdog puts it in error, it is re-armed, and the
# object keeps being tracked by the other two meanwhile.
wait_log "cam2: .*no frame" 15
wait_log "cam2: .*re-arming" 5
tracks_on "$(sets_now)" 20 || fail "tracking stopped with cam2 down"
grep -q "status: tracking 1/1 objects; 2/3 cameras" "$WORK/log" || fail "status never showed 2/3 cameras"
# SIGHUP with a broken calibration: rejected, the old calibration keeps running.
cp "$CAL" "$WORK/cal.good"
echo "cameras: [oops" > "$CAL"
kill -HUP $PID
wait_log "reload rejected, calibration $first_id keeps running" 5
tracks_on "$(sets_now)" 15 || fail "tracking stopped after a bad reload"
# A second object re-using the first one's markers (no objects list: a reload tracks every
# object of the file): rejected, a marker on two objects would make its detections ambiguous.
python3 - "$WORK/cal.good" "$CAL" <<'PY'
import copy, sys, yaml
c = yaml.safe_load(open(sys.argv[1]))
twin = copy.deepcopy(c["objects"][0])
twin["id"] = "twin"
c["objects"].append(twin)
yaml.safe_dump(c, open(sys.argv[2], "w"))
PY
kill -HUP $PID
wait_log "reload rejected, calibration $first_id keeps running: .*is on both objects" 5
# SIGHUP with a good (changed) calibration: taken from the next frame set on. The change is
# cam0's response (as `recalibrate` writes it from `detect --response-gamma`): the config does
# not set one, so cam0's detector follows the calibration.
python3 - "$WORK/cal.good" "$CAL" <<'PY'
import sys, yaml
c = yaml.safe_load(open(sys.argv[1]))
c["cameras"][0]["response_gamma"] = 2.2
yaml.safe_dump(c, open(sys.argv[2], "w"))
PY
kill -HUP $PID
wait_log "in use from the next frame set" 5
wait_log "cam0: corner estimator response gamma 1 -> 2.2 (the calibration's)" 5
grep -q "cam[12]: corner estimator response gamma" "$WORK/log" && fail "cam1/cam2 changed response"
new_id=$(grep -o "calibration [0-9a-f]\{16\} in use" "$WORK/log" | tail -1 | cut -d' ' -f2)
[ "$new_id" != "$first_id" ] || fail "calibration id did not change"
# Tracking on it within 1.5 s (polled).
for ((i = 0; i < 15; i++)); do
  grep -q "status: tracking 1/1 objects.*calibration ${new_id:0:8}" "$WORK/log" && break
  sleep 0.1
done
tail -3 "$WORK/log" | grep -q "tracking 1/1 objects.*calibration ${new_id:0:8}" ||
  grep -q "status: tracking 1/1 objects.*calibration ${new_id:0:8}" "$WORK/log" || fail "new calibration not tracking"
# Two more good reloads (back to the first file, then cam0's response again): a reload changes
# the calibration, not the scene, so the cameras search where the previous calibration's tracker
# predicted the markers, never the full frame on every camera at once (a 100-200 ms stall of
# all cameras, partial frame sets, docs/benchmarks.md). Each reload used to add >= 1 full frame
# per camera: with 3 reloads cam1 (never re-armed) would have searched >= 4, the start's 1-2 now.
for f in "$WORK/cal.good" "$WORK/cal.gamma"; do
  [ "$f" = "$WORK/cal.good" ] && cp "$CAL" "$WORK/cal.gamma"
  cp "$f" "$CAL"
  n=$(grep -c "in use from the next frame set" "$WORK/log")
  kill -HUP $PID
  for ((i = 0; i < 50 * SLOW; i++)); do
    [ "$(grep -c "in use from the next frame set" "$WORK/log")" -gt "$n" ] && break
    sleep 0.1
  done
  [ "$(grep -c "in use from the next frame set" "$WORK/log")" -gt "$n" ] || fail "reload of $f not in use"
  tracks_on "$(sets_now)" 15 || fail "tracking stopped after the reload of $f"
done
# SIGTERM: clean exit 0 within 1 s.
t0=$(date +%s%N)
kill -TERM $PID
rc=0; wait $PID || rc=$?
ms=$(( ($(date +%s%N) - t0) / 1000000 ))
[ $rc -eq 0 ] || fail "exit $rc after SIGTERM: $(tail -3 "$WORK/log")"
[ $ms -le $((1000 * SLOW)) ] || fail "SIGTERM took $ms ms"
grep -q "stopped after" "$WORK/log" || fail "no stop summary"
echo "SIGTERM -> exit 0 in $ms ms"
if [ -z "${MCT_SANITIZER:-}" ]; then  # the start's full frames: >= 3 only when far behind
  grep "cam1: .* frames," "$WORK/log" >"$WORK/cam1.summary"
  python3 "$SRC/tests/cli/stop_summary.py" "$WORK/cam1.summary" 1 "inline <= 3" ||
    fail "a reload made the cameras search the full frame (see above)"
fi

# The tracker stalls once for 180 ms (5.4 frame periods): the cameras' predictions go late. They
# must still be searched as (grown) regions, not as full frames on the latency path (which
# overloaded the machine at high rates).
MCTRACKD_TEST_STALL=1.5:180 "$D" --config "$WORK/good.yaml" --run-for 3 2>"$WORK/stall.log" ||
  fail "mctrackd with a tracker stall: $(tail -3 "$WORK/stall.log")"
grep -q "MCTRACKD_TEST_STALL: the tracker thread stalls" "$WORK/stall.log" || fail "no stall injected"
if [ -z "${MCT_SANITIZER:-}" ]; then
  python3 "$SRC/tests/cli/stop_summary.py" "$WORK/stall.log" 3 "late >= 2 and inline <= 3" ||
    fail "late predictions not searched as regions (see above)"
fi
# `threads`: without it the three cameras detect concurrently (the frames of a set arrive
# together); with `threads: 1` one at a time, and every frame still detected.
grep -qE "at most [2-9] detections ran at once \(threads: no cap\)" "$WORK/stall.log" ||
  fail "no concurrent detections without a cap: $(grep 'stopped after' "$WORK/stall.log")"
write_config "$WORK/one.yaml" "threads: 1"
"$D" --config "$WORK/one.yaml" --run-for 2 2>"$WORK/one.log" ||
  fail "mctrackd with threads: 1: $(tail -3 "$WORK/one.log")"
grep -qE "at most 1 detections ran at once \(threads: 1\)" "$WORK/one.log" ||
  fail "threads: 1 not honoured: $(grep 'stopped after' "$WORK/one.log")"
python3 "$SRC/tests/cli/stop_summary.py" "$WORK/one.log" 3 "frames * 30 >= 45 * $FPS" ||
  fail "threads: 1 lost frames (see above)"
echo PASS
