#!/usr/bin/env bash
# Proves notify_harness.py is live before it judges mctrackd: it must pass systemd-notify and a
# correct fake daemon, and fail each misbehaving fake at the right step for the right reason.
# Short watchdog (0.4 s) and hang (2-2.5 s) keep this at ~20 s. Usage: harness_selftest.sh
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
H="python3 $HERE/notify_harness.py"
FAKE="python3 $HERE/fake_daemon.py"
fail() { echo "FAIL: harness self-test: $*" >&2; exit 1; }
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
expect_pass "systemd-notify --ready" --plan ready:2 exit:0:3 -- systemd-notify --ready --status=x
REC=$(mktemp /tmp/mct-notify-rec.XXXXXX)
trap 'rm -f "$REC"' EXIT
$H --record "$REC" --plan exit:0:3 -- systemd-notify --status=hello-42 >/dev/null ||
  fail "systemd-notify --status: harness failed"
grep -q '"STATUS=hello-42"' "$REC" || fail "STATUS= not recorded: $(cat "$REC")"
echo "ok: records systemd-notify --status"
expect_fail "a child that never notifies" "no READY=1 within 1.0 s" --plan ready:1 -- sleep 5
expect_fail "a child that dies first" "child ended (exit 3) before READY=1" \
  --plan ready:3 -- sh -c 'exit 3'
# systemd-notify run under a shell sends from its own pid, not the main one.
expect_fail "notify from another pid" "not from the main pid" --main-pid-only \
  --plan ready:2 sleep:0.3 -- sh -c 'systemd-notify --ready; sleep 1'

W=(--watchdog-sec 0.4)
FULL=(ready:2 healthy:1.2 reload:1 hang:1.5 term:1)
expect_pass "a correct daemon (full plan)" "${W[@]}" --hang-after 2.5 --main-pid-only \
  --plan "${FULL[@]}" -- $FAKE
expect_fail "no WATCHDOG=1" "0 WATCHDOG=1" "${W[@]}" --plan ready:2 healthy:1 -- $FAKE --no-watchdog
expect_fail "WATCHDOG=1 too rarely" "WATCHDOG=1: silent for" "${W[@]}" \
  --plan ready:2 healthy:1.5 -- $FAKE --watchdog-factor 0.9
expect_fail "WATCHDOG=1 far too often" "mean interval" "${W[@]}" \
  --plan ready:2 healthy:1 -- $FAKE --watchdog-factor 0.05
expect_fail "no STATUS=" "STATUS=: silent for" "${W[@]}" --plan ready:2 healthy:2.2 -- $FAKE --no-status
expect_fail "READY=1 missing after reload" "but no READY=1 after it" \
  --plan ready:2 reload:0.5 -- $FAKE --no-reload-ready
expect_fail "watchdog kept alive while hung" "WATCHDOG=1 still at" "${W[@]}" --hang-after 2 \
  --plan ready:2 hang:1.4 -- $FAKE --ignore-hang
expect_fail "exit instead of hanging" "a hung daemon must live on" "${W[@]}" --hang-after 2 \
  --plan ready:2 hang:1.4 -- $FAKE --die-on-hang
expect_fail "no STOPPING=1" "without STOPPING=1" --plan ready:2 term:1 -- $FAKE --no-stopping
expect_fail "slow stop" "still running 1.0 s after SIGTERM" --plan ready:2 term:1 -- $FAKE --exit-delay 1.5
expect_fail "bad exit code" "exit 3, want exit 0" --plan ready:2 term:1 -- $FAKE --exit-code 3
expect_fail "READY=1 from a forked child" "not from the main pid" --main-pid-only \
  --plan ready:2 -- $FAKE --notify-from-child
echo "ok: harness self-test"
