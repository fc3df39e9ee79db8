# Free-running cameras in mctrackd (docs/cameras.md, "Synchronisation"): two sim cameras on
# their own clocks, cam1 exposing 8 ms after cam0 (sim `trigger: freerun`, `time_offset_ms`).
# Frame sets group by nearest time stamps, the set's time is the mean of its frames', so the
# status line shows the per-camera skews -4.0 / +4.0 ms and frame sets keep the full rate.
# memq:// LCM (no packets); ~4 s.
source "$(dirname "$0")/lib.bash"
D=${MCT_BUILD_DIR:?}/daemon/mctrackd
[ -x "$D" ] || fail "mctrackd not built: $D"
K=10  # preloaded frames per camera (each at its own offset)
"$MCTRACK" simulate --preset paper-r0.9 --seed 1 --frames $K --no-images --corners exact \
  --out "$WORK/s" >/dev/null
{
  echo "calibration: $WORK/s/gt/calibration.yaml"
  echo "lcm: {url: \"memq://\"}"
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
printf '%s' "$line" | grep -qF "skew ms (free-running) cam0 -4.0 cam1 +4.0" ||
  fail "status line lacks the skews cam0 -4.0 cam1 +4.0: $line"
rate=$(printf '%s' "$line" | sed -n 's/.* \([0-9.]*\) frame sets\/s.*/\1/p')
python3 -c "import sys; r = float('$rate'); sys.exit(0 if 25 <= r <= 35 else 1)" ||
  fail "frame sets at $rate/s, expected ~30 (one per frame pair)"
echo "daemon_freerun: OK (frame sets $rate/s)"
