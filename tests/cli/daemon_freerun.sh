# Free-running cameras in mctrackd (docs/cameras.md, "Synchronisation"): two sim cameras on
# their own clocks, cam1 exposing 8 ms after cam0 (sim `trigger: freerun`, `time_offset_ms`).
# Frame sets group by nearest time stamps, the set's time is the mean of its frames', so the
# status line and the MCTRACK_SYNC messages (mctrack.camera_sync_t, decoded from an LCM log file
# with the PyPI lcm package) show the per-camera skews -4.0 / +4.0 ms, and frame sets keep the
# full rate. file:// LCM (no packets); ~5 s.
source "$(dirname "$0")/lib.bash"
daemon_lcm_python
K=10  # preloaded frames per camera (each at its own offset)
"$MCTRACK" simulate --preset paper-r0.9 --seed 1 --frames $K --no-images --corners exact \
  --out "$WORK/s" >/dev/null
{
  echo "calibration: $WORK/s/gt/calibration.yaml"
  echo "lcm: {url: \"file://$WORK/out.lcm?mode=w\"}"
  echo "log_level: debug"
  echo "frame_sets: {tolerance_fraction: 0.4}"
  echo "cameras:"
  for c in "cam0 0" "cam1 8"; do
    set -- $c
    echo "  - {id: $1, backend: sim, params: {preset: paper-r0.9, fps: 30, preload_frames: $K, seed: 1, trigger: freerun, time_offset_ms: $2}}"
  done
} > "$WORK/mctrackd.yaml"
timeout 60 "$D" --config "$WORK/mctrackd.yaml" --run-for 3.5 2>"$WORK/log" ||
  fail "mctrackd failed: $(tail -5 "$WORK/log")"
grep -F "status: " "$WORK/log" | tail -n 2
# The status line of a full second: both skews as set, sets at ~30/s (one per frame pair).
line=$(grep -F "status: " "$WORK/log" | tail -n 1)
# Mean skews: -4.0 / +4.0 (only sets with both cameras count: a camera alone has skew 0).
in_text "$line" -qF "skew ms (free-running) cam0 -4.0 cam1 +4.0" ||
  fail "status line lacks the skews cam0 -4.0 cam1 +4.0: $line"
rate=$(printf '%s' "$line" | sed -n 's/.* \([0-9.]*\) frame sets\/s.*/\1/p')
# Under a sanitizer (MCT_SANITIZER, code several times slower) only the skews are asserted.
MIN_RATE=25 MIN_SETS=25
if [ -n "${MCT_SANITIZER:-}" ]; then MIN_RATE=1 MIN_SETS=1; fi
python3 -c "import sys; r = float('$rate'); sys.exit(0 if $MIN_RATE <= r <= 35 else 1)" ||
  fail "frame sets at $rate/s, expected ~30 (one per frame pair)"
# The sync messages: nearest grouping, both cameras in ~30 sets/s, mean and largest skews
# exactly -4 / +4 ms (the stamps are exact grid instants).
"$PY" - "$GEN" "$WORK/out.lcm" "$MIN_SETS" <<'PY' || fail "MCTRACK_SYNC messages wrong (above)"
import sys
sys.path.insert(0, sys.argv[1])
import lcm
from mctrack import camera_sync_t
msgs = [camera_sync_t.decode(e.data) for e in lcm.EventLog(sys.argv[2], "r") if e.channel == "MCTRACK_SYNC"]
assert len(msgs) >= 2, f"{len(msgs)} sync messages"
m = msgs[-1]
print("last MCTRACK_SYNC:", m.grouping, list(m.camera_ids), list(m.sets), list(m.skew_ms_mean),
      list(m.skew_ms_max_abs), m.frames_replaced)
assert m.grouping == camera_sync_t.NEAREST
assert list(m.camera_ids) == ["cam0", "cam1"]
assert all(int(sys.argv[3]) <= s <= 35 for s in m.sets), m.sets
assert abs(m.skew_ms_mean[0] + 4.0) < 0.01 and abs(m.skew_ms_mean[1] - 4.0) < 0.01, m.skew_ms_mean
assert all(abs(a - 4.0) < 0.01 for a in m.skew_ms_max_abs), m.skew_ms_max_abs
PY
echo "daemon_freerun: OK (frame sets $rate/s)"
