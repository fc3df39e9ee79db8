#!/usr/bin/env bash
# Proves notify_harness.py is live before it judges mctrackd: it must pass systemd-notify and a
# correct fake daemon, and fail each misbehaving fake at the right step for the right reason.
# Short watchdog (0.4 s) and hang (2-2.5 s); the cases are mostly waiting, so up to 4 run at once
# (~20 s one after another, ~12 s so). Usage: harness_selftest.sh
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
H="python3 $HERE/notify_harness.py"
FAKE="python3 $HERE/fake_daemon.py"
fail() { echo "FAIL: harness self-test: $*" >&2; exit 1; }
OUT=$(mktemp -d /tmp/mct-notify-self.XXXXXX)
trap 'rm -rf "$OUT"' EXIT
PIDS=()
bg() {  # bg CMD...: CMD in the background (at most 4 at once), its output kept for finish
  while [ "$(jobs -rp | wc -l)" -ge 4 ]; do wait -n || true; done
  ("$@") >"$OUT/${#PIDS[@]}.out" 2>&1 &
  PIDS+=($!)
}
finish() {  # every background case's output in order; the first failure fails the run
  local i rc=0
  for i in "${!PIDS[@]}"; do
    wait "${PIDS[$i]}" || rc=1
    cat "$OUT/$i.out"
  done
  [ $rc -eq 0 ] || fail "a case failed (above)"
}
command -v systemd-notify >/dev/null || fail "systemd-notify not installed (Debian package systemd)"

expect_pass() {  # expect_pass label harness-args...
  local label=$1 out; shift
  out=$($H "$@" 2>&1) || fail "$label: harness failed a good child: $out"
  printf '%s\n' "$out" | grep -qx PASS || fail "$label: no PASS line: $out"
  echo "ok: passes $label"
}
expect_fail() {  # expect_fail label 'substring of the FAIL line' harness-args...
  local label=$1 want=$2 out rc=0; shift 2
  out=$($H "$@" 2>&1) || rc=$?
  [ "$rc" -eq 1 ] || fail "$label: harness exit $rc, want 1: $out"
  local line
  line=$(printf '%s\n' "$out" | grep '^FAIL: ' || true)
  printf '%s' "$line" | grep -qF -- "$want" || fail "$label: want FAIL '$want', got: $out"
  echo "ok: fails $label: ${line#FAIL: }"
}

# Real systemd-notify as the child (it sends READY=1+STATUS= and a BARRIER=1 with a pipe fd
# that only a receiver closing it releases; without that it exits 1 after a 5 s timeout).
bg expect_pass "systemd-notify --ready" --plan ready:2 exit:0:3 -- systemd-notify --ready --status=x
REC=$OUT/record.jsonl
record_status() {
  $H --record "$REC" --plan exit:0:3 -- systemd-notify --status=hello-42 >/dev/null ||
    fail "systemd-notify --status: harness failed"
  grep -q '"STATUS=hello-42"' "$REC" || fail "STATUS= not recorded: $(cat "$REC")"
  echo "ok: records systemd-notify --status"
}
bg record_status
bg expect_fail "a child that never notifies" "no READY=1 within 1.0 s" --plan ready:1 -- sleep 5
bg expect_fail "a child that dies first" "child ended (exit 3) before READY=1" \
  --plan ready:3 -- sh -c 'exit 3'
# systemd-notify run under a shell sends from its own pid, not the main one.
bg expect_fail "notify from another pid" "not from the main pid" --main-pid-only \
  --plan ready:2 sleep:0.3 -- sh -c 'systemd-notify --ready; sleep 1'

W=(--watchdog-sec 0.4)
FULL=(ready:2 healthy:1.2 reload:1 hang:1.5 term:1)
bg expect_pass "a correct daemon (full plan)" "${W[@]}" --hang-after 2.5 --main-pid-only \
  --plan "${FULL[@]}" -- $FAKE
bg expect_fail "no WATCHDOG=1" "0 WATCHDOG=1" "${W[@]}" --plan ready:2 healthy:1 -- $FAKE --no-watchdog
bg expect_fail "WATCHDOG=1 too rarely" "WATCHDOG=1: silent for" "${W[@]}" \
  --plan ready:2 healthy:1.5 -- $FAKE --watchdog-factor 0.9
bg expect_fail "WATCHDOG=1 far too often" "mean interval" "${W[@]}" \
  --plan ready:2 healthy:1 -- $FAKE --watchdog-factor 0.05
bg expect_fail "no STATUS=" "STATUS=: silent for" "${W[@]}" --plan ready:2 healthy:2.2 -- $FAKE --no-status
bg expect_fail "READY=1 missing after reload" "but no READY=1 after it" \
  --plan ready:2 reload:0.5 -- $FAKE --no-reload-ready
bg expect_fail "watchdog kept alive while hung" "WATCHDOG=1 still at" "${W[@]}" --hang-after 2 \
  --plan ready:2 hang:1.4 -- $FAKE --ignore-hang
bg expect_fail "exit instead of hanging" "a hung daemon must live on" "${W[@]}" --hang-after 2 \
  --plan ready:2 hang:1.4 -- $FAKE --die-on-hang
bg expect_fail "no STOPPING=1" "without STOPPING=1" --plan ready:2 term:1 -- $FAKE --no-stopping
bg expect_fail "slow stop" "still running 1.0 s after SIGTERM" --plan ready:2 term:1 -- $FAKE --exit-delay 1.5
bg expect_fail "bad exit code" "exit 3, want exit 0" --plan ready:2 term:1 -- $FAKE --exit-code 3
bg expect_fail "READY=1 from a forked child" "not from the main pid" --main-pid-only \
  --plan ready:2 -- $FAKE --notify-from-child
# The harness itself stopped for 0.6 s (a loaded machine) while a correct daemon pings every
# 0.2 s: the kernel's stamps keep the gaps it measures the daemon's, not its own stall.
stalled_harness() {
  local out rc=0
  $H "${W[@]}" --plan ready:2 healthy:2.2 -- $FAKE >"$OUT/stalled.out" 2>&1 &
  local h=$!
  sleep 0.8
  kill -STOP $h
  sleep 0.6
  kill -CONT $h
  wait $h || rc=$?
  out=$(cat "$OUT/stalled.out")
  [ $rc -eq 0 ] || fail "a correct daemon failed while the harness was stopped: $out"
  echo "ok: passes a correct daemon while the harness is stopped 0.6 s"
}
bg stalled_harness
finish
echo "ok: harness self-test"
