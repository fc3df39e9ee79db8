# mctrackd's sd_notify protocol, checked without systemd by tests/systemd/notify_harness.py
# (which plays the manager: NOTIFY_SOCKET, WATCHDOG_USEC/WATCHDOG_PID, sender-pid check as
# NotifyAccess=main). The harness proves itself against systemd-notify and misbehaving fakes
# (tests/systemd/harness_selftest.sh, 9-12 s of mostly waiting: run beside the mctrackd runs, and
# the test passes only if it passed too). mctrackd runs 5 sim cameras (the
# paper-r0.9 rig) with memq:// LCM, WatchdogSec=2 as in the unit:
#   run 1: READY=1, healthy (WATCHDOG=1 every ~1 s, STATUS= ~1/s), SIGHUP -> RELOADING=1 then
#          READY=1, healthy again, SIGTERM -> STOPPING=1 and exit 0 within 1 s;
#   run 2: MCTRACKD_TEST_HANG_AFTER_S=S -> WATCHDOG=1 stops within WatchdogSec of S while the
#          process lives and STATUS= keeps coming (what makes systemd's watchdog fire), and
#          the log says once which stage stalled.
source "$(dirname "$0")/lib.bash"
B=${MCT_BUILD_DIR:?MCT_BUILD_DIR unset}
D="$B/daemon/mctrackd"
H="python3 $SRC/tests/systemd/notify_harness.py"
[ -x "$D" ] || fail "no mctrackd at $D (build target mctrackd)"

bash "$SRC/tests/systemd/harness_selftest.sh" >"$WORK/selftest.log" 2>&1 &
SELFTEST=$!
trap 'kill $SELFTEST 2>/dev/null || true; [ -n "${KEEP_WORK:-}" ] || rm -rf "$WORK"' EXIT

"$MCTRACK" simulate --preset paper-r0.9 --seed 1 --out "$WORK/sim" --no-images --corners exact \
  >"$WORK/simulate.log" 2>&1 || fail "mctrack simulate: $(tail -n 3 "$WORK/simulate.log")"
CONF="$WORK/mctrackd.yaml"
{
  echo "calibration: sim/gt/calibration.yaml"
  echo "lcm: {url: \"memq://\"}"
  echo "cameras:"
  for i in 0 1 2 3 4; do
    echo "  - {id: cam$i, backend: sim, params: {preset: paper-r0.9, fps: 30, preload_frames: 30, seed: 1}}"
  done
} >"$CONF"
"$D" --check-config "$CONF" || fail "mctrackd --check-config rejects the sim config"

run() {  # run LABEL harness-args... ; prints the harness output, fails with the daemon log tail
  local label=$1 out; shift
  out=$($H --watchdog-sec 2 --main-pid-only --log "$WORK/$label.log" --record "$WORK/$label.jsonl" \
    "$@" -- "$D" --config "$CONF" 2>&1) ||
    fail "$label: $(in_text "$out" '^FAIL' || printf '%s' "$out")
--- mctrackd log (tail):
$(tail -n 15 "$WORK/$label.log")"
  printf '%s\n' "$out" | sed "s/^/$label: /"
  in_text "$out" -qx PASS || fail "$label: no PASS"
  LAST_OUT=$out
}

run lifecycle --plan ready:30 healthy:3 reload:10 healthy:2.5 term:1
# S must fall after READY=1 + the healthy window; scale with this machine's start-up time.
ready=$(printf '%s\n' "$LAST_OUT" | sed -n 's/^ok: ready:[0-9.]*: READY=1 at t=\([0-9.]*\) s.*/\1/p')
[ -n "$ready" ] || fail "no READY=1 time in the lifecycle output"
hang=$(awk -v r="$ready" 'BEGIN { printf "%d", 1.5 * r + 5.99 }')
# Observe 2 WatchdogSec of silence past the latest possible hang (pipeline start <= READY=1).
watch=$(awk -v r="$ready" 'BEGIN { printf "%.1f", 4 + 1.5 * r + 1 }')
echo "READY=1 after $ready s; hang fault at $hang s, watched for $watch s"
run hang --hang-after "$hang" --plan ready:30 healthy:2.5 "hang:$watch" kill
# The journal says why the watchdog stopped: the stage that stalled, once.
n=$(grep -c 'watchdog withheld: the tracker without progress for' "$WORK/hang.log" || true)
[ "$n" = 1 ] || fail "hang: want one 'watchdog withheld: the tracker ...' line, got $n:
$(tail -n 5 "$WORK/hang.log")"
rc=0
wait $SELFTEST || rc=$?
sed 's/^/self-test: /' "$WORK/selftest.log"
[ $rc -eq 0 ] || fail "notify harness self-test (exit $rc, above)"
echo PASS
