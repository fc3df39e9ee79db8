# mctrackd replaying a recording with one corrupt image (a truncated PNG in the middle of cam1):
# that frame is skipped, named once in the log and counted in the stop summary, and the replay
# goes on to the end (it used to put the camera in error, and each re-arm restarted it at frame 0
# into the same image, forever). The daemon publishes on LCM: private network namespace.
source "$(dirname "$0")/lib.bash"
D=${MCT_BUILD_DIR:?}/daemon/mctrackd
[ -x "$D" ] || fail "mctrackd not built: $D"
N=30
"$MCTRACK" simulate --preset rig3 --seed 3 --frames $N --out "$WORK/s" >/dev/null 2>&1
bad=$WORK/s/images/1/15.png
truncate -s $(($(stat -c %s "$bad") / 2)) "$bad"
replay_config "$WORK/s" > "$WORK/replay.yaml"
export D WORK
timeout 120 unshare -n bash -c '
  set -euo pipefail
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
  "$D" --config "$WORK/replay.yaml" 2>"$WORK/log"
' || fail "replay run failed: $(tail -3 "$WORK/log")"
grep -q "replay finished: stopping" "$WORK/log" || fail "daemon did not reach the end: $(tail -3 "$WORK/log")"
[ "$(grep -c "1/15.png" "$WORK/log")" = 1 ] || fail "the bad image is not named exactly once: $(grep 15.png "$WORK/log")"
grep "1/15.png" "$WORK/log" | grep -q "frame skipped" || fail "no skip notice: $(grep 15.png "$WORK/log")"
grep -q "cam1: 1 recorded frames skipped" "$WORK/log" || fail "no skip count: $(grep -i skipped "$WORK/log")"
grep -q "re-arming" "$WORK/log" && fail "the camera was re-armed: $(grep re-arming "$WORK/log")"
grep -q "stopped after .*: $N frame sets" "$WORK/log" ||
  fail "expected $N frame sets: $(grep 'stopped after' "$WORK/log")"
echo PASS
