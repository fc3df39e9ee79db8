# mctrackd on the replay backend: a recorded session in layout A (here rendered by the
# simulator) played as fast as possible — nothing dropped — tracked and published; the daemon
# stops by itself at the end of the recording; `mctrack listen` receives every frame set's pose
# and they match the ground truth.
source "$(dirname "$0")/lib.bash"
D=${MCT_BUILD_DIR:?}/daemon/mctrackd
[ -x "$D" ] || fail "mctrackd not built: $D"
N=40
"$MCTRACK" simulate --preset rig3 --seed 3 --frames $N --out "$WORK/s" >/dev/null 2>&1
replay_config "$WORK/s" > "$WORK/replay.yaml"
export D MCTRACK WORK N
timeout 120 unshare -n bash -c '
  set -euo pipefail
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
  "$MCTRACK" listen --duration 60 --count $N --csv "$WORK/poses.csv" >"$WORK/listen.out" &
  l=$!
  sleep 0.5
  "$D" --config "$WORK/replay.yaml" 2>"$WORK/log"
  wait $l
' || fail "replay run failed: $(tail -3 "$WORK/log")"
grep -q "replay finished: stopping" "$WORK/log" || fail "daemon did not stop at the end: $(tail -3 "$WORK/log")"
grep -q "stopped after .*: $N frame sets (0 incomplete" "$WORK/log" ||
  fail "expected $N complete frame sets: $(grep 'stopped after' "$WORK/log")"
[ "$(tail -n +2 "$WORK/poses.csv" | wc -l)" -eq $N ] || fail "listen got $(tail -n +2 "$WORK/poses.csv" | wc -l) poses"
python3 "$SRC/tests/lcm/compare_trajectory.py" "$WORK/poses.csv" "$WORK/s/gt/trajectory.csv" \
  --max-median-mm 1.0 --max-median-deg 0.3 --min-poses $((N - 2)) --json "$WORK/cmp.json" ||
  fail "replayed poses do not match the ground truth"
echo PASS
