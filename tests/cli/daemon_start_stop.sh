# mctrackd's signals from the first instruction and a reload that cannot block a stop (sim
# backend, memq:// LCM, no packets):
# - SIGTERM/SIGINT at any moment of start-up (as soon as the signals are blocked, at each
#   start-up phase, during a long frame preload) -> exit 0 within 1 s and "stopping: SIGTERM
#   during start-up", never the default action; a SIGHUP then is reloaded once running;
# - SIGHUP with a physically impossible calibration is rejected while tracking goes on;
# - SIGHUP whose file read blocks (a slow read, a FIFO) does not delay SIGTERM beyond 1 s.
source "$(dirname "$0")/lib.bash"
daemon_rig3
write_config() {  # $1 = file, $2 = preload_frames
  {
    echo "calibration: $CAL"
    echo 'lcm: {url: "memq://"}'
    echo "cameras:"
    for c in cam0 cam1 cam2; do
      echo "  - {id: $c, backend: sim, params: {preset: rig3, fps: 30, preload_frames: $2, seed: 1}}"
    done
  } > "$1"
}
write_config "$WORK/good.yaml" 8
write_config "$WORK/big.yaml" 200
PID=
trap '[ -z "$PID" ] || kill -9 $PID 2>/dev/null || true; [ -n "${KEEP_WORK:-}" ] || rm -rf "$WORK"' EXIT
LOG=$WORK/log
start() {  # start [ENV=VALUE...] -- ARGS: mctrackd in the background, stderr to $LOG
  local envs=()
  while [ "$1" != "--" ]; do envs+=("$1"); shift; done
  shift
  : > "$LOG"
  env "${envs[@]}" "$D" "$@" 2>"$LOG" &
  PID=$!
}
wait_log() {  # wait_log "pattern" seconds
  local i
  for ((i = 0; i < $2 * 20; i++)); do
    grep -q -- "$1" "$LOG" && return 0
    kill -0 "$PID" 2>/dev/null || fail "mctrackd died waiting for '$1': $(tail -5 "$LOG")"
    sleep 0.05
  done
  fail "no '$1' in the log after $2 s: $(tail -5 "$LOG")"
}
# Polls /proc until mctrackd (not the shell before exec) blocks SIGHUP, SIGINT and SIGTERM
# (SigBlk bits 1, 2, 15 = 0x4003): from there on no signal may take the default action.
wait_blocked() {
  local i blk
  for ((i = 0; i < 2000; i++)); do
    if [ "$(readlink "/proc/$PID/exe" 2>/dev/null)" = "$(readlink -f "$D")" ]; then
      blk=$(awk '/^SigBlk/ {print $2}' "/proc/$PID/status" 2>/dev/null || echo 0)
      (((0x$blk & 0x4003) == 0x4003)) && return 0
    fi
    sleep 0.001
  done
  fail "mctrackd never blocked SIGTERM/SIGINT/SIGHUP (SigBlk $blk)"
}
stop() {  # stop SIGNAL "log line": the signal ends mctrackd with exit 0 within 1 s
  local t0 rc=0 ms
  t0=$(date +%s%N)
  kill "-$1" "$PID"
  wait "$PID" || rc=$?
  ms=$((($(date +%s%N) - t0) / 1000000))
  PID=
  [ "$rc" -eq 0 ] || fail "exit $rc after $1 ($2): $(tail -3 "$LOG")"
  [ "$ms" -le 1000 ] || fail "$1 took $ms ms to stop ($2)"
  grep -qF -- "$2" "$LOG" || fail "no '$2' in the log after $1: $(tail -3 "$LOG")"
  echo "ok: $1 -> exit 0 in $ms ms: $2"
}
STARTUP="during start-up"

# --- Start-up: the very first moment (signals just blocked, before main's first line ran).
start -- --config "$WORK/good.yaml"
wait_blocked
stop TERM "stopping: SIGTERM $STARTUP"
# Each phase of start-up (test pause hook), SIGTERM and SIGINT.
for phase in config service run streaming; do
  start MCTRACKD_TEST_START_PAUSE="$phase:30" -- --config "$WORK/good.yaml"
  wait_log "start-up paused at $phase" 20
  stop TERM "stopping: SIGTERM $STARTUP"
done
start MCTRACKD_TEST_START_PAUSE="service:30" -- --config "$WORK/good.yaml"
wait_log "start-up paused at service" 20
stop INT "stopping: SIGINT $STARTUP"
# A control socket without the image I/O plugin installed: said at start (a recording or a
# snapshot would fail at its first image), not loaded (the codecs stay out of mctrackd).
mkdir -p "$WORK/run"
{ cat "$WORK/good.yaml"; echo "control: {socket: $WORK/run/control.sock, group: root}"; } >"$WORK/ctl.yaml"
start MCT_IMAGEIO_PLUGIN="$WORK/no-plugin.so" MCTRACKD_TEST_START_PAUSE="streaming:30" -- \
  --config "$WORK/ctl.yaml"
wait_log "start-up paused at streaming" 20
grep -q "mctrack record and snapshot will fail: image I/O plugin not found: looked in $WORK/no-plugin.so" "$LOG" ||
  fail "no warning of the missing image I/O plugin: $(grep -i 'control\|plugin' "$LOG")"
stop TERM "stopping: SIGTERM $STARTUP"
# --check-config is start-up too.
start MCTRACKD_TEST_START_PAUSE="config:30" -- --check-config "$WORK/good.yaml"
wait_log "start-up paused at config" 20
stop TERM "stopping: SIGTERM $STARTUP"
# A long start-up without hooks: 200 frames per camera rendered before streaming (600 renders,
# measured 5 s on the loaded 2-core machine). Should a fast machine be streaming already, the
# stop must still be clean.
for delay in 0.3 1.0; do
  start -- --config "$WORK/big.yaml"
  wait_blocked
  sleep "$delay"
  stop TERM "SIGTERM"
  if grep -q "streaming 3 cameras" "$LOG"; then
    echo "note: the preload ended before ${delay} s"
    grep -q "SIGTERM: stopping" "$LOG" || fail "no clean stop: $(tail -3 "$LOG")"
  else
    grep -q "stopping: SIGTERM $STARTUP" "$LOG" || fail "no start-up stop: $(tail -3 "$LOG")"
  fi
done
# SIGHUP during start-up is kept: the calibration is reloaded once the service runs.
start MCTRACKD_TEST_START_PAUSE="service:1" -- --config "$WORK/good.yaml"
wait_log "start-up paused at service" 20
kill -HUP "$PID"
wait_log "SIGHUP: reloading the calibration" 20
wait_log "in use from the next frame set" 10
stop TERM "SIGTERM: stopping"

# --- Reloads while tracking.
sets_now() { grep -c "status: tracking 1/1 objects" "$LOG" || true; }
tracking_goes_on() {  # status lines keep coming while the reload is rejected / reading
  local n
  n=$(sets_now)
  sleep 1.5
  [ "$(sets_now)" -gt "$n" ] || fail "tracking stopped $1"
}
# A physically impossible calibration (a camera 1e308 m away) is rejected, the running one kept.
start MCTRACKD_TEST_RELOAD_DELAY_S=0 -- --config "$WORK/good.yaml" --log-level debug
wait_log "ready: every camera streams" 30
cp "$CAL" "$WORK/cal.good"
python3 - "$CAL" <<'PY'
import re, sys
s = open(sys.argv[1]).read().split("\n")
i = max(k for k, l in enumerate(s) if l.startswith("    rig_from_camera:"))
s[i] = re.sub(r"t: \[[^]]*\]", "t: [1e308, 0.0, 0.0]", s[i])
open(sys.argv[1], "w").write("\n".join(s))
PY
kill -HUP "$PID"
wait_log "reload rejected, calibration .* keeps running: .*cameras\[2\].rig_from_camera.t: 1e+308 m from the reference camera" 10
tracking_goes_on "after a reload of a camera 1e308 m away"
cp "$WORK/cal.good" "$CAL"
stop TERM "SIGTERM: stopping"
# A reload whose read takes 30 s (a hung network filesystem): tracking goes on, SIGTERM stops.
start MCTRACKD_TEST_RELOAD_DELAY_S=30 -- --config "$WORK/good.yaml" --log-level debug
wait_log "ready: every camera streams" 30
kill -HUP "$PID"
wait_log "SIGHUP: reloading the calibration" 5
tracking_goes_on "while a reload reads"
kill -HUP "$PID"
wait_log "the previous reload is still reading" 5
stop TERM "is still reading the file: abandoned"
# The calibration path replaced by a FIFO nobody writes: the reload blocks or is refused; either
# way SIGTERM stops within 1 s.
start -- --config "$WORK/good.yaml" --log-level debug
wait_log "ready: every camera streams" 30
rm "$CAL" && mkfifo "$CAL"
kill -HUP "$PID"
wait_log "SIGHUP: reloading the calibration" 5
tracking_goes_on "with a FIFO as the calibration"
stop TERM "SIGTERM: stopping"
grep -qE "is still reading the file: abandoned|reload rejected" "$LOG" ||
  fail "the FIFO reload neither blocked nor was refused: $(tail -3 "$LOG")"
rm "$CAL" && cp "$WORK/cal.good" "$CAL"
# A slow read of a good file completes and is taken.
start MCTRACKD_TEST_RELOAD_DELAY_S=1 -- --config "$WORK/good.yaml" --log-level debug
wait_log "ready: every camera streams" 30
echo "# edited" >> "$CAL"
kill -HUP "$PID"
wait_log "in use from the next frame set" 10
stop TERM "SIGTERM: stopping"
echo PASS
