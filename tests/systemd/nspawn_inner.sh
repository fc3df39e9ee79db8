#!/bin/bash
# Runs inside the systemd-nspawn container of tests/cli/nspawn_boot.sh as mct-test.service,
# with the real systemd as PID 1. Writes key=value results and the journal to /results, then
# powers the container off. The host side decides pass/fail from those files.
# Args: HANG_AFTER_S (the drop-in's MCTRACKD_TEST_HANG_AFTER_S), WATCHDOG_S (the unit's).
set -u
HANG=$1 WD=$2
R=/results
ms() { local t=${EPOCHREALTIME/[.,]/}; echo $((t / 1000)); }  # wall clock, ms (bash 5)
sec() { printf '%d.%03d' $(($1 / 1000)) $(($1 % 1000)); }
put() { echo "$1=$2" >>"$R/result"; }
prop() { systemctl show -P "$1" mctrackd.service; }
finish() {
  put result "$1"
  journalctl -b -o short-monotonic --no-pager >"$R/journal.txt" 2>&1
  systemctl status mctrackd.service --no-pager >"$R/status.txt" 2>&1
  systemctl poweroff --no-block
  exit 0
}
: >"$R/result"
put system_state "$(systemctl is-system-running)"

# Type=notify: `systemctl start` returns once READY=1 arrived (or the start failed).
t0=$(ms)
if ! systemctl start mctrackd.service; then
  put start_error "$(prop Result)"
  finish start-failed
fi
put start_s "$(sec $(($(ms) - t0)))"
put active "$(systemctl is-active mctrackd.service)"
put main_pid "$(prop MainPID)"
put user "$(ps -o user= -p "$(prop MainPID)")"
# STATUS= comes about every second.
for _ in $(seq 30); do [ -n "$(prop StatusText)" ] && break; sleep 0.1; done
put status_text "$(prop StatusText)"
put watchdog_usec "$(prop WatchdogUSec)"
put control_socket "$(stat -c '%a %G' /run/mctrack/control.sock 2>&1)"
# mctrack record through the service (DynamicUser: the session written under its
# StateDirectory and handed over on the socket), as an operator in group mctrack and as a user
# outside it, whom the socket's mode must keep out.
asuser() { local u=$1; shift; setpriv --reuid="$u" --regid="$u" --init-groups -- "$@"; }
rec() {  # rec USER: one 0.5 s recording into /home/USER/sess; key=value results prefixed USER
  local u=$1 t rc=0
  t=$(ms)
  asuser "$u" mctrack record --config /etc/mctrack/mctrackd.yaml --out "/home/$u/sess" \
    --duration 0.5 >"$R/record_$u.log" 2>&1 || rc=$?
  put "record_${u}_rc" "$rc"
  put "record_${u}_s" "$(sec $(($(ms) - t)))"
  put "record_${u}_pngs" "$(find "/home/$u/sess" -name '*.png' 2>/dev/null | wc -l)"
  put "record_${u}_owner" "$(stat -c %U "/home/$u/sess/timestamps.csv" 2>/dev/null || echo none)"
}
rec op
rec outsider
put state_sessions "$(find /var/lib/private/mctrackd/sessions -mindepth 1 -maxdepth 1 2>/dev/null | wc -l)"
# DevicePolicy=closed + DeviceAllow= as enforced (cgroup v1 devices controller, if present).
# NoNewPrivileges, SystemCallFilter (seccomp mode 2), empty CapabilityBoundingSet.
for k in NoNewPrivs Seccomp CapEff CapBnd; do
  put "$k" "$(sed -n "s/^$k:[[:space:]]*//p" "/proc/$(prop MainPID)/status")"
done
put cgroups "$(tr '\n' ';' <"/proc/$(prop MainPID)/cgroup")"
dl=/sys/fs/cgroup/devices/system.slice/mctrackd.service/devices.list
[ -r "$dl" ] && put devices "$(tr '\n' ';' <"$dl")"

# Healthy until the hang fault: no restart may happen before it (WATCHDOG=1 accepted).
while [ $(($(ms) - t0)) -lt $((HANG * 1000 - 500)) ]; do
  [ "$(prop NRestarts)" = 0 ] || { put restart_before_hang_at "$(sec $(($(ms) - t0)))"; finish restarted-early; }
  sleep 0.2
done
put healthy_until "$(sec $(($(ms) - t0)))"
put active_before_hang "$(systemctl is-active mctrackd.service)"

# After the hang the pings stop: systemd kills it WatchdogSec later and restarts it.
deadline=$((t0 + (HANG + 3 * WD + 10) * 1000))
while [ "$(prop NRestarts)" = 0 ]; do
  [ "$(ms)" -lt "$deadline" ] || finish no-restart
  sleep 0.2
done
put restarted_at "$(sec $(($(ms) - t0)))"
put nrestarts "$(prop NRestarts)"
# The restarted daemon reaches READY=1 again.
for _ in $(seq 300); do [ "$(systemctl is-active mctrackd.service)" = active ] && break; sleep 0.1; done
put active_after_restart "$(systemctl is-active mctrackd.service)"
put main_pid_after "$(prop MainPID)"
finish done
